"""Batch plans (`model.batching`): seeded subsets and key-respecting consecutive batches."""

from __future__ import annotations

import numpy as np
import pytest

from model.batching import batches_by_key, chunks, subset_indices


def test_batches_by_key_never_span_two_keys_and_keep_order():
    idx = np.array([0, 1, 2, 3, 4, 7, 8, 9])
    keys = ["a", "a", "a", "b", "b", "c", "c", "c"]
    got = batches_by_key(idx, keys, 2)
    assert [b.tolist() for b in got] == [[0, 1], [2], [3, 4], [7, 8], [9]]


def test_batches_by_key_with_one_key_is_plain_chunking():
    idx = subset_indices(10, 0, 0)
    got = batches_by_key(idx, [""] * 10, 4)
    assert [b.tolist() for b in got] == [[0, 1, 2, 3], [4, 5, 6, 7], [8, 9]]
    assert batches_by_key(np.arange(0), [], 4) == []


def test_batch_plans_reject_bad_sizes_and_keys():
    with pytest.raises(ValueError, match="at least 1"):
        chunks(np.arange(3), 0)
    with pytest.raises(ValueError, match="at least 1"):
        batches_by_key(np.arange(0), [], -1)
    with pytest.raises(ValueError, match="2 keys for 3"):
        batches_by_key(np.arange(3), ["a", "b"], 2)
