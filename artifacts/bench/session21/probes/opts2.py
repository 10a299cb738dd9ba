import sys, time, argparse, numpy as np, onnxruntime as ort
from tools.loadtest import _scenes
from service.codec import decode_scene, collate
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=32, cache_dir='.cache/scenes', model_dir='artifacts')
arrs = [decode_scene(p, 0, True, False) for p in _scenes(ns)]
o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1
o.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
if sys.argv[1] == 'daz': o.add_session_config_entry('session.set_denormal_as_zero', '1')
m = sys.argv[2] if len(sys.argv) > 2 else 'artifacts/refiner.onnx'
s = ort.InferenceSession(m, o, providers=['CPUExecutionProvider'])
names = [i.name for i in s.get_inputs()]
feeds = [{k: v for k, v in collate([a]).items() if k in names} for a in arrs]
for f in feeds: s.run(None, f)
T = []
for r in range(16):
    t = time.perf_counter()
    for f in feeds: s.run(None, f)
    T.append((time.perf_counter() - t) / len(feeds))
print(sys.argv[1], m, 'median ms/scene %.3f' % (1e3 * np.median(T)))
