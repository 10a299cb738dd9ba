"""Outputs of the shipped models on real validation scenes, to prove a refactor changed nothing.

    scripts/shipped_snapshot.py save before.npz        # torch checkpoints and ONNX files, 64 validation scenes
    scripts/shipped_snapshot.py compare before.npz     # same run now; prints the max |difference| per output

Torch: artifacts/baseline.pt and artifacts/refiner.pt through their `build_from_checkpoint` (eval mode, the
shipped inference overrides of the refiner's sidecar); ONNX: artifacts/*.onnx through onnxruntime. The refiner
reads the torch baseline's modes in both, so each output depends on one model only.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model import io_spec, paths  # noqa: E402 (this checkout's, also when run from another worktree)

SCENES = 64


def _batches(data_root: Path | None, cache_dir: Path) -> list:  # noqa: ANN001
    from model.data.dataset import SceneDataset
    from model.data.interaction import default_data_root
    from model.data.split import val_recordings

    root = data_root or default_data_root()
    ds = SceneDataset(cache_dir, val_recordings(root), root)
    stride = max(1, len(ds) // SCENES)
    picked = [ds[i] for i in range(0, stride * SCENES, stride)][:SCENES]
    from model.data.scene import collate

    return [collate(picked[i : i + 16]) for i in range(0, len(picked), 16)]


def outputs(data_root: Path | None, cache_dir: Path) -> dict[str, np.ndarray]:
    import onnxruntime as ort
    import torch

    from model.baseline.network import build_from_checkpoint as baseline
    from model.refiner.network import build_from_checkpoint as refiner
    from model.torch_batch import to_torch

    torch.set_num_threads(1)  # one thread: results do not depend on how work is split over cores
    side = json.loads((ROOT / "artifacts" / "refiner.json").read_text())
    base, _ = baseline(paths.ARTIFACTS / "baseline.pt")
    ref, _ = refiner(paths.ARTIFACTS / "refiner.pt", side.get("inference_overrides") or None)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = {
        n: ort.InferenceSession(str(paths.ARTIFACTS / f"{n}.onnx"), opts, providers=["CPUExecutionProvider"])
        for n in ("baseline", "refiner")
    }
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("torch_modes", "torch_refined", "onnx_modes", "onnx_refined")}
    with torch.no_grad():
        for batch in _batches(data_root, cache_dir):
            t = to_torch(batch)
            modes = base(*(t[n] for n in io_spec.BASELINE_CONTRACT.input_names))[0]
            feeds = io_spec.REFINER_CONTRACT.feeds(t, modes=modes)
            out["torch_modes"].append(modes.numpy())
            out["torch_refined"].append(ref(*feeds.values()).numpy())
            arrays = batch.as_dict()
            out["onnx_modes"].append(sess["baseline"].run(None, io_spec.BASELINE_CONTRACT.feeds(arrays))[0])
            feeds_np = io_spec.REFINER_CONTRACT.feeds(arrays, modes=modes.numpy())
            out["onnx_refined"].append(sess["refiner"].run(None, feeds_np)[0])
    a = max(x.shape[1] for x in out["torch_modes"])
    pad = lambda xs: np.concatenate([np.pad(x, [(0, 0), (0, a - x.shape[1])] + [(0, 0)] * (x.ndim - 2)) for x in xs])  # noqa: E731
    return {k: pad(v) for k, v in out.items()}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("action", choices=("save", "compare"))
    p.add_argument("file", type=Path)
    p.add_argument("--data-root", type=Path, default=None)
    p.add_argument("--cache-dir", type=Path, default=paths.SCENE_CACHE)
    args = p.parse_args()
    now = outputs(args.data_root, args.cache_dir)
    if args.action == "save":
        np.savez_compressed(args.file, **now)
        print(f"wrote {args.file}: " + ", ".join(f"{k} {v.shape}" for k, v in now.items()))
        return 0
    before = np.load(args.file)
    diffs = {k: float(np.abs(now[k] - before[k]).max()) for k in now}
    print(json.dumps({"scenes": SCENES, "max_abs_diff_m": diffs}, indent=2))
    return 0 if max(diffs.values()) <= 1e-6 else 1


if __name__ == "__main__":
    raise SystemExit(main())
