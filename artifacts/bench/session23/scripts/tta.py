"""tta.py WITH.npz WITHOUT.npz: minJointFDE of the refinements with history, without, and their mean (srefiner evaluate --predictions files)."""
import sys
import numpy as np
a = np.load(sys.argv[1]); b = np.load(sys.argv[2])
assert (a['gt'] == b['gt']).all() and (a['baseline'] == b['baseline']).all()
sc = np.unique(a['agent_scene'], return_inverse=True)[1]; S = sc.max() + 1; cnt = np.bincount(sc)
def mjfde(P):
    e = np.linalg.norm(P[:, :, -1] - a['gt'][:, None, -1], axis=-1)
    f = np.stack([np.bincount(sc, weights=e[:, k], minlength=S) / cnt for k in range(e.shape[1])], 1)
    return f.min(1).mean()
base = mjfde(a['baseline'])
for name, P in [('hist', a['refined']), ('nohist', b['refined']), ('avg', (a['refined'] + b['refined']) / 2)]:
    v = mjfde(P); print(name, round(v, 6), '%+.2f%%' % (100 * (v / base - 1)))
