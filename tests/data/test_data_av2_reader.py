from pathlib import Path

import numpy as np
import pytest

from model.data.av2_reader import (
    AV2_FUT_STEPS,
    AV2_HIST_STEPS,
    AV2Config,
    load_av2_lanes,
    read_av2_scene,
    scenario_files,
)
from model.data.scene import collate
from model.io_spec import LANE_MAX_LENGTH, SCENE_LANE_RADIUS

pytestmark = pytest.mark.integration  # the one real AV2 scenario of ../shared/data/av2


def test_av2_scene(av2_dir: Path) -> None:
    s = read_av2_scene(av2_dir)
    cfg = AV2Config()
    assert (cfg.hist_steps, cfg.fut_steps) == (AV2_HIST_STEPS, AV2_FUT_STEPS)
    assert s.hist_xy.shape[1:] == (AV2_HIST_STEPS, 2) and s.fut_xy.shape[1:] == (AV2_FUT_STEPS, 2)
    assert s.scored.sum() == 2  # 1 focal + 1 scored
    assert 2 <= s.num_agents < 58 and s.hist_mask[:, -1].all()
    assert s.hist_mask[s.scored].all() and s.fut_mask[s.scored].all()
    np.testing.assert_allclose(s.pose[s.scored, :2].mean(0), 0.0, atol=1e-3)
    d = np.linalg.norm(s.pose[:, None, None, :2] - s.lanes[None], axis=-1).min((1, 2))
    assert d.max() <= SCENE_LANE_RADIUS + 1e-3
    assert d[s.scored].min() < 3.0
    assert collate([s, s]).hist_xy.shape == (2, s.num_agents, AV2_HIST_STEPS, 2)


def test_av2_lanes(av2_dir: Path) -> None:
    lanes = load_av2_lanes(scenario_files(av2_dir)[1])
    assert len(np.unique(lanes.source_id)) == 71
    seg = np.linalg.norm(np.diff(lanes.points, axis=1), axis=-1).sum(1)
    assert (seg <= LANE_MAX_LENGTH + 1e-3).all()
    assert 0 < lanes.attr[:, 2].sum() < len(lanes.attr)  # is_intersection
    assert lanes.attr[:, 3].any() and lanes.attr[:, 5].any()  # VEHICLE -> road, BIKE -> other
    assert 1.0 < np.median(lanes.attr[:, 0]) < 6.0
