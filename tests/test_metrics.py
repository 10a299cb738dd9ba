"""Hand-computed cases for model.metrics."""

from __future__ import annotations

import numpy as np
import pytest

from model import metrics as m


def _line(t: int, start=(0.0, 0.0), step=(1.0, 0.0)) -> np.ndarray:
    """(T, 2) positions start + (n + 1) * step."""
    n = np.arange(1, t + 1)[:, None]
    return np.asarray(start) + n * np.asarray(step)


def _joint(pred, gt, scored, psi=None, v=None) -> dict[str, float]:
    """`evaluate_joint`, the one metric path; heading and speed default to 0 (east, slow)."""
    zeros = np.zeros(scored.shape)
    return m.evaluate_joint(pred, gt, scored, zeros if psi is None else psi, zeros if v is None else v)


def _av2(pred, gt, scored) -> dict[str, float]:
    acc = m.Accumulator()
    zeros = np.zeros(scored.shape)
    acc.update(pred, gt, scored, zeros, zeros)
    return acc.result_av2()


def _scene(gt_agents: list[np.ndarray], pred_worlds: list[list[np.ndarray]]):
    """One scene: gt (1, A, T, 2), pred (1, A, K, T, 2) from pred_worlds[k][a]."""
    gt = np.stack(gt_agents)[None]
    pred = np.stack([np.stack(w) for w in pred_worlds], axis=1)[None]
    return pred, gt


def test_stopped_agent_zero_and_constant_offset() -> None:
    gt = np.full((1, 1, 30, 2), 5.0)
    pred = np.stack([gt, gt + np.array([3.0, 4.0])], axis=2)  # world 0 exact, world 1 off by 5 m
    ade, fde = m.joint_ade_fde(pred, gt, np.ones((1, 1), bool))
    np.testing.assert_allclose(ade, [[0.0, 5.0]])
    np.testing.assert_allclose(fde, [[0.0, 5.0]])
    assert _joint(pred[:, :, 1:], gt, np.ones((1, 1), bool))["minJointADE"] == pytest.approx(5.0)
    np.testing.assert_allclose(m.final_speed(gt), [[0.0]])


def test_straight_lines_known_offset() -> None:
    gt = _line(30)
    pred, gt = _scene([gt], [[gt + [0.0, 1.0]], [gt + [0.0, 2.0]], [gt * 0.5]])
    scored = np.ones((1, 1), bool)
    ade, fde = m.joint_ade_fde(pred, gt, scored)
    np.testing.assert_allclose(ade[0, :2], [1.0, 2.0])
    np.testing.assert_allclose(ade[0, 2], np.mean(np.arange(1, 31) * 0.5))
    np.testing.assert_allclose(fde[0], [1.0, 2.0, 15.0])
    assert _joint(pred, gt, scored)["minJointADE"] == pytest.approx(1.0)
    assert _joint(pred, gt, scored)["minJointFDE"] == pytest.approx(1.0)
    np.testing.assert_allclose(m.final_speed(gt), [[10.0]])


def test_best_world_differs_between_ade_and_fde() -> None:
    gt0, gt1 = _line(2), _line(2, start=(0.0, 10.0))
    lateral = lambda g, e0, e1: g + np.array([[0.0, e0], [0.0, e1]])  # noqa: E731
    worlds = [
        [lateral(gt0, 0.0, 2.0), lateral(gt1, 0.0, 4.0)],  # ADE 1.5, FDE 3
        [lateral(gt0, 2.0, 2.0), lateral(gt1, 2.0, 2.0)],  # ADE 2.0, FDE 2
    ]
    pred, gt = _scene([gt0, gt1], worlds)
    scored = np.ones((1, 2), bool)
    ade, fde = m.joint_ade_fde(pred, gt, scored)
    np.testing.assert_allclose(ade, [[1.5, 2.0]])
    np.testing.assert_allclose(fde, [[3.0, 2.0]])
    assert ade.argmin(axis=1)[0] == 0 and fde.argmin(axis=1)[0] == 1
    assert _joint(pred, gt, scored)["minJointADE"] == pytest.approx(1.5)
    assert _joint(pred, gt, scored)["minJointFDE"] == pytest.approx(2.0)


def test_padded_agents_and_scenes_are_ignored() -> None:
    gt = np.zeros((2, 3, 4, 2))
    pred = np.zeros((2, 3, 2, 4, 2))
    pred[0, 0, :, :, 1] = 1.0  # the one scored agent: 1 m off in both worlds
    pred[0, 1:] = 100.0  # padded agents of scene 0
    pred[1] = 50.0  # scene 1 is pure padding
    scored = np.array([[True, False, False], [False, False, False]])
    zeros = np.zeros((2, 3))
    r = m.evaluate_joint(pred, gt, scored, zeros, zeros)
    assert r["minJointADE"] == pytest.approx(1.0) and r["minJointFDE"] == pytest.approx(1.0)
    assert r["minJointMR"] == 0.0 and r["minJointMR_paper"] == 0.0
    assert r["scenes"] == 1 and r["scored_agents"] == 1
    assert _joint(pred, gt, scored)["minJointFDE"] == pytest.approx(1.0)


def _final_offset_case(heading: float, speed: float, lon: float, lat: float):
    """One agent, one world, T = 2; final error (lon, lat) in the GT heading frame."""
    gt = np.zeros((1, 1, 2, 2))
    c, s = np.cos(heading), np.sin(heading)
    pred = np.zeros((1, 1, 1, 2, 2))
    pred[..., -1, :] = [lon * c - lat * s, lon * s + lat * c]
    return pred, gt, np.full((1, 1), heading), np.full((1, 1), speed)


@pytest.mark.parametrize(
    ("speed", "lon", "lat", "miss"),
    [
        (5.0, 0.0, 0.9, False),
        (5.0, 0.0, 1.1, True),
        (5.0, 0.0, -1.1, True),
        (0.5, 0.9, 0.0, False),
        (0.5, -1.1, 0.0, True),
        (6.2, 1.45, 0.0, False),  # tau(6.2) = 1.5
        (6.2, 1.55, 0.0, True),
        (11.0, 1.9, 0.0, False),
        (11.0, -2.1, 0.0, True),
        (30.0, 1.99, 0.99, False),
        (30.0, 2.01, 0.0, True),
    ],
    ids=[
        "lat0.9-hit",
        "lat1.1-miss",
        "lat-1.1-miss",
        "slow-lon0.9-hit",
        "slow-lon1.1-miss",
        "v6.2-lon1.45-hit",
        "v6.2-lon1.55-miss",
        "v11-lon1.9-hit",
        "v11-lon2.1-miss",
        "fast-box-corner-hit",
        "fast-lon2.01-miss",
    ],
)
@pytest.mark.parametrize("heading", [0.0, 1.0, -2.5], ids=["east", "rot1", "rot-2.5"])
def test_interpret_miss_lateral_longitudinal(heading, speed, lon, lat, miss) -> None:
    pred, gt, psi, v = _final_offset_case(heading, speed, lon, lat)
    assert bool(m.interpret_misses(pred, gt, psi, v)[0, 0, 0]) is miss
    assert _joint(pred, gt, np.ones((1, 1), bool), psi, v)["minJointMR"] == float(miss)


def test_miss_threshold_piecewise() -> None:
    v = np.array([0.0, 1.4, 6.2, 11.0, 20.0])
    np.testing.assert_allclose(m.miss_threshold(v), [1.0, 1.0, 1.5, 2.0, 2.0])


def test_paper_mr_is_euclidean_interpret_is_a_box() -> None:
    pred, gt, psi, v = _final_offset_case(0.3, 0.0, 0.9, 0.9)  # 1.27 m diagonal, slow agent
    scored = np.ones((1, 1), bool)
    assert _joint(pred, gt, scored, psi, v)["minJointMR"] == 0.0
    assert _joint(pred, gt, scored, psi, v)["minJointMR_paper"] == 1.0
    pred, gt, psi, v = _final_offset_case(0.3, 11.0, 1.3, 1.3)  # 1.84 m < tau(11) = 2, but lat > 1
    assert _joint(pred, gt, scored, psi, v)["minJointMR_paper"] == 0.0
    assert _joint(pred, gt, scored, psi, v)["minJointMR"] == 1.0


def test_interpret_min_over_worlds_paper_best_fde_world() -> None:
    gt0, gt1 = _line(2), _line(2, start=(0.0, 10.0))
    worlds = [
        [gt0 + [0.0, 1.5], gt1],  # FDE 0.75 (best), agent 0 misses: fraction 0.5
        [gt0 + [0.0, 0.9], gt1 + [0.0, 0.9]],  # FDE 0.9, no miss
    ]
    pred, gt = _scene([gt0, gt1], worlds)
    scored = np.ones((1, 2), bool)
    zeros = np.zeros((1, 2))  # heading east, slow
    r = m.evaluate_joint(pred, gt, scored, zeros, zeros)
    assert r["minJointMR"] == 0.0
    assert r["minJointMR_paper"] == pytest.approx(0.5)
    assert r["minJointFDE"] == pytest.approx(0.75)


def test_actor_mr_pools_actors_and_uses_best_fde_world() -> None:
    gt = np.zeros((2, 3, 2, 2))
    pred = np.zeros((2, 3, 2, 2, 2))
    pred[0, 0, 0, -1] = [3.0, 0.0]  # scene 0, world 0: one miss, FDE 3 (best: world 1 is worse)
    pred[0, 0, 1, -1] = [5.0, 0.0]
    scored = np.array([[True, False, False], [True, True, True]])
    r = _av2(pred, gt, scored)
    assert r["actorMR"] == pytest.approx(0.25)  # 1 of 4 actors, not mean(1, 0)
    assert r["avgMinFDE"] == pytest.approx(1.5)
    assert r["avgMinADE"] == pytest.approx(0.75)


def test_accumulator_matches_one_batch() -> None:
    rng = np.random.default_rng(0)
    b, a, k, t = 7, 5, 6, 30
    gt = np.cumsum(rng.normal(size=(b, a, t, 2)), axis=2)
    pred = gt[:, :, None] + rng.normal(scale=2.0, size=(b, a, k, t, 2))
    scored = rng.random((b, a)) < 0.6
    scored[3] = False
    psi, v = rng.uniform(-np.pi, np.pi, (b, a)), rng.uniform(0, 15, (b, a))
    whole = m.evaluate_joint(pred, gt, scored, psi, v)
    acc = m.Accumulator()
    for sl in (slice(0, 2), slice(2, 5), slice(5, 7)):
        acc.update(pred[sl], gt[sl], scored[sl], psi[sl], v[sl])
    for key, value in acc.result().items():
        assert value == pytest.approx(whole[key]), key
    assert whole["scenes"] == 6 and whole["scored_agents"] == scored.sum()
    assert 0.0 < whole["minJointMR"] < 1.0 and 0.0 < whole["minJointMR_paper"] < 1.0
    misses = np.linalg.norm(pred[..., -1, :] - gt[:, :, None, -1], axis=-1) > 2.0  # (B, A, K), AV2: 2 m
    fde = np.where(scored[..., None], np.linalg.norm(pred[..., -1, :] - gt[:, :, None, -1], axis=-1), 0).sum(1)
    best = fde.argmin(-1)  # (B,) best-FDE world (joint FDE sum = mean up to the per-scene count)
    pooled = sum(misses[i, scored[i], best[i]].sum() for i in range(b)) / scored.sum()
    assert acc.result_av2()["actorMR"] == pytest.approx(pooled)


def test_final_heading_and_empty_batch() -> None:
    psi = np.array([[[0.1, 0.2, 0.3]]])
    np.testing.assert_allclose(m.final_heading(psi), [[0.3]])
    r = m.Accumulator().result()
    assert r["scenes"] == 0 and np.isnan(r["minJointADE"])
