"""kernels.py: what prof_large.py and prof_ops.py share (session 25): the load test's 64 scenes as refiner feeds,
and onnxruntime's per-kernel profile of a graph run over some of them."""
import collections, json, os, sys
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes


def load_feeds():
    """The 64 load-test scenes (DR_USA_Roundabout_FT/vehicle_tracks_008) as refiner feeds."""
    scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
    return refiner_feeds(scenes, 'artifacts')


def profile(onnx, feeds, keep, runs, prefix):
    """Run `onnx` `runs` times over the feeds for which keep(feed) holds; returns (per kernel: summed us, operator,
    output shapes; kernels per node; number of inferences)."""
    s = session(onnx, profile_prefix=prefix)
    names = [i.name for i in s.get_inputs()]
    fs = [{k: f[k] for k in names} for f in feeds if keep(f)]
    for _ in range(runs):
        for f in fs: s.run(None, f)
    node = collections.Counter(); op = {}; shapes = {}; cnt = collections.Counter()
    for e in json.load(open(s.end_profiling())):
        if e.get('cat') == 'Node' and e['name'].endswith('_kernel_time'):
            n = e['name'][:-12]; node[n] += e['dur']; op[n] = e['args']['op_name']; cnt[op[n]] += 1
            shapes[n] = [list(o.values())[0] for o in e['args'].get('output_type_shape', [])]
    return node, op, shapes, cnt, runs * len(fs)
