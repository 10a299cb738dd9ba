"""Session 14 ad-hoc script: onnxruntime profile of one ONNX refiner on the bench's 10-agent scene, 1 thread;
kernel time summed by op type and by module prefix of the node name.
Usage: .venv/bin/python artifacts/bench/session14/scripts/profile_blocks.py REFINER.onnx [ITERS] [NAME DEPTH]"""
import sys, json, collections, tempfile, os, warnings; warnings.filterwarnings('ignore'); sys.path.insert(0, '.')
from tools.client_cli import load_scenes
from tools.bench import session, refiner_feeds, resize_agents, _feed
path, iters = sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 200
DEPTH = int(sys.argv[3]) if len(sys.argv) > 3 else 2
sc = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 8, '.cache/scenes')
f = resize_agents(refiner_feeds(sc, 'artifacts')[0], 10)
tmp = tempfile.mkdtemp()
s = session(path, profile_prefix=os.path.join(tmp, 'p'))
for _ in range(iters):
    s.run(None, _feed(s, f))
ev = json.load(open(s.end_profiling()))
k = [e for e in ev if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time')]
by_op, by_mod, total = collections.Counter(), collections.Counter(), 0.0
for e in k:
    d = e['dur'] / iters; total += d
    by_op[e['args']['op_name']] += d
    name = e['name'][:-len('_kernel_time')]
    parts = [p for p in name.split('/') if p]
    by_mod['/'.join(parts[:DEPTH]) if len(parts) > 1 else '(top)'] += d
n = len(k) / iters
print(f'kernels/inference {n:.0f}, kernel time {total:.0f} us/inference')
print('by op:', [(o, round(t)) for o, t in by_op.most_common(20)])
print('by module:'); [print(f'  {m:60s} {t:7.0f} us') for m, t in by_mod.most_common(45)]
