import sys, time, argparse, numpy as np, onnxruntime as ort
from tools.loadtest import _scenes
from service.codec import decode_scene, collate
ns = argparse.Namespace(synthetic=False, data_root='/tmp/val_root', recording='DR_USA_Roundabout_FT/vehicle_tracks_008', num_scenes=64, cache_dir='.cache/scenes', model_dir='artifacts')
arrs = [decode_scene(p, 0, True, False) for p in _scenes(ns)]
def mk(p):
    o = ort.SessionOptions(); o.intra_op_num_threads = 1; o.inter_op_num_threads = 1
    return ort.InferenceSession(p, o, providers=['CPUExecutionProvider'])
S = {'old': mk(sys.argv[1]), 'new': mk(sys.argv[2])}
names = [i.name for i in S['old'].get_inputs()]
for b in (1, 4):
    feeds = [{k: v for k, v in collate(arrs[i:i + b]).items() if k in names} for i in range(0, 64, b)]
    for s in S.values():
        for f in feeds: s.run(None, f)
    T = {k: [] for k in S}
    for r in range(int(sys.argv[3])):
        for k in (('old', 'new') if r % 2 else ('new', 'old')):
            t = time.perf_counter()
            for f in feeds: S[k].run(None, f)
            T[k].append((time.perf_counter() - t) / 64)
    r = np.array(T['new']) / np.array(T['old'])
    print('batch %d: old %.3f new %.3f ms/scene (medians); new/old per round median %.3f, new faster in %d/%d rounds' % (b, 1e3 * np.median(T['old']), 1e3 * np.median(T['new']), np.median(r), (r < 1).sum(), len(r)))
