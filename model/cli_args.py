"""Arguments shared by the subcommands that read scenes."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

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
    """The first `n` scenes of a dataset (smoke runs); same interface as SceneDataset for training."""

    def __init__(self, dataset, n: int) -> None:  # noqa: ANN001
        self.dataset, self.n = dataset, min(n, len(dataset))

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int):  # noqa: ANN204
        if not 0 <= i < self.n:
            raise IndexError(i)
        return self.dataset[i]

    def num_agents(self):  # noqa: ANN201
        return self.dataset.num_agents()[: self.n]


def take(dataset, n: int):  # noqa: ANN001, ANN201
    """`dataset` itself when n <= 0, else its first n scenes."""
    return dataset if n <= 0 else Subset(dataset, n)
