#!/bin/bash
cd /work/main
for v in old pf; do
  cp /tmp/s19/batcher_$v.py service/batcher.py
  if [ $v = old ]; then export SREFINER_MAX_BATCH_SCENES=32; else unset SREFINER_MAX_BATCH_SCENES; fi
  timeout 600 .venv/bin/python scripts/reliability.py --out /tmp/s19/rel_$v --data-root /tmp/val_root --skip maximal fuzz soak --overload-s 30 > /tmp/s19/rel_$v.log 2>&1
  python3 - /tmp/s19/rel_$v <<'PY'
import json,sys
d=sys.argv[1]
c=json.load(open(d+'/capacity.json')); o=json.load(open(d+'/overload.json')); u=json.load(open(d+'/unloaded.json'))
print(d, 'capacity %.1f'%c['throughput_scenes_per_s'], 'unloaded p50/p99 %.1f/%.1f'%(u['ok_latency_ms']['p50'],u['ok_latency_ms']['p99']), 'overload offered %.0f goodput %.1f (%.0f%%)'%(o['offered_rps'], o['goodput_scenes_per_s'], 100*o['goodput_scenes_per_s']/c['throughput_scenes_per_s']), o['codes'], 'ok p99 %.0f'%o['ok_latency_ms']['p99'], 'first 5 s:', [ {k:v for k,v in x.items() if k!='ok_p99_ms'} for x in o['per_second'][:5]])
PY
done
cp /tmp/s19/batcher_pf.py service/batcher.py
