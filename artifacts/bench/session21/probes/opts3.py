import sys, time, argparse, numpy as np, onnxruntime as ort
from tools.loadtest import _scenes
from service.codec import decode_scene, collate
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=32, cache_dir='.cache/scenes', model_dir='artifacts')
arrs = [decode_scene(p, 0, True, False) for p in _scenes(ns)]
def den():
    x = np.full(200000, 1e-39, np.float32); t = time.perf_counter()
    for _ in range(20): y = x * np.float32(0.5)
    return (time.perf_counter() - t) * 1e3
print('numpy denormal ms before any run', den())
def mk(daz):
    o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1
    if daz: o.add_session_config_entry('session.set_denormal_as_zero', '1')
    return ort.InferenceSession('artifacts/refiner.onnx', o, providers=['CPUExecutionProvider'])
S = {'default': mk(False), 'daz': mk(True)}
print('numpy denormal ms after creating sessions', den())
names = [i.name for i in S['default'].get_inputs()]
feeds = [{k: v for k, v in collate([a]).items() if k in names} for a in arrs]
for f in feeds: S['default'].run(None, f)
print('after default runs', den())
for f in feeds: S['daz'].run(None, f)
print('after daz runs', den())
T = {k: [] for k in S}
order = list(S)
for r in range(30):
    for k in (order if r % 2 else order[::-1]):
        t = time.perf_counter()
        for f in feeds: S[k].run(None, f)
        T[k].append((time.perf_counter() - t) / len(feeds))
for k in T: print(k, 'median ms/scene %.3f' % (1e3 * np.median(T[k])))
r = np.array(T['daz']) / np.array(T['default']); print('ratio daz/default per round median %.3f, lower in %d/30' % (np.median(r), (r < 1).sum()))
