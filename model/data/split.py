"""Fixed train/validation split by whole recordings (never windows of one recording on both sides).

VALIDATION was chosen once, deterministically: per location, with the n recordings sorted by name,
k = max(1, n // 10) held out at positions int((j + 0.5) * n / k), j < k. It is written out literally so
that it never changes when files are added.
"""

from __future__ import annotations

from pathlib import Path

from model.data.interaction import find_recordings

# What the shipped models were trained on (sidecar `training_data`; the version's build tag is TRAINING_TAG).
TRAINING_DATA = "INTERACTION v1 train split without the 13 VALIDATION recordings (model/data/split.py)"
TRAINING_TAG = "interaction-train"

VALIDATION: tuple[str, ...] = (
    "DR_CHN_Roundabout_LN/vehicle_tracks_002",
    "DR_USA_Intersection_EP0/vehicle_tracks_003",
    "DR_USA_Intersection_EP1/vehicle_tracks_003",
    "DR_USA_Intersection_GL/vehicle_tracks_007",
    "DR_USA_Intersection_GL/vehicle_tracks_022",
    "DR_USA_Intersection_GL/vehicle_tracks_036",
    "DR_USA_Intersection_GL/vehicle_tracks_051",
    "DR_USA_Intersection_MA/vehicle_tracks_011",
    "DR_USA_Roundabout_EP/vehicle_tracks_005",
    "DR_USA_Roundabout_FT/vehicle_tracks_008",
    "DR_USA_Roundabout_FT/vehicle_tracks_024",
    "DR_USA_Roundabout_FT/vehicle_tracks_038",
    "DR_USA_Roundabout_SR/vehicle_tracks_005",
)


def all_recordings(data_root: Path) -> list[str]:
    """Every recording under `data_root`, sorted ("LOCATION/vehicle_tracks_NNN")."""
    return find_recordings(data_root)


def val_recordings(data_root: Path) -> list[str]:
    """The validation recordings present under `data_root`."""
    present = set(find_recordings(data_root))
    return [r for r in VALIDATION if r in present]


def train_recordings(data_root: Path) -> list[str]:
    """Every recording under `data_root` that is not in VALIDATION."""
    return [r for r in find_recordings(data_root) if r not in VALIDATION]


def split_recordings(data_root: Path, split: str) -> list[str]:
    """Recordings of `split`: "train", "val" or "all"."""
    fns = {"train": train_recordings, "val": val_recordings, "all": all_recordings}
    if split not in fns:
        raise ValueError(f"unknown split {split!r}; expected one of {sorted(fns)}")
    return fns[split](data_root)
