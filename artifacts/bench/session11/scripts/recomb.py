"""Session 11 probe: minJointFDE of the baseline's modes re-paired into worlds by a shared rank (no training)."""
import sys; sys.path.insert(0, "/work/main")
import numpy as np
from pathlib import Path
from model import paths
from model.batching import batches_by_key, subset_indices
from model.data.dataset import SceneDataset
from model.data.scene import collate
from model.data.split import val_recordings
from model.metrics import joint_ade_fde
from model.refiner.data import Predictions
root = Path("/tmp/val_root")
recs = val_recordings(root)
ds = SceneDataset(paths.SCENE_CACHE, recs, data_root=root)
preds = Predictions(paths.BASELINE_PREDICTIONS, recs)
sums = {}; n = 0
def add(name, modes, b):
    sc = b.scored & b.agent_mask
    _, j = joint_ade_fde(modes, b.fut_xy, sc)
    has = sc.sum(1) > 0
    sums[name] = sums.get(name, 0.0) + float(j.min(1)[has].sum())
    return has
for idx in batches_by_key(subset_indices(len(ds), 0, 0), [""] * len(ds), 64):
    b = collate([ds[int(i)] for i in idx])
    m = preds.batch([ds.scene_id(int(i)) for i in idx], b.pose.shape[1])  # (B,A,K,T,2)
    has = add("input", m, b); n += int(has.sum())
    c, s = np.cos(b.pose[..., 2]), np.sin(b.pose[..., 2])
    d = m[:, :, :, -1, :] - b.pose[:, :, None, :2]
    prog = d[..., 0] * c[..., None] + d[..., 1] * s[..., None]   # (B,A,K)
    lat = -d[..., 0] * s[..., None] + d[..., 1] * c[..., None]
    for name, key in (("rank_progress", prog), ("rank_lateral", lat)):
        order = np.argsort(key, axis=2)
        add(name, np.take_along_axis(m, order[..., None, None], axis=2), b)
    # keep the first `keep` worlds (decoder order), fill the rest with evenly spaced rank-sorted worlds
    order = np.argsort(prog, axis=2)
    srt = np.take_along_axis(m, order[..., None, None], axis=2)
    for keep in (3, 4, 5):
        mix = np.concatenate([m[:, :, :keep], srt[:, :, np.linspace(0, 5, 6 - keep).round().astype(int)]], axis=2)
        add(f"keep{keep}+sorted", mix, b)
print(n, {k: round(v / n, 5) for k, v in sums.items()})
