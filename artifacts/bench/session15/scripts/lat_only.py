"""Session 15 probe: keep the refiner's correction across each baseline mode's path and scale the along-path part by a."""
import sys, numpy as np
sys.argv, f = sys.argv[:1], sys.argv[1]
d = np.load(f); b, r = d['baseline'], d['refined']
tan = np.gradient(b, axis=2)                                   # (N, K, T, 2) path tangent of the input mode
n = np.linalg.norm(tan, axis=-1, keepdims=True); ok = n > 1e-3
u = np.where(ok, tan / np.maximum(n, 1e-9), 0.0)
delta = r - b
along = (delta * u).sum(-1, keepdims=True) * u
for a in (0.0, 0.5, 1.0):
    m = b + (delta - along) + a * along
    m = np.where(ok, m, r)  # standing agents: keep the refiner's whole correction
    np.savez(f'/tmp/s15/lat_{a}.npz', agent_scene=d['agent_scene'], gt=d['gt'], baseline=b, refined=m)
