import sys, os, time, numpy as np
sys.path.insert(1, '/work/main'); os.chdir('/work/main')
from tools.bench import refiner_feeds, session
from tools.client_cli import load_scenes
scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 64, '.cache/scenes')
feeds = refiner_feeds(scenes, 'artifacts')
for onnx in sys.argv[1:]:
    s = session(onnx)
    names = [i.name for i in s.get_inputs()]
    fs = [{k: f[k] for k in names} for f in feeds]
    for f in fs: s.run(None, f)
    ts=[]
    for _ in range(5):
        t=time.perf_counter()
        for f in fs: s.run(None, f)
        ts.append((time.perf_counter()-t)/len(fs)*1e3)
    print(onnx, 'ms/scene', [round(x,3) for x in ts])
