"""Joint (multi-agent, multi-world) forecasting metrics, vectorised numpy over scenes with masks.

Shapes: B scenes, A agents, K joint modes (mode k of every agent is one predicted world), T future steps.
All positions in one frame (the scene frame), metres. `scored` (B, A) selects the agents that are scored;
padded agents and scenes are simply not scored. A scene with no scored agent is left out of every average.

INTERACTION (minJoint*), per scene, then averaged over scenes:
    * minJointADE: min over k of the mean over scored agents and steps of the displacement error.
    * minJointFDE: min over k of the mean over scored agents of the final displacement error.
      ADE and FDE take their own argmin over k (the best world for ADE may differ from the one for FDE).
    * minJointMR (official INTERPRET, MA README L96-107, typo corrected as in SA README L87): the final
      error is rotated into the GT heading at T; agent n misses in world k if |lat| > 1 m or
      |lon| > tau(v_n), v_n its own GT speed at T. Per scene: min over k of the missed fraction.
    * minJointMR_paper (SRefiner paper, supplementary "Evaluation metrics"): the Euclidean final error
      > tau(v_n), counted in the best-FDE world idx_FDE = argmin_k mean FDE, as a fraction of the scored
      agents of the scene. tau is the same piecewise-linear threshold (the paper writes v <= 1.4 and
      1.4 < v <= 11; the function is continuous, so the two forms agree).
Argoverse 2 (paper supplementary, same section):
    * avgMinADE / avgMinFDE: identical per scene to minJointADE / minJointFDE, averaged over scenes.
    * actorMR: scored actors with FDE > 2 m in the best-FDE world, as a fraction of all scored actors
      of all scenes (pooled, not a mean of per-scene fractions).
Misses use a strict ">" (an error exactly at the threshold is a hit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from model.io_spec import DT

LAT_THRESHOLD: float = 1.0  # metres, official INTERPRET lateral miss threshold
AV2_MISS_THRESHOLD: float = 2.0  # metres, Argoverse 2 actorMR threshold
_V_LOW, _V_HIGH = 1.4, 11.0  # m/s, knees of the longitudinal threshold tau(v)


def final_speed(gt: np.ndarray, dt: float = DT) -> np.ndarray:
    """GT speed at the final step from the last two GT positions.

    Args:
        gt: (..., T, 2) positions, metres, T >= 2.
    Returns:
        (...,) speed in m/s.
    """
    return np.linalg.norm(gt[..., -1, :] - gt[..., -2, :], axis=-1) / dt


def final_heading(psi: np.ndarray) -> np.ndarray:
    """GT heading at the final step. psi: (..., T) radians -> (...,)."""
    return psi[..., -1]


def miss_threshold(speed: np.ndarray) -> np.ndarray:
    """tau(v): 1 m below 1.4 m/s, linear to 2 m at 11 m/s, 2 m above. (...,) m/s -> (...,) metres."""
    return 1.0 + np.clip((speed - _V_LOW) / (_V_HIGH - _V_LOW), 0.0, 1.0)


def _errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(B, A, K, T, 2), (B, A, T, 2) -> (B, A, K, T) displacement error."""
    return np.linalg.norm(pred - gt[:, :, None], axis=-1)


def _scene_mean(per_agent: np.ndarray, scored: np.ndarray) -> np.ndarray:
    """Mean over scored agents: (B, A, K) values, (B, A) mask -> (B, K); 0 where nothing is scored."""
    w = scored.astype(np.float64)[..., None]
    n = np.maximum(w.sum(axis=1), 1.0)
    return (per_agent * w).sum(axis=1) / n


def joint_ade_fde(pred: np.ndarray, gt: np.ndarray, scored: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-scene, per-world ADE and FDE over the scored agents.

    Args:
        pred: (B, A, K, T, 2); gt: (B, A, T, 2); scored: (B, A) bool.
    Returns:
        ade_k (B, K) mean over scored agents and steps, fde_k (B, K) mean over scored agents at T;
        0 for scenes without scored agents.
    """
    err = _errors(pred, gt)
    return _scene_mean(err.mean(axis=-1), scored), _scene_mean(err[..., -1], scored)


def end_offsets_lon_lat(
    pred: np.ndarray, gt: np.ndarray, gt_final_heading: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """End-point offsets of every world in the frame of the ground truth's final heading.

    Args:
        pred: (B, A, K, T, 2); gt: (B, A, T, 2); gt_final_heading: (B, A) rad.
    Returns:
        lon, lat (B, A, K) metres: along and across the heading (positive ahead / to the left).
    """
    d = pred[..., -1, :] - gt[:, :, None, -1, :]  # (B, A, K, 2)
    c, s = np.cos(gt_final_heading)[..., None], np.sin(gt_final_heading)[..., None]
    return d[..., 0] * c + d[..., 1] * s, -d[..., 0] * s + d[..., 1] * c


def interpret_misses(
    pred: np.ndarray, gt: np.ndarray, gt_final_heading: np.ndarray, gt_final_speed: np.ndarray
) -> np.ndarray:
    """Official INTERPRET miss of each agent in each world.

    Args:
        pred: (B, A, K, T, 2); gt: (B, A, T, 2); gt_final_heading, gt_final_speed: (B, A) rad, m/s.
    Returns:
        (B, A, K) bool, True where |lat| > 1 m or |lon| > tau(v) in the GT heading frame at T.
    """
    lon, lat = end_offsets_lon_lat(pred, gt, gt_final_heading)
    return (np.abs(lat) > LAT_THRESHOLD) | (np.abs(lon) > miss_threshold(gt_final_speed)[..., None])


def _best_world(values: np.ndarray, per_agent: np.ndarray) -> np.ndarray:
    """Pick per_agent (B, A, K) at the argmin over K of values (B, K) -> (B, A)."""
    k = values.argmin(axis=1)
    return np.take_along_axis(per_agent, k[:, None, None], axis=2)[..., 0]


@dataclass(frozen=True)
class PerScene:
    """Per-scene joint metrics, each (B,); `valid` marks scenes with at least one scored agent.

    `actor_misses` is the number of scored agents with FDE > 2 m in the best-FDE world (for actorMR).
    """

    ade: np.ndarray
    fde: np.ndarray
    mr: np.ndarray
    mr_paper: np.ndarray
    actor_misses: np.ndarray
    n_scored: np.ndarray
    valid: np.ndarray


def evaluate_joint_per_scene(
    pred: np.ndarray,
    gt: np.ndarray,
    scored: np.ndarray,
    gt_final_heading: np.ndarray,
    gt_final_speed: np.ndarray,
) -> PerScene:
    """All joint metrics per scene. Shapes as in `joint_ade_fde`; heading and speed (B, A)."""
    scored = scored.astype(bool)
    ade_k, fde_k = joint_ade_fde(pred, gt, scored)
    n = scored.sum(axis=1)
    miss_k = _scene_mean(interpret_misses(pred, gt, gt_final_heading, gt_final_speed), scored)
    final_err = _errors(pred[..., -1:, :], gt[..., -1:, :])[..., 0]  # (B, A, K)
    best_err = _best_world(fde_k, final_err)  # (B, A)
    paper_miss = (best_err > miss_threshold(gt_final_speed)) & scored
    actor_miss = (best_err > AV2_MISS_THRESHOLD) & scored
    return PerScene(
        ade=ade_k.min(axis=1),
        fde=fde_k.min(axis=1),
        mr=miss_k.min(axis=1),
        mr_paper=paper_miss.sum(axis=1) / np.maximum(n, 1),
        actor_misses=actor_miss.sum(axis=1),
        n_scored=n,
        valid=n > 0,
    )


class Accumulator:
    """Exact aggregation of `evaluate_joint` over many batches (sums of per-scene values and counts)."""

    def __init__(self) -> None:
        self.sums = {"ade": 0.0, "fde": 0.0, "mr": 0.0, "mr_paper": 0.0}
        self.scenes = 0
        self.scored_agents = 0
        self.actor_misses = 0

    def update(
        self,
        pred: np.ndarray,
        gt: np.ndarray,
        scored: np.ndarray,
        gt_final_heading: np.ndarray,
        gt_final_speed: np.ndarray,
    ) -> PerScene:
        """Add one batch (shapes as in `evaluate_joint_per_scene`); returns its per-scene values."""
        ps = evaluate_joint_per_scene(pred, gt, scored, gt_final_heading, gt_final_speed)
        self.add(ps)
        return ps

    def add(self, ps: PerScene) -> None:
        """Add precomputed per-scene values."""
        for key in self.sums:
            self.sums[key] += float(getattr(ps, key)[ps.valid].sum())
        self.scenes += int(ps.valid.sum())
        self.scored_agents += int(ps.n_scored.sum())
        self.actor_misses += int(ps.actor_misses.sum())

    def result(self) -> dict[str, float]:
        """Scene-averaged metrics; NaN metrics when no scene was scored."""
        n = self.scenes if self.scenes else float("nan")
        return {
            "minJointADE": self.sums["ade"] / n,
            "minJointFDE": self.sums["fde"] / n,
            "minJointMR": self.sums["mr"] / n,
            "minJointMR_paper": self.sums["mr_paper"] / n,
            "scenes": float(self.scenes),
            "scored_agents": float(self.scored_agents),
        }

    def result_av2(self) -> dict[str, float]:
        """Argoverse 2 names: avgMinADE, avgMinFDE (scene means) and actorMR (pooled over actors)."""
        r = self.result()
        agents = self.scored_agents if self.scored_agents else float("nan")
        return {
            "avgMinADE": r["minJointADE"],
            "avgMinFDE": r["minJointFDE"],
            "actorMR": self.actor_misses / agents,
        }


def evaluate_joint(
    pred: np.ndarray,
    gt: np.ndarray,
    scored: np.ndarray,
    gt_final_heading: np.ndarray,
    gt_final_speed: np.ndarray,
) -> dict[str, float]:
    """minJointADE/FDE/MR (MR = official INTERPRET), minJointMR_paper, scenes, scored_agents for one batch."""
    acc = Accumulator()
    acc.update(pred, gt, scored, gt_final_heading, gt_final_speed)
    return acc.result()


def score_batch(acc: Accumulator, pred: np.ndarray, batch) -> None:  # noqa: ANN001 (model.data.scene.SceneBatch)
    """Add one batch's predictions (B, A, K, T, 2), scene frame, to `acc`: GT, scored mask, final heading and
    speed all come from the batch."""
    acc.update(pred, batch.fut_xy, batch.scored, final_heading(batch.fut_psi), final_speed(batch.fut_xy))
