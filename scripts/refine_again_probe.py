"""Diagnostic for issue 13: do a refiner's corrections compound? Applies a refiner checkpoint to the baseline's
modes of every validation scene, then again to its own output, `--passes` times, and scores every pass with the
metric and safety code of `srefiner refiner-report` (torch).

    .venv/bin/python scripts/refine_again_probe.py --checkpoint artifacts/refiner.pt --passes 3 \
        --out artifacts/probes/refine_again_val.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from model import io_spec, paths  # noqa: E402
from model.batching import batches_by_key, subset_indices  # noqa: E402
from model.cli_args import add_data_args  # noqa: E402
from model.data.dataset import SceneDataset  # noqa: E402
from model.data.scene import collate  # noqa: E402
from model.data.split import val_recordings  # noqa: E402
from model.refiner.data import Predictions  # noqa: E402
from model.refiner.network import build_from_checkpoint  # noqa: E402
from model.refiner.report import markdown_table, new_scores, score_rows  # noqa: E402


def main() -> int:
    import torch
    from tqdm import tqdm

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_data_args(p)
    p.add_argument("--checkpoint", type=Path, default=paths.ARTIFACTS / "refiner.pt")
    p.add_argument("--pred-dir", type=Path, default=paths.BASELINE_PREDICTIONS)
    p.add_argument("--passes", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    recs = val_recordings(args.data_root)
    ds = SceneDataset(args.cache_dir, recs, data_root=args.data_root)
    preds = Predictions(args.pred_dir, recs)
    model, _ = build_from_checkpoint(args.checkpoint)
    names = [f"pass {i + 1}" for i in range(args.passes)]
    scores = new_scores(dict.fromkeys(names))
    scenes = subset_indices(len(ds), 0, 0)
    for idx in tqdm(batches_by_key(scenes, [""] * len(scenes), 32), desc="refine-again", unit="batch"):
        batch = collate([ds[int(j)] for j in idx])
        modes = preds.batch([ds.scene_id(int(j)) for j in idx], batch.pose.shape[1])
        scores["input"].update(modes, batch)
        feeds = {k: torch.from_numpy(v) for k, v in batch.as_dict().items()}
        cur = torch.from_numpy(modes)
        with torch.no_grad():
            for name in names:  # each pass refines the previous pass's output
                cur = model(*io_spec.REFINER_CONTRACT.feeds(feeds, modes=cur).values())
                scores[name].update(cur.numpy(), batch)
    rows = score_rows(scores)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps({"checkpoint": str(args.checkpoint), "val_recordings": recs, "rows": rows}, indent=2)
    )
    print(markdown_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
