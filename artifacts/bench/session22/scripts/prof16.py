import sys, os, json, collections, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
s = session('artifacts/refiner.onnx', profile_prefix='/tmp/s22/p16')
names = [i.name for i in s.get_inputs()]
big = [{k: f[k] for k in names} for f in feeds if f['pose'].shape[1] >= 15]
print('scenes', len(big))
for _ in range(3):
    for f in big: s.run(None, f)
ev = json.load(open(s.end_profiling()))
by = collections.Counter(); node = collections.Counter(); shapes = {}
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        n = e['name'][:-12]; by[e['args']['op_name']] += e['dur']; node[n] += e['dur']
        shapes[n] = [list(o.values())[0] for o in e['args'].get('output_type_shape', [])]
tot = sum(by.values()); runs = 3 * len(big)
print('kernel us/run', tot / runs)
for k, v in by.most_common(12): print(f'{k:20s} {100*v/tot:5.1f} %')
for k, v in node.most_common(30): print(f'{100*v/tot:5.2f} % {v/runs:7.1f} us {k} {shapes[k]}')
print('--- kernels whose output ends in a trailing axis of 2, us per run')
t2 = collections.Counter()
for k, v in node.items():
    sh = shapes[k]
    if sh and sh[0] and sh[0][-1] == 2 and np.prod(sh[0]) > 1000:
        t2[k] = v / runs
print('sum', round(sum(t2.values()), 1), 'of', round(tot / runs, 1))
for k, v in t2.most_common(25): print(round(v, 1), k, shapes[k])
