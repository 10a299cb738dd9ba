"""2 inference threads (separate sessions) + a GIL-holding Python thread at ~40% duty: throughput vs switch interval."""
import sys, time, os, threading, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
ss = [session('artifacts/refiner.onnx') for _ in range(2)]
names = [i.name for i in ss[0].get_inputs()]
fl = [{k: f[k] for k in names} for f in feeds]
for s in ss:
    for f in fl: s.run(None, f)
def infer(sess, out, stop):
    n = 0
    while not stop.is_set():
        for f in fl[:16]: sess.run(None, f); n += 1
    out.append(n)
def busy(stop, duty):
    while not stop.is_set():
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 0.002 * duty: sum(i * i for i in range(50))  # pure Python, holds the GIL
        time.sleep(0.002 * (1 - duty))
for sw in (0.005, 0.0005, 0.005, 0.0005):
    for duty in (0.0, 0.4):
        sys.setswitchinterval(sw)
        stop = threading.Event(); out = []
        th = [threading.Thread(target=infer, args=(s, out, stop)) for s in ss]
        if duty: th.append(threading.Thread(target=busy, args=(stop, duty)))
        [t.start() for t in th]; time.sleep(6); stop.set(); [t.join() for t in th]
        print(f'switch {sw*1e3:.1f} ms, busy duty {duty}: {sum(out)/6:.0f} scenes/s')
