#!/bin/bash
# rel.sh NAME [extra reliability args]: capacity, unloaded, 2x overload (30 s) with the current service/ code
cd /work/main; N=$1; shift
timeout 900 .venv/bin/python scripts/reliability.py --out /tmp/s20/rel_$N --data-root /tmp/val_root --skip maximal fuzz soak "$@" > /tmp/s20/rel_$N.log 2>&1
python3 - /tmp/s20/rel_$N <<'PY'
import json,sys
d=sys.argv[1]
c=json.load(open(d+'/capacity.json')); o=json.load(open(d+'/overload.json')); u=json.load(open(d+'/unloaded.json'))
print(d, 'capacity %.1f'%c['throughput_scenes_per_s'], 'unloaded p50/p99 %.1f/%.1f'%(u['ok_latency_ms']['p50'],u['ok_latency_ms']['p99']), 'overload offered %.0f goodput %.1f (%.0f%%)'%(o['offered_rps'], o['goodput_scenes_per_s'], 100*o['goodput_scenes_per_s']/c['throughput_scenes_per_s']), o['codes'], 'ok p99 %.0f'%o['ok_latency_ms']['p99'], 'refused p50 %.1f'%o['refused_latency_ms']['p50'], 'rej', o.get('server_rejections'))
print(' OK/s', [x.get('OK',0) for x in o['per_second']])
print(' refused/s', [x.get('refused',0) for x in o['per_second']])
print(' other/s', [sum(v for k,v in x.items() if k not in ('OK','refused','ok_p99_ms')) for x in o['per_second']])
print(' okp99/s', [round(x.get('ok_p99_ms',0)) for x in o['per_second']])
PY
