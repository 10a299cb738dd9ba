#!/bin/bash
# usage: ab.sh ROUNDS DUR NAME1 "ENV1" NAME2 "ENV2" ... ; each ENV is evaluated as env assignments before the server
cd /work/main; source .venv/bin/activate
R=$1; DUR=$2; shift 2
args=("$@")
for r in $(seq 1 $R); do
 for ((k=0; k<${#args[@]}; k+=2)); do
  name=${args[k]}; envs=${args[k+1]}
  env $envs srefiner serve --host 127.0.0.1 --port 50071 --metrics-port 9474 > /tmp/s13/ab_server.log 2>&1 &
  SP=$!
  for i in $(seq 1 120); do grep -q "ready" /tmp/s13/ab_server.log && break; sleep 0.5; done
  T0=$(awk '{print $14+$15}' /proc/$SP/stat)
  srefiner loadtest --target 127.0.0.1:50071 --concurrency 8 --duration $DUR --scenes-per-request 1 --data-root /tmp/val_root --recording DR_USA_Roundabout_FT/vehicle_tracks_008 --report /tmp/s13/ab_${name}_${r}.json > /tmp/s13/ab_client.log 2>&1
  T1=$(awk '{print $14+$15}' /proc/$SP/stat)
  kill -TERM $SP; wait $SP
  python3 - "/tmp/s13/ab_${name}_${r}.json" "$T0" "$T1" "$name" "$r" <<'PY'
import json,sys
r=json.load(open(sys.argv[1])); t=(int(sys.argv[3])-int(sys.argv[2]))/100
print(json.dumps({'name':sys.argv[4],'round':int(sys.argv[5]),'scenes_s':round(r['throughput_scenes_per_s'],1),'p50':round(r['latency_ms']['p50'],1),'p99':round(r['latency_ms']['p99'],1),'errors':r['errors'],'cpu_ms_per_scene':round(t*1e3/r['scenes'],3)}))
PY
 done
done
