"""Cross-fitting folds: whole recordings, every location in every fold, deterministic, clear errors."""

from __future__ import annotations

import pytest

from model.baseline.crossfit import fold_split, location
from model.data.split import VALIDATION, train_recordings


@pytest.fixture(scope="module")
def recordings(shared_data_root):
    return train_recordings(shared_data_root)


@pytest.mark.integration
@pytest.mark.parametrize("k", [2, 3])
def test_folds_partition_the_training_recordings_and_hold_every_location(recordings, k):
    folds = fold_split(recordings, k)
    flat = [r for f in folds for r in f]
    assert sorted(flat) == sorted(recordings) and len(flat) == len(set(flat))  # a partition of whole recordings
    assert not set(flat) & set(VALIDATION)
    locations = {location(r) for r in recordings}
    assert len(locations) == 8
    for f in folds:
        assert {location(r) for r in f} == locations  # the smallest location has 3 training recordings
    sizes = [len(f) for f in folds]
    assert max(sizes) - min(sizes) <= 1


def test_folds_do_not_depend_on_the_order_of_the_input():
    recs = [f"{loc}/vehicle_tracks_{i:03d}" for loc in ("A", "B", "C") for i in range(5)]
    assert fold_split(recs, 2) == fold_split(list(reversed(recs)), 2)
    assert fold_split(recs, 2) != fold_split(recs, 3)


def test_a_location_with_fewer_recordings_than_folds_is_spread_not_dropped():
    recs = ["A/r0", "A/r1", "A/r2", "A/r3", "B/r0"]
    folds = fold_split(recs, 4)
    assert sorted(r for f in folds for r in f) == recs
    assert sum("B/r0" in f for f in folds) == 1


@pytest.mark.parametrize(("recs", "k", "match"), [(["A/r0", "A/r1"], 1, "at least 2"), (["A/r0"], 2, "cannot fill")])
def test_bad_fold_counts_are_refused(recs, k, match):
    with pytest.raises(ValueError, match=match):
        fold_split(recs, k)
