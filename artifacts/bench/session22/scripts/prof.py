"""ORT profile of refiner.onnx on the load test's 64 scenes, one at a time, 1 thread: time by op type and top nodes."""
import sys, os, json, collections, time, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
path = sys.argv[1] if len(sys.argv) > 1 else 'artifacts/refiner.onnx'
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
s = session(path, profile_prefix='/tmp/s22/prof')
names = [i.name for i in s.get_inputs()]
fl = [{k: f[k] for k in names} for f in feeds]
print('agents', [f['pose'].shape[1] for f in fl][:64], 'lanes', [f[n].shape for n in names for f in fl[:1]])
for f in fl: s.run(None, f)
ev = json.load(open(s.end_profiling()))
byop = collections.Counter(); bynode = collections.Counter(); n = 0; runs = 0
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        byop[e['args']['op_name']] += e['dur']; bynode[e['name'][:-12]] += e['dur']; n += 1
    if e.get('name') == 'model_run': runs += e['dur']
tot = sum(byop.values())
print('runs total ms', runs / 1e3, 'kernel total ms', tot / 1e3, 'kernels/run', n / len(fl))
for k, v in byop.most_common(25): print(f'{k:20s} {100*v/tot:5.1f} %')
print('--- top nodes')
for k, v in bynode.most_common(40): print(f'{100*v/tot:5.2f} % {k}')
print('--- by scope')
sc = collections.Counter()
for k, v in bynode.items():
    parts = k.split('/')
    sc[parts[2] if len(parts) > 3 else '(top-level) ' + parts[-1].split('_')[0]] += v
for k, v in sc.most_common(40): print(f'{100*v/tot:5.1f} % {k}')
print('--- context detail')
sc = collections.Counter(); cnt = collections.Counter()
for k, v in bynode.items():
    parts = k.split('/')
    if len(parts) > 3 and parts[2] == 'context':
        key = '/'.join(parts[3:-1]) or parts[-1].split('_')[0]
        sc[key] += v; cnt[key] += 1
for k, v in sc.most_common(30): print(f'{100*v/tot:5.1f} % n={cnt[k]} {k}')
print('--- kernels per run by scope, and mean us per kernel')
cnt = collections.Counter(); sc = collections.Counter()
for k, v in bynode.items():
    parts = k.split('/')
    key = parts[2] if len(parts) > 3 else '(top)'
    cnt[key] += 1; sc[key] += v
for k, c in cnt.most_common(): print(f'{k:12s} kernels {c:4d}  {100*sc[k]/tot:5.1f} %  {sc[k]/c/len(fl):6.2f} us/kernel')
