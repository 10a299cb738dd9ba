"""Session 17 ad-hoc script, archived as it ran: what padding costs when the batcher groups the scenes that happen to
be queued together. The load test's 64 real scenes (FT 008); 12 random groups of 2 / 4 / 8, each run as one padded
batch and one scene at a time (one-thread onnxruntime, the shipped refiner fed the shipped baseline's modes); how many
groups the server's --max-batch-padding 0.1 would let share a batch. Usage (repo root): .venv/bin/python <this>"""
import sys, time
import numpy as np
sys.path.insert(0, ".")
from tools.bench import refiner_feeds, session, _pad_batch
from tools.client_cli import load_scenes
scenes = load_scenes("/tmp/val_root", "DR_USA_Roundabout_FT/vehicle_tracks_008", 64, ".cache/scenes")
feeds = refiner_feeds(scenes, "artifacts")
s = session("artifacts/refiner.onnx"); names = [i.name for i in s.get_inputs()]
A = np.array([f["pose"].shape[1] for f in feeds]); L = np.array([f["lanes"].shape[1] for f in feeds])
print("agents mean", A.mean(), "min/max", A.min(), A.max(), "lanes mean", L.mean(), L.min(), L.max())
rng = np.random.default_rng(0)
def t(fn, n=5):
    fn(); ts = []
    for _ in range(n):
        a = time.perf_counter(); fn(); ts.append(time.perf_counter() - a)
    return np.median(ts)
for g in (2, 4, 8):
    rb, ok = [], 0
    for rep in range(12):
        idx = rng.choice(len(feeds), g, replace=False)
        grp = [feeds[i] for i in idx]
        a = A[idx]; l = L[idx]
        pad_ok = g * a.max() <= 1.1 * a.sum() and g * l.max() <= 1.1 * l.sum()
        ok += pad_ok
        batch = _pad_batch(grp, names); single = [{k: f[k] for k in names} for f in grp]
        tb = t(lambda: s.run(None, batch)); ts = t(lambda: [s.run(None, f) for f in single])
        rb.append(tb / ts)
    print(f"group {g}: batched/single per scene median {np.median(rb):.3f} (range {min(rb):.2f}-{max(rb):.2f}); pass 10% rule {ok}/12")
