"""Per-scene refiner time, one scene per run, over the load test's 64 scenes, one thread; then 2 threads concurrently."""
import sys, time, os, threading, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
s = session('artifacts/refiner.onnx'); names = [i.name for i in s.get_inputs()]
fl = [{k: f[k] for k in names} for f in feeds]
print('agents mean', np.mean([f['pose'].shape[1] for f in fl]))
for f in fl: s.run(None, f)
def loop(sess, reps, out):
    t0 = time.perf_counter()
    for _ in range(reps):
        for f in fl: sess.run(None, f)
    out.append((time.perf_counter() - t0) / (reps * len(fl)))
o = []; loop(s, 3, o); print('1 thread ms/scene', round(1e3 * o[0], 3))
s2 = session('artifacts/refiner.onnx')
for f in fl: s2.run(None, f)
o = []; th = [threading.Thread(target=loop, args=(x, 3, o)) for x in (s, s2)]
t0 = time.perf_counter(); [t.start() for t in th]; [t.join() for t in th]
w = time.perf_counter() - t0
print('2 threads ms/scene per thread', [round(1e3 * x, 3) for x in o], 'throughput scenes/s', round(2 * 3 * 64 / w, 1))
o = []; loop(s, 3, o); print('1 thread again ms/scene', round(1e3 * o[0], 3))
o = []; th = [threading.Thread(target=loop, args=(x, 3, o)) for x in (s, s)]
t0 = time.perf_counter(); [t.start() for t in th]; [t.join() for t in th]
w = time.perf_counter() - t0
print('2 threads ONE shared session ms/scene', [round(1e3 * x, 3) for x in o], 'throughput scenes/s', round(2 * 3 * 64 / w, 1))
o = []; th = [threading.Thread(target=loop, args=(x, 3, o)) for x in (s, s2)]
t0 = time.perf_counter(); [t.start() for t in th]; [t.join() for t in th]
w = time.perf_counter() - t0
print('2 threads two sessions again', [round(1e3 * x, 3) for x in o], 'throughput scenes/s', round(2 * 3 * 64 / w, 1))
