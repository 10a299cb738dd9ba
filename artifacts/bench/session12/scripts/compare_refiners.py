"""Session 12 ad-hoc script, archived as it ran. Refiner ONNX files against the shipped one in blocks
(tools.bench.compare_graphs) at 8 / 10 / 16 / 32 agents, FT 008. Usage from the repository root:
.venv/bin/python artifacts/bench/session12/scripts/compare_refiners.py ITERS A.onnx [B.onnx ...]"""
import sys, json, warnings; warnings.filterwarnings('ignore'); sys.path.insert(0, '.')
from tools.client_cli import load_scenes
from tools.bench import refiner_feeds, resize_agents, session, compare_graphs

scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 8, '.cache/scenes')
f0 = refiner_feeds(scenes, 'artifacts')[0]
shipped = session('artifacts/refiner.onnx')
for path in sys.argv[2:]:
    other = session(path)
    for n in (8, 10, 16, 32):
        r = compare_graphs(other, shipped, resize_agents(f0, n), int(sys.argv[1]))
        print(path, json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}))
