"""Batch plans: seeded subsets, agent-count buckets (both trainers), consecutive chunks (validation, reports)."""

from __future__ import annotations

import numpy as np


def subset_indices(n: int, cap: int, seed: int) -> np.ndarray:
    """All n scene indices, or a seeded random `cap` of them (sorted) when 0 < cap < n."""
    if cap <= 0 or cap >= n:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).permutation(n)[:cap])


def chunks(indices: np.ndarray, size: int) -> list[np.ndarray]:
    """Consecutive batches of at most `size` indices, in order."""
    if size < 1:
        raise ValueError(f"batch size must be at least 1, got {size}")
    return [np.asarray(indices[i : i + size]) for i in range(0, len(indices), size)]


def batches_by_key(indices: np.ndarray, keys: list[str], size: int) -> list[np.ndarray]:
    """`chunks` of each run of equal consecutive keys, so that no batch spans two keys (indices sorted by key,
    as the dataset keeps each recording's scenes together); one key for all = `chunks`."""
    if len(keys) != len(indices):
        raise ValueError(f"{len(keys)} keys for {len(indices)} indices")
    if size < 1:
        raise ValueError(f"batch size must be at least 1, got {size}")
    out: list[np.ndarray] = []
    start = 0
    for i in range(1, len(indices) + 1):
        if i == len(indices) or keys[i] != keys[start]:
            out += chunks(indices[start:i], size)
            start = i
    return out


def batch_indices(agent_counts: np.ndarray, batch_size: int, seed: int) -> list[np.ndarray]:
    """Positions into `agent_counts` per batch: scenes of similar agent counts together (attention cost grows
    with the padded agent count), batches in a seeded random order."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(agent_counts))
    counts = np.asarray(agent_counts)[order]
    chunk = batch_size * 64
    groups = [
        order[i : i + chunk][np.argsort(counts[i : i + chunk], kind="stable")] for i in range(0, len(order), chunk)
    ]
    batches = [g[i : i + batch_size] for g in groups for i in range(0, len(g), batch_size)]
    rng.shuffle(batches)
    return batches
