#!/bin/bash
# floor.sh OUT CMD...: start server CMD (it prints "listening" when ready), run the load test against port
# 50072 for $DUR s (default 20), and write OUT.json (load test) and OUT.cpu (server CPU seconds during the load
# test, from /proc/PID/stat utime + stime; the client's from /usr/bin/time). Session 26, issue 14.
cd /work/main; source .venv/bin/activate
OUT=$1; shift
PYTHONPATH=/work/main "$@" > $OUT.srv.log 2>&1 & P=$!
for i in $(seq 1 240); do grep -q "listening\|serving\|SERVING" $OUT.srv.log && break; sleep 0.5; done; sleep 1
tick=$(getconf CLK_TCK); cpu() { awk '{print $14 + $15}' /proc/$P/stat; }
c0=$(cpu)
/usr/bin/time -f "%U %S" -o $OUT.client srefiner loadtest --target 127.0.0.1:50072 --concurrency 8 \
    --duration ${DUR:-20} --scenes-per-request 1 --data-root /tmp/val_root \
    --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report $OUT.json > $OUT.log 2>&1
c1=$(cpu)
kill -TERM $P; wait $P
python3 -c "
import json; r=json.load(open('$OUT.json')); l=r['latency_ms']; n=r['ok_requests']
srv=($c1-$c0)/$tick; u,s=map(float,open('$OUT.client').read().split())
print('$OUT'.split('/')[-1], 'req/s', round(n/r['wall_s'],1), 'p50', round(l['p50'],2), 'p99', round(l['p99'],2),
      'server ms CPU/request', round(1e3*srv/n,3), 'client ms CPU/request (incl. start-up)', round(1e3*(u+s)/n,3), 'err', r['errors'])" | tee $OUT.txt
