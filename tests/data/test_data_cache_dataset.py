from pathlib import Path

import numpy as np
import pytest
from helpers import SMALL_RECORDING  # cached by conftest.small_cache

from model.data import cache
from model.data import interaction as ia
from model.data.dataset import SceneDataset, iter_batches
from model.data.errors import DataError
from model.io_spec import FUT_STEPS, HIST_STEPS, LANE_ATTR_DIM, LANE_POINTS


def test_cache_round_trip_equals_direct_build(data_root: Path, small_cache: Path) -> None:
    loc = SMALL_RECORDING.split("/")[0]
    lanes = ia.load_lane_set(ia.map_path(data_root, loc))
    direct = ia.build_windows(ia.read_tracks(ia.track_path(data_root, SMALL_RECORDING)), lanes)
    ds = SceneDataset(small_cache, [SMALL_RECORDING])  # no data_root: must read the cache only
    assert len(ds) == len(direct["window"])
    off, loff = direct["agent_offsets"], direct["lane_offsets"]
    for j in (0, len(ds) // 3, len(ds) - 1):
        s = ds[j]
        assert ds.scene_id(j) == (SMALL_RECORDING, int(direct["window"][j])) == (s.recording, s.window)
        np.testing.assert_array_equal(s.origin, direct["origin"][j])
        for k in ("track_ids", "hist_xy", "hist_mask", "pose", "fut_xy", "fut_mask", "fut_psi", "scored"):
            np.testing.assert_array_equal(getattr(s, k), direct[k][off[j] : off[j + 1]], err_msg=k)
        idx = direct["lane_idx"][loff[j] : loff[j + 1]]
        np.testing.assert_allclose(s.lanes, lanes.points[idx] - direct["origin"][j], atol=1e-3)
        np.testing.assert_array_equal(s.lane_attr, lanes.attr[idx])
        assert s.lanes.dtype == np.float32 and s.hist_mask.dtype == bool


def test_stale_cache_is_rebuilt(data_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache.preprocess(data_root, tmp_path, [SMALL_RECORDING])
    monkeypatch.setattr(cache, "SPEC", "other-version")
    with pytest.raises(DataError, match="stale; run `srefiner data preprocess`"):
        SceneDataset(tmp_path, [SMALL_RECORDING])
    assert len(SceneDataset(tmp_path, [SMALL_RECORDING], data_root=data_root)) > 0  # rebuilt
    with np.load(cache.recording_file(tmp_path, SMALL_RECORDING)) as z:
        assert str(z["spec"]) == "other-version"


def test_collate_shapes(small_cache: Path) -> None:
    ds = SceneDataset(small_cache, [SMALL_RECORDING])
    batches = list(iter_batches(ds, batch_size=8, shuffle=True, seed=1))
    assert sum(b.agent_mask.shape[0] for b in batches) == len(ds)
    b = batches[0]
    n_a, n_l = b.agent_mask.shape[1], b.lane_mask.shape[1]
    assert b.hist_xy.shape == (8, n_a, HIST_STEPS, 2) and b.fut_xy.shape == (8, n_a, FUT_STEPS, 2)
    assert b.lanes.shape == (8, n_l, LANE_POINTS, 2) and b.lane_attr.shape == (8, n_l, LANE_ATTR_DIM)
    assert (b.hist_mask[..., -1] == b.agent_mask).all() and (b.scored <= b.agent_mask).all()
    assert b.agent_mask.any(1).all() and not b.agent_mask.all()  # ragged agent counts padded
    again = next(iter_batches(ds, batch_size=8, shuffle=True, seed=1))
    np.testing.assert_array_equal(again.hist_xy, b.hist_xy)
