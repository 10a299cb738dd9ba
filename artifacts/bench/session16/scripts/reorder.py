"""Probe: re-assemble the K worlds by ranking each agent's modes (same rank = same world) and score minJointFDE."""
import sys, numpy as np
d = np.load(sys.argv[1]); key = sys.argv[2] if len(sys.argv) > 2 else 'baseline'
s, gt, x = d['agent_scene'], d['gt'], d[key]
n = s.max() + 1; cnt = np.bincount(s, minlength=n)
def score(y):
    fde = np.linalg.norm(y[:, :, -1] - gt[:, None, -1], axis=-1)
    tot = np.zeros((n, fde.shape[1])); np.add.at(tot, s, fde)
    return (tot / cnt[:, None]).min(1).mean()
def reorder(y, k):
    idx = np.argsort(k, axis=1)
    return np.take_along_axis(y, idx[:, :, None, None], axis=1)
b = score(x); print('input', round(b, 5))
plen = np.linalg.norm(np.diff(x, axis=2), axis=-1).sum(-1)  # (N, K) path length from waypoint 0
print('rank by path length', round(score(reorder(x, plen)), 5))
# lateral: signed turn of the end point relative to the mode-mean direction
mean_dir = x[:, :, -1].mean(1) - x[:, :, 0].mean(1)
mean_dir /= np.linalg.norm(mean_dir, axis=-1, keepdims=True) + 1e-9
rel = x[:, :, -1] - x[:, :, 0].mean(1)[:, None]
lat = rel[..., 0] * -mean_dir[:, None, 1] + rel[..., 1] * mean_dir[:, None, 0]
lon = rel[..., 0] * mean_dir[:, None, 0] + rel[..., 1] * mean_dir[:, None, 1]
print('rank by along (end)', round(score(reorder(x, lon)), 5))
print('rank by lateral (end)', round(score(reorder(x, lat)), 5))
fde = np.linalg.norm(x[:, :, -1] - gt[:, None, -1], axis=-1)
tot = np.zeros(n); np.add.at(tot, s, fde.min(1)); print('oracle per agent', round((tot / cnt).mean(), 5))
