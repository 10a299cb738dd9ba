#!/bin/bash
# usage: thr_ab.sh ROUNDS NAME1 "ENV1" ...: per-thread CPU (ms per request) of the server over 10 s of a 20 s load test
cd /work/main; source .venv/bin/activate
R=$1; shift; args=("$@")
for r in $(seq 1 $R); do for ((k=0; k<${#args[@]}; k+=2)); do
  name=${args[k]}; envs=${args[k+1]}
  env $envs srefiner serve --host 127.0.0.1 --port 50071 --metrics-port 9474 > /tmp/s13/thr_server.log 2>&1 &
  SP=$!
  for i in $(seq 1 120); do grep -q "ready" /tmp/s13/thr_server.log && break; sleep 0.5; done
  srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --duration 20 --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --metrics-url http://127.0.0.1:9474/metrics --report /tmp/s13/thr_lt.json > /dev/null 2>&1 &
  CP=$!
  sleep 9
  c0=$(curl -s http://127.0.0.1:9474/metrics | awk '/^srefiner_requests_total/ {s+=$2} END {print s}')
  for t in /proc/$SP/task/*; do echo "$(basename $t) $(cat $t/comm | tr ' ' _) $(awk '{print $14+$15}' $t/stat)"; done > /tmp/s13/t0
  sleep 10
  c1=$(curl -s http://127.0.0.1:9474/metrics | awk '/^srefiner_requests_total/ {s+=$2} END {print s}')
  for t in /proc/$SP/task/*; do echo "$(basename $t) $(cat $t/comm | tr ' ' _) $(awk '{print $14+$15}' $t/stat)"; done > /tmp/s13/t1
  wait $CP; kill -TERM $SP; wait $SP
  n=$(python3 -c "print($c1-$c0)")
  join /tmp/s13/t0 /tmp/s13/t1 | awk -v n=$n -v name=$name -v r=$r 'BEGIN{printf "%s r%s requests %d:", name, r, n} {d=($5-$3)*10; if (d>0) printf " %s=%.3f", $2, d/n} END {print ""}'
  python3 -c "import json;r=json.load(open('/tmp/s13/thr_lt.json'));print('   scenes/s', round(r['throughput_scenes_per_s'],1), 'p99', round(r['latency_ms']['p99'],1))"
done; done
