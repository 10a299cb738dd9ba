"""Diagnostics for issue 13 on every validation scene (torch, scored with `srefiner refiner-report`'s code):
what a refiner checkpoint does to the baseline's modes, beyond one number.

- `--passes N`: the refiner applied again to its own output, N times (do its corrections compound?);
- `--gains g1,g2,...`: input + g x (refined - input) for each g (is the trained correction's size right?);
- `--spreads s1,s2,...`: every agent's K modes pushed away from (s > 1) or towards (s < 1) their mean at each
  step, c + s x (mode - c), for the input and for one pass (are the modes as diverse as they should be?);
- always: the headroom of the input and of one pass, i.e. minJointFDE against the per-agent (marginal) minFDE
  (what choosing each agent's best mode on its own would give) and the joint-best world's end-point error split
  into the along-track and cross-track parts in the frame of the ground truth's final heading.

    .venv/bin/python scripts/refiner_probe.py --data-root <validation recordings> --checkpoint artifacts/refiner.pt \
        --passes 3 --gains 0.5,0.75,1.25,1.5 --out artifacts/probes/refiner_probe_val.json
    .venv/bin/python scripts/refiner_probe.py --data-root <validation recordings> --checkpoint artifacts/refiner.pt \
        --spreads 0.8,0.9,1.1,1.2,1.5 --out artifacts/probes/refiner_probe_spread_val.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model import io_spec, paths  # noqa: E402
from model.batching import batches_by_key, subset_indices  # noqa: E402
from model.cli_args import add_data_args  # noqa: E402
from model.data.dataset import SceneDataset  # noqa: E402
from model.data.scene import SceneBatch, collate  # noqa: E402
from model.data.split import val_recordings  # noqa: E402
from model.metrics import end_offsets_lon_lat, final_heading, joint_ade_fde  # noqa: E402
from model.refiner.data import Predictions  # noqa: E402
from model.refiner.network import build_from_checkpoint  # noqa: E402
from model.refiner.report import markdown_table, new_scores, score_rows  # noqa: E402


class Headroom:
    """Sums over scenes (joint, marginal) and over scored agents (along / across track) of one set of modes."""

    def __init__(self) -> None:
        self.joint = self.marginal = self.along = self.across = 0.0
        self.scenes = self.agents = 0

    def update(self, modes: np.ndarray, batch: SceneBatch) -> None:
        """modes (B, A, K, T, 2) scene frame."""
        scored = batch.scored & batch.agent_mask
        _, joint = joint_ade_fde(modes, batch.fut_xy, scored)  # (B, K) mean FDE over the scored agents
        k = joint.argmin(1)
        n = scored.sum(1)
        has = n > 0
        self.joint += float(joint[np.arange(len(k)), k][has].sum())
        lon, lat = end_offsets_lon_lat(modes, batch.fut_xy, final_heading(batch.fut_psi))  # (B, A, K)
        fde = np.hypot(lon, lat)  # the rotation keeps lengths
        self.marginal += float(((fde.min(-1) * scored).sum(1) / np.maximum(n, 1))[has].sum())
        self.scenes += int(has.sum())
        at_best = k[:, None, None]  # (B, 1, 1): the joint-best world of each scene
        self.along += float(np.abs(np.take_along_axis(lon, at_best, axis=2)[..., 0])[scored].sum())
        self.across += float(np.abs(np.take_along_axis(lat, at_best, axis=2)[..., 0])[scored].sum())
        self.agents += int(scored.sum())

    def result(self) -> dict[str, float]:
        return {
            "minJointFDE": self.joint / max(self.scenes, 1),
            "marginal_minFDE": self.marginal / max(self.scenes, 1),
            "joint_best_along_track_m": self.along / max(self.agents, 1),
            "joint_best_cross_track_m": self.across / max(self.agents, 1),
            "scenes": float(self.scenes),
            "scored_agents": float(self.agents),
        }


def main() -> int:
    import torch
    from tqdm import tqdm

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_data_args(p)
    p.add_argument("--checkpoint", type=Path, default=paths.ARTIFACTS / "refiner.pt")
    p.add_argument("--pred-dir", type=Path, default=paths.BASELINE_PREDICTIONS)
    p.add_argument("--passes", type=int, default=1, help="refiner applications in sequence (>= 1)")
    p.add_argument("--gains", default="", help="comma-separated g: rows input + g x (one pass - input)")
    p.add_argument("--spreads", default="", help="comma-separated s: rows mean + s x (mode - mean), input and pass 1")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    if args.passes < 1:
        p.error("--passes must be >= 1")
    gains = list(dict.fromkeys(float(g) for g in args.gains.split(",") if g))  # a repeated value scores once
    spreads = list(dict.fromkeys(float(x) for x in args.spreads.split(",") if x))
    torch.set_num_threads(args.threads)
    recs = val_recordings(args.data_root)
    ds = SceneDataset(args.cache_dir, recs, data_root=args.data_root)
    preds = Predictions(args.pred_dir, recs)
    model, _ = build_from_checkpoint(args.checkpoint)
    passes = [f"pass {i + 1}" for i in range(args.passes)]
    scaled = [f"gain {g}" for g in gains]
    spread = [(f"{src} spread {x}", src, x) for src in ("input", "pass 1") for x in spreads]
    scores = new_scores(dict.fromkeys(passes + scaled + [name for name, _, _ in spread]))
    headroom = {"input": Headroom(), "pass 1": Headroom()}
    scenes = subset_indices(len(ds), 0, 0)
    for idx in tqdm(batches_by_key(scenes, [""] * len(scenes), 32), desc="refiner-probe", unit="batch"):
        batch = collate([ds[int(j)] for j in idx])
        modes = preds.batch([ds.scene_id(int(j)) for j in idx], batch.pose.shape[1])
        scores["input"].update(modes, batch)
        headroom["input"].update(modes, batch)
        feeds = {k: torch.from_numpy(v) for k, v in batch.as_dict().items()}
        cur = torch.from_numpy(modes)
        with torch.no_grad():
            for i, name in enumerate(passes):  # each pass refines the previous pass's output
                cur = model(*io_spec.REFINER_CONTRACT.feeds(feeds, modes=cur).values())
                scores[name].update(cur.numpy(), batch)
                if i == 0:
                    once = cur.numpy()
        headroom["pass 1"].update(once, batch)
        for g, name in zip(gains, scaled, strict=True):
            scores[name].update(modes + np.float32(g) * (once - modes), batch)
        for name, src, x in spread:
            y = modes if src == "input" else once
            centre = y.mean(axis=2, keepdims=True)  # (B, A, 1, T, 2): each agent's mean over its K modes
            scores[name].update(centre + np.float32(x) * (y - centre), batch)
    rows = score_rows(scores)
    split = {k: h.result() for k, h in headroom.items()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    report = {"checkpoint": str(args.checkpoint), "val_recordings": recs, "rows": rows, "headroom": split}
    args.out.write_text(json.dumps(report, indent=2))
    print(markdown_table(rows))
    for k, v in split.items():
        print(k, {a: round(b, 5) for a, b in v.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
