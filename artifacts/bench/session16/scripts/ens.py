"""Average the refined outputs of several refiners (same inputs) and score minJointFDE per scene."""
import sys, numpy as np
def load(p): return np.load(p)
fs = [load(p) for p in sys.argv[1:]]
d0 = fs[0]; s, gt = d0['agent_scene'], d0['gt']; n = s.max()+1
def score(x):
    fde = np.linalg.norm(x[:, :, -1] - gt[:, None, -1], axis=-1)
    tot = np.zeros((n, fde.shape[1])); np.add.at(tot, s, fde)
    return (tot / np.bincount(s, minlength=n)[:, None]).min(1).mean()
b = score(d0['baseline'])
for p, f in zip(sys.argv[1:], fs):
    assert np.array_equal(f['baseline'], d0['baseline'])
    print(p, f"{score(f['refined']):.5f} {100*(score(f['refined'])/b-1):+.3f} %")
avg = np.mean([f['refined'] for f in fs], 0)
print('mean of all', f"{score(avg):.5f} {100*(score(avg)/b-1):+.3f} %", 'input', f'{b:.5f}')
for a in (1.5, 2.0):
    x = d0['baseline'] + a*(avg - d0['baseline'])
    print('scaled', a, f"{score(x):.5f} {100*(score(x)/b-1):+.3f} %")
