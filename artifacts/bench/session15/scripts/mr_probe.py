"""Session 15 probe: where the refiner's miss rate goes worse (per scored agent of one `evaluate --predictions` file)."""
import sys, numpy as np
from model.metrics import miss_threshold
d = np.load(sys.argv[1]); gt = d['gt']; sc = d['agent_scene']
def stats(m):
    e = m[:, :, -1] - gt[:, None, -1]                      # (N, K, 2)
    v = gt[:, -1] - gt[:, -2]; h = np.arctan2(v[:, 1], v[:, 0]); sp = np.linalg.norm(v, axis=-1) / 0.1
    c, s = np.cos(h)[:, None], np.sin(h)[:, None]
    lon, lat = e[..., 0] * c + e[..., 1] * s, -e[..., 0] * s + e[..., 1] * c
    miss = (np.abs(lat) > 1) | (np.abs(lon) > miss_threshold(sp)[:, None])
    fde = np.linalg.norm(e, axis=-1)                       # (N, K)
    # per scene joint FDE per world
    ns = sc.max() + 1
    jf = np.zeros((ns, 6)); np.add.at(jf, sc, fde); cnt = np.bincount(sc, minlength=ns)[:, None]; jf /= np.maximum(cnt, 1)
    jm = np.zeros((ns, 6)); np.add.at(jm, sc, miss.astype(float)); jm /= np.maximum(cnt, 1)
    best = jf.argmin(1)
    spread = np.linalg.norm(m[:, :, None, -1] - m[:, None, :, -1], axis=-1).mean((1, 2))
    lonb = np.take_along_axis(lon, best[sc][:, None], 1)[:, 0]; latb = np.take_along_axis(lat, best[sc][:, None], 1)[:, 0]
    return dict(mr=jm.min(1)[cnt[:, 0] > 0].mean(), fde=jf.min(1)[cnt[:, 0] > 0].mean(), spread=spread.mean(),
                lat_miss=(np.abs(latb) > 1).mean(), lon_miss=(np.abs(lonb) > miss_threshold(sp)).mean(),
                abs_lat=np.abs(latb).mean(), abs_lon=np.abs(lonb).mean(), mean_lon=lonb.mean())
for k in ('baseline', 'refined'):
    print(k, {a: round(float(b), 5) for a, b in stats(d[k]).items()})
