"""Offline probe: average the refined modes of several refiners (same baseline modes, validation, ONNX outputs
saved by `srefiner evaluate --predictions`) and score minJointFDE / ADE / MR."""
import sys, itertools, numpy as np
def score(modes, gt, scene):
    fde = np.linalg.norm(modes[:, :, -1] - gt[:, None, -1], axis=-1)  # (N, K)
    ade = np.linalg.norm(modes - gt[:, None], axis=-1).mean(-1)
    ns = scene.max() + 1
    cnt = np.bincount(scene, minlength=ns)[:, None]
    jf = np.zeros((ns, modes.shape[1])); ja = np.zeros_like(jf)
    np.add.at(jf, scene, fde); np.add.at(ja, scene, ade)
    jf /= np.maximum(cnt, 1); ja /= np.maximum(cnt, 1)
    k = jf.argmin(1); ok = cnt[:, 0] > 0
    return jf[ok].min(1).mean(), ja[ok][np.arange(ok.sum()), k[ok]].mean()
files = sys.argv[1:]
d = [np.load(f) for f in files]
gt, sc, base = d[0]['gt'], d[0]['agent_scene'], d[0]['baseline']
for x in d: assert np.array_equal(x['gt'], gt) and np.array_equal(x['baseline'], base)
print('input', score(base, gt, sc))
R = [x['refined'] for x in d]
for f, r in zip(files, R): print(f, score(r, gt, sc))
for n in range(2, len(R) + 1):
    for c in itertools.combinations(range(len(R)), n):
        m = np.mean([R[i] for i in c], 0)
        print('mean of', [files[i].split('pred_')[1] for i in c], score(m, gt, sc))
