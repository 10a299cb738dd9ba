#!/bin/bash
# pin.sh DUR OUT WORKERS MODE: MODE=pin (worker threads -> cpu 1, rest + client -> cpu 0) or free
cd /work/main; source .venv/bin/activate
DUR=$1; OUT=$2; W=$3; MODE=$4
srefiner serve --host 127.0.0.1 --port 50071 --model-dir artifacts --metrics-port 9474 --inference-workers $W > /tmp/s21/srv.log 2>&1 & P=$!
for i in $(seq 1 120); do grep -q "serving\|SERVING\|listening" /tmp/s21/srv.log && break; sleep 0.5; done
sleep 1
LT="srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008"
$LT --duration 3 --report /tmp/s21/warm.json > /dev/null 2>&1
CL=""
if [ "$MODE" = pin ]; then
  # worker threads: the W busiest threads other than the main thread
  WT=$(for t in /proc/$P/task/*; do id=$(basename $t); [ $id = $P ] && continue; echo "$(awk '{print $14+$15}' $t/stat) $id"; done | sort -rn | head -$W | awk '{print $2}')
  for t in /proc/$P/task/*; do taskset -p -c 0 $(basename $t) > /dev/null; done
  for t in $WT; do taskset -p -c 1 $t > /dev/null; done
  CL="taskset -c 0"
  echo "workers pinned to cpu1: $WT"
fi
head -1 /proc/stat > $OUT.s0
$CL $LT --duration $DUR --metrics-url http://127.0.0.1:9474/metrics --report $OUT.json > /dev/null 2>&1
head -1 /proc/stat > $OUT.s1
curl -s http://127.0.0.1:9474/metrics > $OUT.metrics
kill -TERM $P; wait
python3 - $OUT <<'PY'
import json,sys
o=sys.argv[1]; r=json.load(open(o+'.json'))
st0=list(map(int,open(o+'.s0').read().split()[1:])); st1=list(map(int,open(o+'.s1').read().split()[1:])); d=[y-x for x,y in zip(st0,st1)]
ms={l.split()[0]:float(l.split()[1]) for l in open(o+'.metrics') if l.startswith('srefiner_inference_seconds_sum{model="refiner"') or l.startswith('srefiner_inference_seconds_count{model="refiner"')}
s,c=[ms[k] for k in sorted(ms)][::-1] if False else (None,None)
vals={k.split('_')[-1].split('{')[0]:v for k,v in ms.items()}
n=r['throughput_scenes_per_s']*r['wall_s']
print(o.split('/')[-1],'scenes/s %.1f p50 %.1f p99 %.1f err %s hist %.3f idle %.1f%% run-ms/scene %.2f scenes/run %.2f'%(r['throughput_scenes_per_s'],r['latency_ms']['p50'],r['latency_ms']['p99'],r['errors'],r.get('server_histogram',{}).get('ratio',0),100*(d[3]+d[4])/sum(d),1e3*vals['sum']/n,n/vals['count']))
PY
