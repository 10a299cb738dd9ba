"""Session 13 ad-hoc script, archived as it ran. Max |difference| between the outputs of two ONNX files of one model
(baseline, or refiner fed the shipped baseline's modes) on 120 real validation scenes in batches of 8 (padded).
Usage: .venv/bin/python artifacts/bench/session13/scripts/old_vs_new_onnx.py baseline|refiner OLD.onnx NEW.onnx"""
import sys, warnings, numpy as np; warnings.filterwarnings('ignore'); sys.path.insert(0, '.')
from tools.client_cli import load_scenes
from tools.bench import session, _feed
from model.data.scene import collate
kind, a, b = sys.argv[1], session(sys.argv[2]), session(sys.argv[3])
base = session('artifacts/baseline.onnx')
mx, n = 0.0, 0
for rec in ['DR_USA_Roundabout_FT/vehicle_tracks_008', 'DR_USA_Intersection_MA/vehicle_tracks_011']:
    sc = load_scenes('/tmp/val_root', rec, 60, '.cache/scenes')
    for i in range(0, len(sc), 8):
        f = collate(sc[i:i + 8]).as_dict()
        if kind == 'refiner':
            f['modes'] = base.run(None, _feed(base, f))[0]
        ra, rb = a.run(None, _feed(a, f)), b.run(None, _feed(b, f))
        m = f['agent_mask'][:, :, None, None, None]
        mx = max(mx, float(np.abs((ra[0] - rb[0]) * m).max()), *(float(np.abs(x - y).max()) for x, y in zip(ra[1:], rb[1:])))
        n += len(sc[i:i + 8])
print(kind, 'scenes', n, 'max |old-new| over every output', mx)
