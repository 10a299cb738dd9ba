import sys, time, argparse, numpy as np, onnxruntime as ort
from tools.loadtest import _scenes
from service.codec import decode_scene, collate
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=32, cache_dir='.cache/scenes', model_dir='artifacts')
arrs = [decode_scene(p, 0, True, False) for p in _scenes(ns)]
o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1
s = ort.InferenceSession('artifacts/refiner.onnx', o, providers=['CPUExecutionProvider'])
names = [i.name for i in s.get_inputs()]
def fd(group): return {k: v for k, v in collate(group).items() if k in names}
sets = {b: [fd(arrs[i:i + b]) for i in range(0, 32, b)] for b in (1, 2, 4)}
for b, fs in sets.items():
    for f in fs: s.run(None, f)
T = {b: [] for b in sets}
for r in range(20):
    for b, fs in sets.items():
        t = time.perf_counter()
        for f in fs: s.run(None, f)
        T[b].append((time.perf_counter() - t) / 32)
for b in T: print('batch', b, 'median ms/scene %.3f' % (1e3 * np.median(T[b])))
