from collections import Counter
from pathlib import Path

import pytest

from model.data.split import VALIDATION, all_recordings, train_recordings, val_recordings


@pytest.mark.integration  # every recording of the full data
def test_split_is_disjoint_and_covers_every_location(shared_data_root: Path) -> None:
    data_root = shared_data_root
    every, train, val = all_recordings(data_root), train_recordings(data_root), val_recordings(data_root)
    assert set(train).isdisjoint(val) and sorted(train + val) == every
    assert list(val) == list(VALIDATION)  # every fixed validation recording exists
    locs = Counter(r.split("/")[0] for r in every)
    held = Counter(r.split("/")[0] for r in val)
    assert set(held) == set(locs)
    assert all(held[loc] == max(1, n // 10) for loc, n in locs.items())
