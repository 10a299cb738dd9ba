import sys, argparse, numpy as np, onnxruntime as ort, onnx, collections
from tools.loadtest import _scenes
from service.codec import decode_scene, collate
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=32, cache_dir='.cache/scenes', model_dir='artifacts')
arrs = [decode_scene(p, 0, True, False) for p in _scenes(ns)]
def sess(p, save=None):
    o = ort.SessionOptions(); o.intra_op_num_threads = 1
    if save: o.optimized_model_filepath = save
    return ort.InferenceSession(p, o, providers=['CPUExecutionProvider'])
new = sess(sys.argv[1], '/tmp/s22/new_opt.onnx'); old = sess(sys.argv[2] if len(sys.argv) > 2 else 'artifacts/refiner.onnx')
g = onnx.load('/tmp/s22/new_opt.onnx').graph
print('kernels', len(g.node), collections.Counter(n.op_type for n in g.node).most_common(8))
names = [i.name for i in new.get_inputs()]
groups = [arrs[i:i + 1] for i in range(32)] + [arrs[i:i + 4] for i in range(0, 32, 4)] + [arrs]
# history dropped for some agents: hist_mask all False but present
worst = 0.0
for gset in groups:
    f = {k: v for k, v in collate(gset).items() if k in names}
    a, b = new.run(None, f)[0], old.run(None, f)[0]
    m = f['agent_mask']
    worst = max(worst, float(np.abs(a - b)[m].max()))
print('max |new - shipped| over %d batches (m): %.3g' % (len(groups), worst))
