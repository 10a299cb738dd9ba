import sys, os, time, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
paths = sys.argv[1:] or ['artifacts/refiner.onnx']
ss = [session(p) for p in paths]
names = [i.name for i in ss[0].get_inputs()]
fl = [{k: f[k] for k in names} for f in feeds]
for s in ss:
    for f in fl: s.run(None, f)
res = {p: [] for p in paths}
for r in range(8):
    for p, s in zip(paths, ss):
        t0 = time.perf_counter()
        for f in fl: s.run(None, f)
        res[p].append((time.perf_counter() - t0) / len(fl) * 1e3)
for p in paths: print(p, 'ms/scene median', round(float(np.median(res[p])), 3), [round(x, 2) for x in res[p]])
