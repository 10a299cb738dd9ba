#!/bin/bash
# floor.sh OUT CMD...: server CMD (it prints "listening" when ready) under the issue's load test against port 50072
# for $DUR s (default 20; `under_load.sh`) -> OUT.json (load test), OUT.txt (one line: requests/s, p50, p99, server CPU
# per request from /proc/PID/stat utime + stime over the load test, the client's from /usr/bin/time). Session 26.
source "$(dirname "$0")/under_load.sh"
OUT=$1; shift
under_load $OUT ${DUR:-20} "$@"
tick=$(getconf CLK_TCK); cpu() { awk '{print $14 + $15}' /proc/$P/stat; }
c0=$(cpu)
wait $C
c1=$(cpu)
kill -TERM $P; wait $P
python3 -c "
import json; r=json.load(open('$OUT.json')); l=r['latency_ms']; n=r['ok_requests']
srv=($c1-$c0)/$tick; u,s=map(float,open('$OUT.client').read().split())
print('$OUT'.split('/')[-1], 'req/s', round(n/r['wall_s'],1), 'p50', round(l['p50'],2), 'p99', round(l['p99'],2),
      'server ms CPU/request', round(1e3*srv/n,3), 'client ms CPU/request (incl. start-up)', round(1e3*(u+s)/n,3), 'err', r['errors'])" | tee $OUT.txt
