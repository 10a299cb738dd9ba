#!/bin/bash
# mp.sh MODE DUR OUT CHANNELS : MODE = threads (one process, make serve's defaults) | procs (two processes,
# --reuse-port --inference-workers ${W:-1} each); loadtest --concurrency 8 --scenes-per-request 1 --channels CHANNELS
cd /work/main; source .venv/bin/activate
MODE=$1; DUR=$2; OUT=$3; CH=$4
S="srefiner serve --host 127.0.0.1 --port 50071 --model-dir artifacts"
if [ $MODE = threads ]; then
  $S --metrics-port 9474 > /tmp/s18/srv0.log 2>&1 & P="$!"
else
  $S --metrics-port 9474 --reuse-port --inference-workers ${W:-1} > /tmp/s18/srv0.log 2>&1 & P="$!"
  $S --metrics-port 9475 --reuse-port --inference-workers ${W:-1} > /tmp/s18/srv1.log 2>&1 & P="$P $!"
fi
MU="--metrics-url http://127.0.0.1:9474/metrics"; [ $MODE = procs ] && MU="$MU --metrics-url http://127.0.0.1:9475/metrics"
for i in $(seq 1 120); do n=0; for f in /tmp/s18/srv*.log; do grep -q "serving\|SERVING\|listening" $f && n=$((n+1)); done; [ $MODE = threads ] && [ $n -ge 1 ] && break; [ $n -ge 2 ] && break; sleep 0.5; done
sleep 1
T0=0; for p in $P; do T0=$((T0+$(awk '{print $14+$15}' /proc/$p/stat))); done
/usr/bin/time -f "client_cpu_s %U %S wall %e" srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --channels $CH --duration $DUR --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 $MU --report $OUT > /tmp/s18/lt_client.log 2> /tmp/s18/lt_time.log
T1=0; for p in $P; do T1=$((T1+$(awk '{print $14+$15}' /proc/$p/stat))); done
R0=$(curl -s http://127.0.0.1:9474/metrics | awk '/^srefiner_requests_total.*OK.*Refine/ {print $2}')
R1=$(curl -s http://127.0.0.1:9475/metrics 2>/dev/null | awk '/^srefiner_requests_total.*OK.*Refine/ {print $2}')
kill -TERM $P; wait
python3 - "$OUT" "$T0" "$T1" "$MODE" "$CH" "$R0" "$R1" <<'PY'
import json,sys
r=json.load(open(sys.argv[1])); t=(int(sys.argv[3])-int(sys.argv[2]))/100
print(sys.argv[4], 'channels', sys.argv[5], {'scenes_s':round(r['throughput_scenes_per_s'],1),'lat':{k:round(v,1) for k,v in r['latency_ms'].items()},'errors':r['errors'],'hist_ratio':round(r.get('server_histogram',{}).get('ratio',0),3),'server_cpu_cores':round(t/r['wall_s'],2), 'ok_per_process': [sys.argv[6], sys.argv[7]]})
PY
tail -1 /tmp/s18/lt_time.log
