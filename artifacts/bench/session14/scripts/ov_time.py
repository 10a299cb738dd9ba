"""Session 14 ad-hoc script: OpenVINO 2026.5 CPU (1 thread, dynamic shapes) on /tmp/s14/feeds.npz (save_feeds.py).
Run from a scratch virtualenv with `pip install openvino numpy`: python ov_time.py REFINER.onnx"""
import sys, time, numpy as np, openvino as ov
d = np.load('/tmp/s14/feeds.npz')
core = ov.Core()
core.set_property('CPU', {'INFERENCE_NUM_THREADS': 1, 'NUM_STREAMS': 1, 'PERFORMANCE_HINT': 'LATENCY',
                          'INFERENCE_PRECISION_HINT': 'f32'})
t0 = time.perf_counter()
cm = core.compile_model(sys.argv[1], 'CPU')
print('compile s', round(time.perf_counter() - t0, 2))
req = cm.create_infer_request()
for n in (10, 16, 32):
    feeds = {k.split('/')[1]: d[k] for k in d.files if k.startswith(f'{n}/') and not k.endswith('__ref')}
    t0 = time.perf_counter(); out = req.infer(feeds); first = time.perf_counter() - t0
    y = list(out.values())[0]
    err = np.abs((y - d[f'{n}/__ref']) * feeds['agent_mask'][:, :, None, None, None]).max()
    for _ in range(20): req.infer(feeds)
    ts = []
    for _ in range(200):
        t = time.perf_counter(); req.infer(feeds); ts.append(time.perf_counter() - t)
    print(n, 'agents: first %.1f ms, p50 %.3f ms, max|ov-ort| %.2e' % (1e3 * first, 1e3 * np.median(ts), err))
