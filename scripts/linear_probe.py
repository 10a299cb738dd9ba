"""Diagnostic for issue 13: is there a *linear* end-point correction of each mode that transfers to unseen scenes?

Fits ridge regression (lambda 1) from simple per-(agent, mode) features in the agent's frame (the mode's end point and
mid point, its first- and last-step velocity, the observed velocity, the mode index, an intercept) to the remaining
end-point error of the winner world (lowest joint ADE over the scored agents, as in the refiner's loss), on every
training scene with the modes of `--pred-dir`; then adds the predicted correction, ramped linearly over the horizon,
to every mode of the validation scenes (shipped baseline's modes) and scores them.

    .venv/bin/python scripts/linear_probe.py --pred-dir .cache/predictions/oof \
        --out artifacts/probes/linear_probe_oof.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model import io_spec, paths  # noqa: E402
from model.data.dataset import SceneDataset  # noqa: E402
from model.data.interaction import default_data_root  # noqa: E402
from model.data.scene import collate  # noqa: E402
from model.data.split import VALIDATION, train_recordings  # noqa: E402
from model.metrics import Accumulator, score_batch  # noqa: E402
from model.refiner.data import Predictions  # noqa: E402

T, K, DT = io_spec.FUT_STEPS, io_spec.NUM_MODES, io_spec.DT


def to_local(xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """Scene-frame points (..., 2) into the frame of `pose` (..., 3), broadcast."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    d = xy - pose[..., :2]
    return np.stack([d[..., 0] * c + d[..., 1] * s, d[..., 1] * c - d[..., 0] * s], -1)


def features(b, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """(B, A, K, F) features and (B, A, K, T, 2) local-frame modes."""
    loc = to_local(modes, np.broadcast_to(b.pose[:, :, None, None, :], modes.shape[:-1] + (3,)))
    hist = to_local(b.hist_xy, np.broadcast_to(b.pose[:, :, None, :], b.hist_xy.shape[:-1] + (3,)))
    both = b.hist_mask[..., -2:].all(-1, keepdims=True)
    v_hist = np.where(both, (hist[:, :, -1] - hist[:, :, -2]) / DT, 0.0)
    v0, v_end = loc[..., 0, :] / DT, (loc[..., -1, :] - loc[..., -2, :]) / DT
    parts = [
        loc[..., -1, :],
        loc[..., T // 2, :],
        v0,
        v_end,
        np.broadcast_to(v_hist[:, :, None], v0.shape),
        np.broadcast_to(np.eye(K)[None, None], loc.shape[:2] + (K, K)),
        np.ones(loc.shape[:3] + (1,)),
    ]
    return np.concatenate(parts, -1), loc


def batches(cache: Path, recs: list[str], pred_dir: Path):  # noqa: ANN201
    ds, pr = SceneDataset(cache, recs), Predictions(pred_dir, recs)
    for i in range(0, len(ds), 64):
        idx = range(i, min(i + 64, len(ds)))
        b = collate([ds[j] for j in idx])
        yield b, pr.batch([ds.scene_id(j) for j in idx], b.pose.shape[1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pred-dir", type=Path, required=True, help="training modes (e.g. the out-of-fold ones)")
    ap.add_argument("--data-root", type=Path, default=None)
    ap.add_argument("--cache-dir", type=Path, default=paths.SCENE_CACHE)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    xs, ys = [], []
    for b, m in batches(args.cache_dir, train_recordings(args.data_root or default_data_root()), args.pred_dir):
        f, loc = features(b, m)
        sc = b.scored & b.agent_mask
        ade = np.linalg.norm(m - b.fut_xy[:, :, None], axis=-1).mean(-1)  # (B, A, K)
        win = ((ade * sc[..., None]).sum(1) / np.maximum(sc.sum(1), 1)[:, None]).argmin(1)
        rows = np.arange(len(win))
        ok = sc & b.fut_mask[..., -1]
        xs.append(f[rows, :, win][ok])
        ys.append((to_local(b.fut_xy[:, :, -1], b.pose) - loc[rows, :, win, -1])[ok])
    x, y = np.concatenate(xs), np.concatenate(ys)
    w = np.linalg.solve(x.T @ x + np.eye(x.shape[1]), x.T @ y)
    report = {
        "pred_dir": str(args.pred_dir),
        "train_rows": int(len(x)),
        "residual_std_before": y.std(0).tolist(),
        "residual_std_after": (y - x @ w).std(0).tolist(),
        "validation": {},
    }
    scales = (0.0, 0.5, 1.0)
    acc = {s: Accumulator() for s in scales}
    ramp = (np.arange(1, T + 1) / T)[:, None]
    for b, m in batches(args.cache_dir, list(VALIDATION), paths.BASELINE_PREDICTIONS):
        f, _ = features(b, m)
        corr = f @ w  # (B, A, K, 2) local end-point correction
        c, s = np.cos(b.pose[..., 2])[:, :, None, None], np.sin(b.pose[..., 2])[:, :, None, None]
        for scale, a in acc.items():
            d = scale * corr[..., None, :] * ramp
            shift = np.stack([d[..., 0] * c - d[..., 1] * s, d[..., 0] * s + d[..., 1] * c], -1)
            score_batch(a, (m + shift).astype(np.float32), b)
    for scale, a in acc.items():
        r = a.result()
        report["validation"][str(scale)] = {k: r[k] for k in ("minJointADE", "minJointFDE", "minJointMR")}
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
