"""Cost per scene: the 64 load-test scenes one per run vs grouped as the server's batcher may group them (consecutive,
max_padding 0.1, up to N scenes), one thread."""
import sys, time, os, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
from service.codec import SceneArrays, collate
from service.batcher import BatchLimits, BatchSize
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
arrs = []
for f in feeds:
    a = f['pose'].shape[1]; l = int(f['lane_mask'][0].sum())
    arrs.append(SceneArrays(np.arange(a), f['pose'][0], f['modes'][0], f['hist_xy'][0], f['hist_mask'][0], f['lanes'][0, :l], f['lane_attr'][0, :l]))
print('agents', [x.num_agents for x in arrs][:20], 'lanes', [x.num_lanes for x in arrs][:10])
s = session('artifacts/refiner.onnx'); names = [i.name for i in s.get_inputs()]
def groups(maxn, pad):
    lim = BatchLimits(maxn, 256, 0, 64, 1, max_padding=pad)
    out, cur, size = [], [], BatchSize()
    for x in arrs:
        one = BatchSize.of([x])
        if cur and lim.fits(size + one): cur.append(x); size = size + one
        else:
            if cur: out.append(cur)
            cur, size = [x], one
    out.append(cur); return out
def cost(gs, reps=3):
    fl = [{k: v for k, v in collate(g).items() if k in names} for g in gs]
    for f in fl: s.run(None, f)
    best = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for f in fl: s.run(None, f)
        best.append((time.perf_counter() - t0) / 64)
    return 1e3 * np.median(best)
for rnd in range(2):
    for maxn, pad in ((1, 0.1), (4, 0.1), (8, 0.1), (8, 0.3), (8, 1.0)):
        gs = groups(maxn, pad)
        print(f'max {maxn} scenes, padding {pad}: {len(gs)} batches ({64/len(gs):.2f} scenes each), {cost(gs):.3f} ms/scene')
