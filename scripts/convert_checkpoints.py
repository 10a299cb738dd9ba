"""Convert checkpoints of earlier versions to the one schema of `model.harness` ({config, state_dict, meta}).

    .venv/bin/python scripts/convert_checkpoints.py FILE.pt [FILE.pt ...]     # rewrites each file in place

Earlier schemas: the refiner's {"model": weights, "config": RefinerConfig or (last.pt) TrainConfig, optimizer, ...}
and the baseline's {"config", "state_dict", epoch, step, best_fde, lineage, optimizer, ...}. The weights are copied
unchanged; a refiner best.pt takes its run's config.json (next to it) as meta.train_config when there is one.
A file already in the new schema is left as it is. Loading the old files needs the full unpickler
(weights_only=False): convert only files you trust.
"""

from __future__ import annotations

import json
import random
import sys
from pathlib import Path
from typing import Any

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from model.harness import CHECKPOINT_KEYS, save_checkpoint  # noqa: E402

TRAINING = ("optimizer", "scheduler", "rng")


def _train_state(old: dict[str, Any]) -> dict[str, Any]:
    rng = old["rng"]
    if isinstance(rng, dict):  # refiner: torch, numpy, python
        rng_new = {"torch": rng["torch"], "python": rng["python"], "task": {"numpy": rng["numpy"]}}
    else:  # baseline: the torch state only
        rng_new = {"torch": rng, "python": random.getstate(), "task": {}}
    return {
        "optimizer": old["optimizer"],
        "scheduler": old["scheduler"],
        "batch_in_epoch": old.get("batch_in_epoch", 0),
        "rng": rng_new,
    }


def convert(old: dict[str, Any], path: Path) -> dict[str, Any]:
    """The new-schema dict of one old checkpoint."""
    if "model" in old and "state_dict" not in old:  # the refiner's
        cfg = old["config"]
        network = cfg.get("model", cfg)  # last.pt held the TrainConfig, best.pt the RefinerConfig
        run_cfg = path.parent / "config.json"
        train_config = cfg if "model" in cfg else (json.loads(run_cfg.read_text()) if run_cfg.is_file() else {})
        meta: dict[str, Any] = {"train_config": train_config, "lineage": []}
        for key, new in (("epoch", "epoch"), ("step", "step"), ("best_fde", "best")):
            if key in old:
                meta[new] = old[key]
        best = path.parent / "best_metrics.json"
        if "epoch" not in old and best.is_file():
            meta.update({k: v for k, v in json.loads(best.read_text()).items() if k in ("epoch", "step")})
        if "optimizer" in old:
            meta.update(train_seconds=0.0, train_state=_train_state(old))
        return {"config": network, "state_dict": old["model"], "meta": meta}
    extras = {k: v for k, v in old.items() if k not in ("config", "state_dict", *TRAINING)}
    if "best_fde" in extras:
        extras["best"] = extras.pop("best_fde")
    meta = {"lineage": [], **extras}
    if "optimizer" in old:
        meta["train_state"] = _train_state(old)
    return {"config": old["config"], "state_dict": old["state_dict"], "meta": meta}


def main(paths: list[str]) -> int:
    if not paths:
        print(__doc__)
        return 2
    for name in paths:
        path = Path(name)
        old = torch.load(path, map_location="cpu", weights_only=False)
        if isinstance(old, dict) and set(old) == set(CHECKPOINT_KEYS):
            print(f"{path}: already converted")
            continue
        save_checkpoint(path, **convert(old, path))
        torch.load(path, map_location="cpu", weights_only=True)  # the new file loads weights-only
        print(f"{path}: converted")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
