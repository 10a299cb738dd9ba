"""Session 17 ad-hoc script, archived as it ran (paths of this machine): p50 of blocks of RUNS runs of each ONNX refiner,
the files taking turns for ROUNDS rounds on the bench scene tiled to N agents (one-thread onnxruntime); prints the
median / p10 / min of the rounds' p50s and the median of the per-round ratio to the first file.
Usage: ROUNDS=60 RUNS=20 python interleaved_blocks.py N first.onnx other.onnx ..."""
import sys, time, numpy as np
sys.path.insert(0, "/work/main")
from tools.bench import refiner_feeds, session, resize_agents
from tools.client_cli import load_scenes
paths = sys.argv[2:]; n = int(sys.argv[1])
scenes = load_scenes("/tmp/val_root", "DR_USA_Roundabout_FT/vehicle_tracks_008", 8, "/work/main/.cache/scenes")
feeds = refiner_feeds(scenes, "/work/main/artifacts")
f = resize_agents(feeds[0], n)
ss = []
for p in paths:
    s = session(p); names = [i.name for i in s.get_inputs()]; ss.append((s, {k: f[k] for k in names}))
res = {p: [] for p in paths}
for rnd in range(int(__import__("os").environ.get("ROUNDS", 6))):
    for p, (s, ff) in zip(paths, ss):
        for _ in range(10): s.run(None, ff)
        ts = []
        for _ in range(int(__import__("os").environ.get("RUNS", 100))):
            a = time.perf_counter(); s.run(None, ff); ts.append(time.perf_counter() - a)
        res[p].append(np.percentile(ts, 50) * 1e3)
for p in paths: r = np.array(res[p]); base = np.array(res[paths[0]]); print(f"median {np.median(r):6.3f}  p10 {np.percentile(r, 10):6.3f}  min {r.min():6.3f} ms  ratio-to-first per round median {np.median(r / base):.3f} (IQR {np.percentile(r / base, 25):.3f}-{np.percentile(r / base, 75):.3f})  {p}")
