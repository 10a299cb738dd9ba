"""Soft-braid features against hand-computed cases."""

from __future__ import annotations

import math

import pytest
import torch

from model.nn.geometry import rotation, velocity_acceleration
from model.refiner import topology as topo

STEPS = 30
DT = 0.1


def _soft(d: float) -> float:
    """Length of the soft (cos, sin) direction of an offset of length d (see geometry.soft_direction)."""
    return d / math.sqrt(d * d + topo.DIRECTION_SCALE**2)


def _line(start: tuple[float, float], step: tuple[float, float]) -> torch.Tensor:
    t = torch.arange(1, STEPS + 1, dtype=torch.float32)[:, None]
    return torch.tensor(start) + t * torch.tensor(step)


def _table(lanes: torch.Tensor, mask: torch.Tensor) -> topo.Lanes:
    """Lanes (1, L, P, 2) with attributes 0 .. L-1 in the first column and 3 padded dummy lanes."""
    attr = torch.zeros(*lanes.shape[:2], 6)
    attr[..., 0] = torch.arange(lanes.shape[1], dtype=torch.float32)
    return topo.lane_table(lanes, attr, mask, 3)


def _crossing():
    """Agent 0 drives east from (0, 0) at 10 m/s; agent 1 north along x = 10, 2 steps behind a collision."""
    traj = torch.stack([_line((0.0, 0.0), (1.0, 0.0)), _line((10.0, -12.0), (0.0, 1.0))])  # (A, T, 2)
    origin = torch.tensor([[0.0, 0.0], [10.0, -12.0]])
    heading = torch.tensor([0.0, math.pi / 2])
    return (
        traj[None, :, None],
        origin[None],
        rotation(heading)[None],
    )  # (1, A, 1, T, 2), (1, A, 2), (1, A, ROTATION_DIM)


def test_velocity_acceleration_prepends_present():
    traj = _line((0.0, 0.0), (1.0, 0.5))
    v, a = velocity_acceleration(traj, torch.zeros(2), DT)
    torch.testing.assert_close(v, torch.tensor([10.0, 5.0]).expand(STEPS, 2))
    torch.testing.assert_close(a, torch.zeros(STEPS, 2), atol=1e-4, rtol=0)


def test_crossing_trajectories_soft_intersection():
    traj, origin, rot = _crossing()
    tt = topo.traj_traj(topo.kinematics(traj, origin, DT), rot)
    # d^2(t) = (t - 9)^2 + (t - 11)^2 is smallest at t = 10: P_01 = (11, 0), P_10 = (10, -1).
    assert tt.dist[0, 0, 0, 1].item() == pytest.approx(math.sqrt(2.0), abs=1e-5)
    assert tt.dist[0, 0, 1, 0].item() == pytest.approx(math.sqrt(2.0), abs=1e-5)
    s = _soft(math.sqrt(2.0)) / math.sqrt(2.0)
    # sigma(0 <- 1), agent 0 frame (east): v_0, v_1, a_0, a_1, d, cos/sin of P_10 - P_01 = (-1, -1)
    expect_01 = [10, 0, 0, 10, 0, 0, 0, 0, math.sqrt(2), -s, -s]
    # sigma(1 <- 0), agent 1 frame (north): v_1 = (10, 0), v_0 = (0, -10), direction (1, 1) -> (1, -1)
    expect_10 = [10, 0, 0, -10, 0, 0, 0, 0, math.sqrt(2), s, -s]
    torch.testing.assert_close(tt.feat[0, 0, 0, 1], torch.tensor(expect_01), atol=1e-4, rtol=0)
    torch.testing.assert_close(tt.feat[0, 0, 1, 0], torch.tensor(expect_10), atol=1e-4, rtol=0)
    assert tt.dist[0, 0, 0, 0].item() < 1e-5  # self pair


def test_pair_features_keep_each_agents_acceleration_apart_in_both_frames():
    """Agent 0 speeds up eastwards (a = (2, 0) m/s^2), agent 1 brakes northwards (a = (0, -1)): sigma(i <- j)[4:8] is
    a_i then a_j in frame i, so a swap of the two, or of x and y, changes the figures (float64: exact differences)."""
    k = torch.arange(1, STEPS + 1, dtype=torch.float64)[:, None] * DT  # seconds
    east = (
        torch.tensor([10.0, 0.0], dtype=torch.float64) * k + 0.5 * torch.tensor([2.0, 0.0], dtype=torch.float64) * k**2
    )
    start_1 = torch.tensor([20.0, -15.0], dtype=torch.float64)
    north = (
        start_1
        + torch.tensor([0.0, 10.0], dtype=torch.float64) * k
        + 0.5 * torch.tensor([0.0, -1.0], dtype=torch.float64) * k**2
    )
    traj = torch.stack([east, north])[None, :, None]  # (1, A, 1, T, 2)
    origin = torch.stack([torch.zeros(2, dtype=torch.float64), start_1])[None]
    rot = rotation(torch.tensor([[0.0, math.pi / 2]], dtype=torch.float64))
    feat = topo.traj_traj(topo.kinematics(traj, origin, DT), rot).feat
    # frame 0 (east): a_0 = (2, 0), a_1 = (0, -1); frame 1 (north, (x, y) -> (y, -x)): a_1 = (-1, 0), a_0 = (0, -2)
    torch.testing.assert_close(feat[0, 0, 0, 1, 4:8], torch.tensor([2.0, 0.0, 0.0, -1.0], dtype=torch.float64))
    torch.testing.assert_close(feat[0, 0, 1, 0, 4:8], torch.tensor([-1.0, 0.0, 0.0, -2.0], dtype=torch.float64))


def test_stopped_vehicle_has_zero_motion_features():
    parked = torch.full((STEPS, 2), 3.0)
    traj = torch.stack([parked, _line((0.0, 0.0), (1.0, 0.0))])[None, :, None]
    origin = torch.tensor([[[3.0, 3.0], [0.0, 0.0]]])
    rot = rotation(torch.tensor([[0.7, 0.0]]))
    feat = topo.traj_traj(topo.kinematics(traj, origin, DT), rot).feat[0, 0, 0, 1]
    torch.testing.assert_close(feat[[0, 1, 4, 5]], torch.zeros(4))  # v_0, a_0 of the parked car
    assert feat[2:4].norm().item() == pytest.approx(10.0, abs=1e-4)  # the other car's speed
    lanes = torch.tensor([[[[x, 3.0] for x in range(-4, 16, 2)]]], dtype=torch.float32)  # (1, 1, P, 2)
    kin = topo.kinematics(traj[:, :1], origin[:, :1], DT)
    tl = topo.traj_lane(kin, origin[:, :1], rot[:, :1], _table(lanes, torch.ones(1, 1, dtype=torch.bool)), 1, 5)
    torch.testing.assert_close(tl.feat[0, 0, 0, 0, :4], torch.zeros(4))


def test_parallel_lanes_distance_direction_and_nearest():
    traj = _line((0.0, 0.0), (1.0, 0.0))[None, None, None]  # east along y = 0
    xs = torch.linspace(-5.0, 35.0, 10)
    lane_at = lambda y: torch.stack([xs, torch.full_like(xs, y)], -1)  # noqa: E731
    lanes = torch.stack([lane_at(30.0), lane_at(-5.0), lane_at(0.5), lane_at(2.0)])[None]  # (1, L=4, P, 2)
    mask = torch.tensor([[True, True, False, True]])  # the closest lane (y = 0.5) is padding
    kin = topo.kinematics(traj, torch.zeros(1, 1, 2), DT)
    tl = topo.traj_lane(kin, torch.zeros(1, 1, 2), rotation(torch.zeros(1, 1)), _table(lanes, mask), 3, 5)
    assert tl.idx[0, 0, 0].tolist() == [3, 1, 0]  # nearest real lanes first: y = 2, y = -5, y = 30
    assert tl.attr[0, 0, 0, :, 0].tolist() == [3.0, 1.0, 0.0] and tl.valid[0, 0, 0].all()  # one gather, same lanes
    torch.testing.assert_close(tl.dist[0, 0, 0], torch.tensor([2.0, 5.0, 30.0]), atol=1e-4, rtol=0)
    torch.testing.assert_close(
        tl.feat[0, 0, 0, 0], torch.tensor([10.0, 0, 0, 0, 2.0, 0, _soft(2.0)]), atol=1e-4, rtol=0
    )
    torch.testing.assert_close(tl.feat[0, 0, 0, 1, 5:], torch.tensor([0.0, -_soft(5.0)]), atol=1e-5, rtol=0)
    torch.testing.assert_close(tl.lanes_local[0, 0, 0, 0], lane_at(2.0))


def test_lane_crossing_time_in_agent_frame():
    """A north-heading agent approaches a lane across its path at y = 15.3: t_ik = 14, lane straight ahead."""
    traj = _line((0.0, 0.0), (0.0, 1.0))[None, None, None]  # north along x = 0
    ys = torch.linspace(-10.0, 10.0, 10)
    lane = torch.stack([ys, torch.full_like(ys, 15.3)], -1)[None, None]  # horizontal lane at y = 15.3
    rot = rotation(torch.full((1, 1), math.pi / 2))
    kin = topo.kinematics(traj, torch.zeros(1, 1, 2), DT)
    tl = topo.traj_lane(kin, torch.zeros(1, 1, 2), rot, _table(lane, torch.ones(1, 1, dtype=torch.bool)), 1, 5)
    assert tl.dist[0, 0, 0, 0].item() == pytest.approx(0.3, abs=1e-4)  # waypoint 14 is (0, 15)
    # in the agent's frame: speed 10 m/s along +x, lane straight ahead (+x)
    torch.testing.assert_close(
        tl.feat[0, 0, 0, 0], torch.tensor([10.0, 0, 0, 0, 0.3, _soft(0.3), 0]), atol=1e-4, rtol=0
    )


def test_braid_mask():
    traj, _, _ = _crossing()  # paths cross at (10, 0): agent 0 at step 9, agent 1 at step 11
    far = _line((100.0, 100.0), (1.0, 0.0))[None, None, None]
    m = topo.braid_mask(torch.cat([traj, far], 1), eps=0.5)[0, 0]
    assert m.tolist() == [[True, True, False], [True, True, False], [False, False, True]]
    side_by_side = torch.cat([traj[:, :1], traj[:, :1] + torch.tensor([0.0, 1.5])], 1)
    assert topo.braid_mask(side_by_side, eps=2.0)[0, 0, 0, 1].item()


def test_equal_lane_distances_keep_the_lower_index_first_at_any_distance():
    """Successive lanes share end points, so exact ties are common; far from the agent, adding a multiple of the
    index no longer survives float32 rounding, so the order must come from the sort itself (as in ONNX TopK)."""
    xs = torch.linspace(0.0, 9.0, 10)
    for far in (1.0, 300.0):
        lane = torch.stack([xs, torch.full_like(xs, far)], -1)
        lanes = torch.stack([lane, lane.flip(0), lane, lane + 50.0])[None]  # lanes 0, 1, 2 tie exactly
        traj = _line((0.0, 0.0), (0.0, 0.0))[None, None, None]
        mask = torch.ones(1, 4, dtype=torch.bool)
        idx = topo.preselect_lanes(traj, lanes, mask, 3, 5)
        assert idx[0, 0, 0].tolist() == [0, 1, 2]


@pytest.mark.parametrize("search_stride", [3, 5])
def test_coarse_closest_step_search_finds_the_exact_step_of_a_single_minimum(search_stride):
    """A trajectory passing a lane once: the coarse grid and its refinement window find the exact step."""
    traj = _line((0.0, 0.0), (0.0, 1.0))[None, None, None]  # north along x = 0, y = 1 .. 30
    ys = torch.linspace(-10.0, 10.0, 10)
    lanes = torch.stack([torch.stack([ys, torch.full_like(ys, y0)], -1) for y0 in (15.3, 29.6, 1.2, 7.0)])
    sel = lanes[None, None, None]  # (1, 1, 1, M=4, P, 2)
    lx, ly = sel[..., 0], sel[..., 1]
    exact = topo.closest_steps(traj, lx, ly, 1)
    assert exact[0, 0, 0].tolist() == [14, 29, 0, 6]  # waypoint t is at y = t + 1
    torch.testing.assert_close(topo.closest_steps(traj, lx, ly, search_stride), exact, rtol=0, atol=0)


def test_present_pose_preselection_gives_every_mode_of_an_agent_the_same_lanes():
    """preselect_stride=0: lanes nearest the present position, shared by the agent's modes (two modes heading
    to different lanes still read the same ones)."""
    east, north = _line((0.0, 0.0), (1.0, 0.0)), _line((0.0, 0.0), (0.0, 1.0))
    traj = torch.stack([east, north])[None, None]  # (1, A=1, K=2, T, 2)
    xs = torch.linspace(-5.0, 5.0, 10)
    lanes = torch.stack(
        [
            torch.stack([xs + 30.0, torch.full_like(xs, 1.0)], -1),  # ahead of mode 0
            torch.stack([torch.full_like(xs, 1.0), xs + 30.0], -1),  # ahead of mode 1
            torch.stack([xs, torch.full_like(xs, -2.0)], -1),
        ]
    )[None]  # at the present position
    kin = topo.kinematics(traj, torch.zeros(1, 1, 2), DT)
    table = _table(lanes, torch.ones(1, 3, dtype=torch.bool))
    rot = rotation(torch.zeros(1, 1))
    per_mode = topo.traj_lane(kin, torch.zeros(1, 1, 2), rot, table, 1, 5)
    present = topo.traj_lane(kin, torch.zeros(1, 1, 2), rot, table, 1, 0)
    assert per_mode.idx[0, 0, :, 0].tolist() != [2, 2]
    # one selection per agent (mode axis 1), read by both modes: features per mode, lanes once
    assert present.idx.shape == (1, 1, 1, 1) and present.idx.item() == 2 and present.lanes_local.shape[2] == 1
    assert present.feat.shape[:4] == (1, 1, 2, 1) and present.dist.shape == (1, 1, 2, 1)
    assert present.dist[0, 0, 0, 0] != present.dist[0, 0, 1, 0]  # each mode's own distance to the lane


def test_lane_table_appends_masked_zero_lanes_and_packs_each_lane_once():
    points = torch.arange(2 * 2 * 3 * 2, dtype=torch.float32).reshape(2, 2, 3, 2) + 1.0  # (B, L, P, 2), no zeros
    attr = torch.full((2, 2, 4), 7.0)
    mask = torch.tensor([[True, False], [True, True]])
    t = topo.lane_table(points, attr, mask, 3)
    assert t.points.shape == (2, 5, 3, 2) and t.mask.dtype == torch.bool and t.packed.shape == (2, 5, 2 * 3 + 4 + 1)
    assert torch.equal(t.points[:, :2], points) and not t.points[:, 2:].any()
    assert torch.equal(t.mask, torch.tensor([[True, False, False, False, False], [True, True, False, False, False]]))
    assert torch.equal(t.packed[:, :2, :3], points[..., 0]) and torch.equal(t.packed[:, :2, 3:6], points[..., 1])
    assert torch.equal(t.packed[:, :2, 6:10], attr) and not t.packed[:, 2:].any()
    assert torch.equal(t.packed[..., -1] > 0.5, t.mask)  # the flag column is the mask
