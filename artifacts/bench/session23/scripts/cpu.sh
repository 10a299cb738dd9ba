#!/bin/bash
# cpu.sh DUR OUT [serve args...]: per-thread CPU of the server during loadtest c8 ch1
cd ${SRC:-/work/main}; source /work/main/.venv/bin/activate
DUR=$1; OUT=$2; shift 2
PYTHONPATH=${SRC:-/work/main} srefiner serve --host 127.0.0.1 --port 50071 --model-dir ${MODEL_DIR:-artifacts} --metrics-port 9474 "$@" > /tmp/s23/srv.log 2>&1 & P=$!
for i in $(seq 1 120); do grep -q "serving\|SERVING\|listening" /tmp/s23/srv.log && break; sleep 0.5; done
sleep 1
snap() { for t in /proc/$P/task/*; do echo "$(basename $t) $(cat $t/comm | tr ' ' _) $(awk '{print $14+$15}' $t/stat) $(cat $t/schedstat)"; done; }
snap > $OUT.t0
head -1 /proc/stat > $OUT.s0
/usr/bin/time -f "%U %S" -o $OUT.client srefiner loadtest --target 127.0.0.1:50071 --concurrency ${CONC:-8} --duration $DUR --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --metrics-url http://127.0.0.1:9474/metrics --report $OUT.json ${LT_ARGS} > /tmp/s23/lt_client.log 2>&1
snap > $OUT.t1
head -1 /proc/stat > $OUT.s1
curl -s http://127.0.0.1:9474/metrics > $OUT.metrics
kill -TERM $P; wait
python3 "$(dirname "$0")"/summ.py $OUT
grep -E '^srefiner_batch_scenes_(sum|count)' $OUT.metrics | grep refiner
