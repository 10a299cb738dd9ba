"""Session 14 ad-hoc script: minJointFDE of baseline + a * (refined - baseline) for several a, from `srefiner evaluate
--predictions /tmp/s14/pred_shipped.npz` of the shipped 0.9.1 (per-agent file, scene frame)."""
import numpy as np
d = np.load('/tmp/s14/pred_shipped.npz')
s, gt, b, r = d['agent_scene'], d['gt'], d['baseline'], d['refined']
ns = s.max() + 1
cnt = np.bincount(s, minlength=ns)
def mjfde(pred):
    fde = np.linalg.norm(pred[:, :, -1] - gt[:, None, -1], axis=-1)  # (N, K)
    per = np.zeros((ns, fde.shape[1])); np.add.at(per, s, fde)
    return (per / cnt[:, None]).min(1).mean()
base = mjfde(b)
for a in [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]:
    v = mjfde(b + a * (r - b)); print(a, round(v, 5), f'{100 * (v / base - 1):+.2f} %')
