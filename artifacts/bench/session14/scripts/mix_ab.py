"""Session 14 ad-hoc script: two refiner ONNX files on the load test's 64 scenes (one per run, 1 thread, core of the
caller), interleaved in blocks of one pass; optionally with onnxruntime's denormals-as-zero.
Usage: .venv/bin/python artifacts/bench/session14/scripts/mix_ab.py A.onnx B.onnx [ROUNDS]"""
import sys, time, os, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
import onnxruntime as ort
from tools.bench import refiner_feeds
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
def sess(p, daz):
    o = ort.SessionOptions(); o.intra_op_num_threads = o.inter_op_num_threads = 1
    if daz: o.add_session_config_entry('session.set_denormal_as_zero', '1')
    return ort.InferenceSession(p, o, providers=['CPUExecutionProvider'])
runs = {f'{n}{"+daz" if d else ""}': sess(p, d) for n, p in (('A', sys.argv[1]), ('B', sys.argv[2])) for d in (0, 1)}
names = [i.name for i in runs['A'].get_inputs()]
fl = [{k: f[k] for k in names} for f in feeds]
t = {k: [] for k in runs}
for s in runs.values():
    for f in fl: s.run(None, f)
for _ in range(int(sys.argv[3]) if len(sys.argv) > 3 else 5):
    for k, s in runs.items():
        t0 = time.perf_counter()
        for f in fl: s.run(None, f)
        t[k].append(1e3 * (time.perf_counter() - t0) / len(fl))
for k, v in t.items(): print(k, 'ms/scene per pass', [round(x, 3) for x in v], 'median', round(float(np.median(v)), 3))
