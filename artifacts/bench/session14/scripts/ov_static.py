"""Session 14 ad-hoc script: OpenVINO 2026.5 CPU compiled for each static input shape of /tmp/s14/feeds.npz.
Run from a scratch virtualenv with `pip install openvino numpy`: python ov_static.py REFINER.onnx"""
import sys, time, numpy as np, openvino as ov
d = np.load('/tmp/s14/feeds.npz')
core = ov.Core()
core.set_property('CPU', {'INFERENCE_NUM_THREADS': 1, 'NUM_STREAMS': 1, 'PERFORMANCE_HINT': 'LATENCY'})
for n in (10, 16):
    feeds = {k.split('/')[1]: d[k] for k in d.files if k.startswith(f'{n}/') and not k.endswith('__ref')}
    m = core.read_model(sys.argv[1])
    m.reshape({k: list(v.shape) for k, v in feeds.items()})
    t0 = time.perf_counter(); cm = core.compile_model(m, 'CPU'); c = time.perf_counter() - t0
    req = cm.create_infer_request()
    y = list(req.infer(feeds).values())[0]
    err = np.abs((y - d[f'{n}/__ref']) * feeds['agent_mask'][:, :, None, None, None]).max()
    for _ in range(20): req.infer(feeds)
    ts = []
    for _ in range(300):
        t = time.perf_counter(); req.infer(feeds); ts.append(time.perf_counter() - t)
    print(n, 'agents static: compile %.2f s, p50 %.3f ms, max|ov-ort| %.2e' % (c, 1e3 * np.median(ts), err))
