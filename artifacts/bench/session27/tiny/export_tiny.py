"""export_tiny.py OUT_DIR [CKPT]: TinyRefiner (random weights, or CKPT's "state_dict") -> OUT_DIR/refiner.onnx under
the refiner contract, plus the shipped baseline beside it (for `srefiner evaluate --model-dir OUT_DIR`). Session 27."""
import shutil
import sys
from pathlib import Path

sys.path.insert(0, "/work/main")
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
import torch  # noqa: E402

from model import io_spec  # noqa: E402
from model.export import export_onnx  # noqa: E402
from tiny import Exported, TinyRefiner  # noqa: E402

out = Path(sys.argv[1])
net = TinyRefiner(int(dict(a.split("=") for a in sys.argv[3:]).get("dim", 32)) if len(sys.argv) > 3 else 32)
if len(sys.argv) > 2 and sys.argv[2] != "-":
    net.load_state_dict(torch.load(sys.argv[2], map_location="cpu", weights_only=False)["state_dict"])
rng = np.random.default_rng(0)
a, lanes = 6, 12
K, T, H, P = io_spec.NUM_MODES, io_spec.FUT_STEPS, io_spec.HIST_STEPS, io_spec.LANE_POINTS
ex = {"modes": rng.normal(size=(1, a, K, T, 2)).astype(np.float32), "hist_xy": rng.normal(size=(1, a, H, 2)).astype(np.float32),
      "hist_mask": np.ones((1, a, H), bool), "pose": rng.normal(size=(1, a, 3)).astype(np.float32),
      "agent_mask": np.ones((1, a), bool), "lanes": rng.normal(size=(1, lanes, P, 2)).astype(np.float32),
      "lane_attr": rng.normal(size=(1, lanes, io_spec.LANE_ATTR_DIM)).astype(np.float32), "lane_mask": np.ones((1, lanes), bool)}
export_onnx(Exported(net).eval(), io_spec.REFINER_CONTRACT, ex, out / "refiner.onnx", {"experiment": "session 27 tiny refiner"})
for f in ("baseline.onnx", "baseline.json"):
    shutil.copy(f"artifacts/{f}", out / f)
print("exported", out / "refiner.onnx")
