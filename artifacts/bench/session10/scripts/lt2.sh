#!/bin/bash
# usage: lt2.sh MODEL_DIR DURATION OUT [extra serve flags...]
cd /work/main; source .venv/bin/activate
MD=$1; DUR=$2; OUT=$3; shift 3
srefiner serve --host 127.0.0.1 --port 50071 --metrics-port 9474 --model-dir $MD "$@" > /tmp/lt_server.log 2>&1 &
SP=$!
for i in $(seq 1 120); do grep -q "serving\|SERVING\|listening" /tmp/lt_server.log && break; sleep 0.5; done
sleep 1
T0=$(awk '{print $14+$15}' /proc/$SP/stat)
/usr/bin/time -f "client_cpu_s %U %S wall %e" srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --duration $DUR --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --metrics-url http://127.0.0.1:9474/metrics --report $OUT > /tmp/lt_client.log 2> /tmp/lt_time.log
T1=$(awk '{print $14+$15}' /proc/$SP/stat)
curl -s http://127.0.0.1:9474/metrics > /tmp/s10/metrics.txt; kill -TERM $SP; wait $SP
python3 - "$OUT" "$T0" "$T1" <<'PY'
import json,sys
r=json.load(open(sys.argv[1])); t=(int(sys.argv[3])-int(sys.argv[2]))/100
print({'scenes_s':round(r['throughput_scenes_per_s'],1),'lat':{k:round(v,1) for k,v in r['latency_ms'].items()},'errors':r['errors'],'hist_ratio':round(r.get('server_histogram',{}).get('ratio',0),3),'server_cpu_cores':round(t/r['wall_s'],2)})
PY
tail -1 /tmp/lt_time.log
