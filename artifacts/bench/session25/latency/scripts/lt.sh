#!/bin/bash
# lt.sh OUT [serve args...]: make serve's command on port 50071, then the load test (30 s)
cd ${SRC:-/work/main}; source /work/main/.venv/bin/activate
OUT=$1; shift
PYTHONPATH=${SRC:-/work/main} python ${WRAP:-$(which srefiner)} serve --host 127.0.0.1 --port 50071 --model-dir ${MODEL_DIR:-/work/main/artifacts} --metrics-port 9474 "$@" > /tmp/s25/srv.log 2>&1 & P=$!
for i in $(seq 1 120); do grep -q "serving\|SERVING\|listening" /tmp/s25/srv.log && break; sleep 0.5; done; sleep 1
/usr/bin/time -f "%U %S" -o $OUT.client python ${WRAP:-$(which srefiner)} loadtest --target 127.0.0.1:50071 --concurrency 8 --duration ${DUR:-30} --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --metrics-url http://127.0.0.1:9474/metrics --report $OUT.json > $OUT.log 2>&1
kill -TERM $P; wait $P
python3 -c "
import json;r=json.load(open('$OUT.json'));l=r['latency_ms'];print('$OUT'.split('/')[-1], round(r['throughput_scenes_per_s'],1),'p50',round(l['p50'],1),'p99',round(l['p99'],1),'mean',round(l['mean'],1),'err',r['errors'],'hist',round(r.get('server_histogram',{}).get('ratio',0),3))"
