"""Session 14 ad-hoc script: writes /tmp/s14/feeds.npz (the bench scene tiled to 10 / 16 / 32 agents, with onnxruntime's
outputs of artifacts/refiner.onnx) for ov_time.py / ov_static.py. Usage: .venv/bin/python save_feeds.py"""
import sys, warnings; warnings.filterwarnings('ignore'); sys.path.insert(0, '.')
import numpy as np
from tools.client_cli import load_scenes
from tools.bench import session, refiner_feeds, resize_agents, _feed
sc = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 8, '.cache/scenes')
feeds = refiner_feeds(sc, 'artifacts')
out = {}
for n in (10, 16, 32):
    f = resize_agents(feeds[0], n)
    s = session('artifacts/refiner.onnx'); ff = _feed(s, f)
    for k, v in ff.items(): out[f'{n}/{k}'] = v
    out[f'{n}/__ref'] = s.run(None, ff)[0]
np.savez('/tmp/s14/feeds.npz', **out)
