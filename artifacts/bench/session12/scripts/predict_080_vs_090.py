"""Session 12 ad-hoc script, archived as it ran. Predict (baseline 1.0.2, then a refiner) with 0.9.0 against 0.8.0,
in blocks with the pairs taking turns (tools.bench.compare_graphs), 10 agents, FT 008. Usage from the repository
root: .venv/bin/python artifacts/bench/session12/scripts/predict_080_vs_090.py <0.8.0's refiner.onnx> ITERS"""
import sys, json, warnings; warnings.filterwarnings('ignore'); sys.path.insert(0, '.')
from tools.client_cli import load_scenes
from tools.bench import refiner_feeds, resize_agents, session, _feed, compare_graphs


class Predict:
    """Baseline then refiner, with the interface compare_graphs expects of a session."""

    def __init__(self, baseline, refiner):
        self.b, self.r = baseline, refiner

    def get_inputs(self):
        return self.b.get_inputs()

    def run(self, _outputs, feed):
        modes = self.b.run(None, feed)[0]
        return self.r.run(None, _feed(self.r, {**self.f, 'modes': modes}))


scenes = load_scenes('/tmp/val_root', 'DR_USA_Roundabout_FT/vehicle_tracks_008', 8, '.cache/scenes')
f = resize_agents(refiner_feeds(scenes, 'artifacts')[0], 10)
b = session('artifacts/baseline.onnx')
new, old = Predict(b, session('artifacts/refiner.onnx')), Predict(b, session(sys.argv[1]))
new.f = old.f = f
for _ in range(3):
    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in compare_graphs(new, old, f, int(sys.argv[2])).items()}))
