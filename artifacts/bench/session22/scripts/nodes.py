"""List the kernels of one profiled run in order: name, op, output shape."""
import sys, os, json
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
path = sys.argv[1] if len(sys.argv) > 1 else 'artifacts/refiner.onnx'
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes[:1], 'artifacts')
s = session(path, profile_prefix='/tmp/s22/nprof')
names = [i.name for i in s.get_inputs()]
f = {k: feeds[0][k] for k in names}
s.run(None, f)
ev = json.load(open(s.end_profiling()))
n = 0
for e in ev:
    if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
        n += 1
        a = e['args']
        print(n, a['op_name'], e['name'][:-12], [list(o.values())[0] if isinstance(o, dict) else o for o in a.get('output_type_shape', [])])
