import sys, os, json, collections, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
onnx = sys.argv[1] if len(sys.argv) > 1 else 'artifacts/refiner.onnx'
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
s = session(onnx, profile_prefix='/tmp/s23/pall')
names = [i.name for i in s.get_inputs()]
fs = [{k: f[k] for k in names} for f in feeds]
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
for k, v in node.most_common(25): print(f'{100*v/tot:5.2f} % {v/runs:7.1f} us {k} {shapes[k]}')
