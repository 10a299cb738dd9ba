"""Session 14 ad-hoc script: two refiner ONNX files on the load test's 64 scenes, alternating A, B on every scene
(drift-proof), 1 thread; prints the B / A ratio of total time per pass and over all passes.
Usage: .venv/bin/python artifacts/bench/session14/scripts/pair_ab.py A.onnx B.onnx [PASSES]"""
import sys, time, os, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
a, b = session(sys.argv[1]), session(sys.argv[2])
names = [i.name for i in a.get_inputs()]
fl = [{k: f[k] for k in names} for f in feeds]
for f in fl: a.run(None, f); b.run(None, f)
ta, tb = [], []
for p in range(int(sys.argv[3]) if len(sys.argv) > 3 else 10):
    sa = sb = 0.0
    for i, f in enumerate(fl):
        first, second = (a, b) if (i + p) % 2 == 0 else (b, a)
        t0 = time.perf_counter(); first.run(None, f); t1 = time.perf_counter(); second.run(None, f); t2 = time.perf_counter()
        if first is a: sa += t1 - t0; sb += t2 - t1
        else: sb += t1 - t0; sa += t2 - t1
    ta.append(sa); tb.append(sb)
print('A ms/scene', round(1e3 * sum(ta) / len(ta) / len(fl), 3), 'B ms/scene', round(1e3 * sum(tb) / len(tb) / len(fl), 3))
print('B / A per pass', [round(y / x, 3) for x, y in zip(ta, tb)], 'overall', round(sum(tb) / sum(ta), 4))
