import sys, time, argparse, numpy as np, onnxruntime as ort
from tools.loadtest import _scenes
from service.codec import decode_scene, collate
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=32, cache_dir='.cache/scenes', model_dir='artifacts')
arrs = [decode_scene(p, 0, True, False) for p in _scenes(ns)]
def mk(cfg):
    o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1
    o.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    for k, v in cfg.items(): o.add_session_config_entry(k, v)
    return ort.InferenceSession('artifacts/refiner.onnx', o, providers=['CPUExecutionProvider'])
variants = {'default': {}, 'daz': {'session.set_denormal_as_zero': '1'}}
S = {k: mk(v) for k, v in variants.items()}
names = [i.name for i in S['default'].get_inputs()]
feeds = [{k: v for k, v in collate([a]).items() if k in names} for a in arrs]
ref = {k: [s.run(None, f)[0] for f in feeds] for k, s in S.items()}
print('max diff', max(np.abs(a - b).max() for a, b in zip(ref['default'], ref['daz'])))
T = {k: [] for k in S}
for r in range(12):
    for k, s in S.items():
        t = time.perf_counter()
        for f in feeds: s.run(None, f)
        T[k].append((time.perf_counter() - t) / len(feeds))
for k in T: print(k, 'median ms/scene %.3f' % (1e3 * np.median(T[k])))
