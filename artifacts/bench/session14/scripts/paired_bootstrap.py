"""Session 14 ad-hoc script: paired bootstrap over scenes of the minJointFDE difference between refiners.
Usage: python paired_bootstrap.py A.npz B.npz [...] (files of `srefiner evaluate --predictions`, same data root);
prints each file's minJointFDE and refined-minus-input change with a 95 % interval, and, for every file after the first, the mean per-scene difference to the first
with a 95 % interval from 2,000 resamples of the scenes."""
import sys
import numpy as np

def per_scene(path):
    d = np.load(path)
    s, gt = d['agent_scene'], d['gt']
    n = s.max() + 1
    out = {}
    for key in ('baseline', 'refined'):
        fde = np.linalg.norm(d[key][:, :, -1] - gt[:, None, -1], axis=-1)
        tot = np.zeros((n, fde.shape[1])); np.add.at(tot, s, fde)
        out[key] = (tot / np.bincount(s, minlength=n)[:, None]).min(1)
    return out

ref = per_scene(sys.argv[1])
rng = np.random.default_rng(0)
idx = rng.integers(0, len(ref['refined']), (2000, len(ref['refined'])))
def interval(diff, base):
    boot = diff[idx].mean(1)
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return f"{100 * diff.mean() / base:+.3f} % of the input, 95 % [{100 * lo / base:+.3f}, {100 * hi / base:+.3f}] %"

base = ref['baseline'].mean()
for p in sys.argv[1:]:
    o = per_scene(p)
    print(f"{p}: input {base:.5f}, refined {o['refined'].mean():.5f}: {interval(o['refined'] - o['baseline'], base)}")
for p in sys.argv[2:]:
    o = per_scene(p)
    assert np.array_equal(o['baseline'], ref['baseline']), 'different inputs'
    diff = o['refined'] - ref['refined']
    print(f"{p} minus {sys.argv[1]}: {diff.mean():+.5f} m, {interval(diff, base)}")
