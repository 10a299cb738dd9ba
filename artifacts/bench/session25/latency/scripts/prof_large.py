import sys, os, json, collections, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
onnx = sys.argv[1] if len(sys.argv) > 1 else 'artifacts/refiner.onnx'
lo = int(sys.argv[2]) if len(sys.argv) > 2 else 13
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
na = [int(f['agent_mask'].sum()) for f in feeds]; nl=[int(f['lane_mask'].sum()) for f in feeds]
print('agents', na); print('lanes', nl)
s = session(onnx, profile_prefix='/tmp/s25/pl')
names = [i.name for i in s.get_inputs()]
fs = [{k: f[k] for k in names} for f, a in zip(feeds, na) if a >= lo]
print(len(fs), 'scenes with >=', lo)
for _ in range(3):
    for f in fs: s.run(None, f)
ev = json.load(open(s.end_profiling()))
by = collections.Counter(); node = collections.Counter(); shapes={}
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        n = e['name'][:-12]; by[e['args']['op_name']] += e['dur']; node[n] += e['dur']
        shapes[n] = [list(o.values())[0] for o in e['args'].get('output_type_shape', [])]
tot = sum(by.values()); runs = 3 * len(fs)
print('kernel us/run', tot / runs)
for k, v in by.most_common(20): print(f'{k:20s} {100*v/tot:5.1f} %')
for k, v in node.most_common(30): print(f'{100*v/tot:5.2f} % {v/runs:7.1f} us {k} {shapes[k]}')
grp = collections.Counter()
for k, v in node.items():
    p = k.split('/')
    g = p[2] if len(p) > 3 else 'top:' + (k.split('/')[-1].rstrip('_0123456789'))
    grp[g.split('.')[0]] += v
for k, v in grp.most_common(40): print(f'{100*v/tot:5.1f} % {v/runs:7.1f} us {k}')
print('--- context')
grp = collections.Counter(); sh={}
for k, v in node.items():
    p = k.split('/')
    if len(p) > 3 and p[2].startswith('context'):
        g='/'.join(p[2:4]) if len(p)>4 else p[2]+'/'+p[3].rstrip('_0123456789'); grp[g] += v
for k, v in grp.most_common(30): print(f'{100*v/tot:5.1f} % {v/runs:7.1f} us {k}')
