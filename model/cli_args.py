"""Arguments shared by the subcommands that read scenes."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from model import paths


def add_data_args(p: argparse.ArgumentParser) -> None:
    from model.data.interaction import default_data_root

    p.add_argument("--data-root", type=Path, default=default_data_root(), help="INTERACTION layout root")
    p.add_argument("--cache-dir", type=Path, default=paths.SCENE_CACHE, help="scene cache (built when missing)")


def parse_settings(items: list[str], flag: str = "--set") -> dict[str, object]:
    """["context=false", "dim=128"] -> {"context": False, "dim": 128} (values are JSON; bare words are strings)."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"{flag} {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


HARNESS_FLAGS = ("epochs", "batch_size", "lr", "max_train_scenes", "max_val_scenes", "num_threads")


def add_training_args(p: argparse.ArgumentParser, config: Path, example: str) -> None:
    """What every training command takes: --config (a TrainConfig JSON), the harness's common fields as flags
    (model.harness.TrainSettings; left out = the file's value), --resume and --set KEY=VALUE for any other key."""
    p.add_argument("--config", type=Path, default=config, help="TrainConfig JSON ({'model': {...}, ...})")
    p.add_argument("--epochs", type=int)
    p.add_argument("--batch-size", type=int)
    p.add_argument("--lr", type=float)
    p.add_argument("--max-train-scenes", type=int, help="0 = all (smoke runs, go/no-go subsets)")
    p.add_argument("--max-val-scenes", type=int, help="0 = all")
    p.add_argument("--num-threads", type=int, help="torch intra-op threads per process")
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt if it exists")
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=JSON",
        help=f"override any TrainConfig or network config key, e.g. {example}",
    )


def training_overrides(args: argparse.Namespace, *extra: str) -> dict[str, object]:
    """The --set settings plus every given flag of `add_training_args` (and of `extra` names)."""
    flags = {k: getattr(args, k) for k in (*HARNESS_FLAGS, *extra) if getattr(args, k) is not None}
    return {**parse_settings(args.settings), **flags}


class Subset:
    """Some scenes of a dataset (`indices`, sorted); same interface as SceneDataset for training."""

    def __init__(self, dataset, indices: np.ndarray) -> None:  # noqa: ANN001
        self.dataset, self.indices = dataset, np.asarray(indices)

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int):  # noqa: ANN204
        if not 0 <= i < len(self.indices):
            raise IndexError(i)
        return self.dataset[int(self.indices[i])]

    def num_agents(self):  # noqa: ANN201
        return self.dataset.num_agents()[self.indices]


def take(dataset, n: int, seed: int = 0):  # noqa: ANN001, ANN201
    """`dataset` itself when n <= 0 or n >= its size, else a seeded random n of its scenes (in order): the same
    subset rule as the refiner's `max_train_scenes` (model.batching.subset_indices)."""
    from model.batching import subset_indices

    return dataset if n <= 0 or n >= len(dataset) else Subset(dataset, subset_indices(len(dataset), n, seed))
