import sys, os, time, numpy as np, heapq
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
s = session('artifacts/refiner.onnx')
names = [i.name for i in s.get_inputs()]
fs = [{k: f[k] for k in names} for f in feeds]
for f in fs: s.run(None, f)
t = np.zeros(len(fs))
for _ in range(5):
    for i, f in enumerate(fs):
        a = time.perf_counter(); s.run(None, f); t[i] += time.perf_counter() - a
t = t / 5 * 1e3
ag = np.array([f['pose'].shape[1] for f in fs])
print('agents', ag.tolist()); print('ms', np.round(t, 2).tolist())
print('mean', t.mean(), 'cv', t.std() / t.mean())
np.save('/tmp/s23/svc.npy', t)
# closed loop sim: 8 clients, 2 servers, FIFO, service = a*t + b, scaled to 423/s
rng = np.random.default_rng(0)
def sim(scale, over, n=200000, c=8, w=2, det=False):
    free = [0.0] * w; q = []
    # each client: issue immediately after completion; scenes drawn cyclically per client
    lat = []; now = 0.0
    # event-driven: since FIFO and closed loop, simulate with arrival queue
    import collections
    arrivals = [(0.0, k) for k in range(c)]
    heapq.heapify(arrivals)
    idx = 0
    while len(lat) < n:
        at, k = heapq.heappop(arrivals)
        st = max(at, min(free)); j = free.index(min(free))
        sv = scale * t[idx % len(t)] + over; idx += 1
        free[j] = st + sv
        lat.append(free[j] - at)
        heapq.heappush(arrivals, (free[j], k))
    lat = np.array(lat[1000:]); thr = len(lat) / (max(free) - 0)
    return lat
for scale, over in [(1.0, 0.0), (1.0, 2.0), (1.5, 0.7)]:
    lat = sim(scale, over)
    X = 8 / lat.mean() * 1e3
    print(f'scale {scale} over {over}: X {X:.0f}/s mean {lat.mean():.1f} p50 {np.percentile(lat,50):.1f} p90 {np.percentile(lat,90):.1f} p99 {np.percentile(lat,99):.1f} ratio {np.percentile(lat,99)/lat.mean():.2f}')
