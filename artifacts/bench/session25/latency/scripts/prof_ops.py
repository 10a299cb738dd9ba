import sys, os, json, collections
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
s = session('artifacts/refiner.onnx', profile_prefix='/tmp/s25/po')
names = [i.name for i in s.get_inputs()]
fs = [{k: f[k] for k in names} for f in feeds if f['agent_mask'].sum() >= 13]
for _ in range(5):
    for f in fs: s.run(None, f)
ev = json.load(open(s.end_profiling()))
node = collections.Counter(); shapes = {}; op = {}; cnt = collections.Counter()
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        n = e['name'][:-12]; node[n] += e['dur']; op[n] = e['args']['op_name']; cnt[op[n]] += 1
        shapes[n] = [list(o.values())[0] for o in e['args'].get('output_type_shape', [])]
tot = sum(node.values()); runs = 5 * len(fs)
print('kernel us/run %.0f, kernels/run %.0f' % (tot / runs, sum(cnt.values()) / runs))
for o in sys.argv[1:]:
    items = [(v, n) for n, v in node.items() if op[n] == o]
    print(f'== {o}: {100*sum(v for v,_ in items)/tot:.1f} %, {cnt[o]/runs:.0f} kernels/run')
    for v, n in sorted(items, reverse=True)[:12]: print(f'   {v/runs:6.1f} us {n} {shapes[n]}')
