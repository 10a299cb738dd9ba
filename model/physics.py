"""Physics reference forecaster: K = NUM_MODES joint worlds from the observed history only.

Motion model (discrete constant turn rate and velocity, CTRV): every future step moves the agent by a
displacement of constant length s (metres per step) whose direction turns by a constant w (rad per step):
    d_n = s * (cos(theta + n * w), sin(theta + n * w)),  x_n = x_0 + sum_{m <= n} d_m,  n = 1..T.
It is exact for a straight constant-speed history (w = 0) and for a uniformly sampled circular history.

Estimates from the last `FIT_STEPS` displacements between consecutive valid history steps:
    s = their mean length; theta = direction of the latest one; w = mean change of direction between
    consecutive ones, clipped to `MAX_YAW_RATE`. An agent slower than `MIN_SPEED` uses the present heading
    (pose) and w = 0. An agent with a single observed step stays put (s = 0).

The six worlds (mode k applies to every agent of the scene, `PhysicsConfig` defaults):
    0 CTRV; 1 CV (w = 0); 2 CTRV at 0.8 x speed; 3 CTRV at 1.2 x speed;
    4 CTRV with the yaw rate + 0.15 rad/s (left bias); 5 CTRV with the yaw rate - 0.15 rad/s (right bias).

CLI: `srefiner physics --data-root DIR [--split val] --cache-dir .cache/scenes` scores the physics
reference on the cached scenes of a split with `model.metrics` and `model.safety` and prints a JSON object.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from model.data.scene import SceneBatch
from model.io_spec import DT, FUT_STEPS, NUM_MODES

FIT_STEPS: int = 3  # most recent displacements used for the estimates
MIN_SPEED: float = 0.5  # m/s; below this the displacement direction is noise
MAX_YAW_RATE: float = 1.0  # rad/s, clip of the estimated turn rate


@dataclass(frozen=True)
class PhysicsConfig:
    """Per-world scaling of speed and of the yaw rate (w * yaw_scale + yaw_bias), length NUM_MODES."""

    speed_scale: tuple[float, ...] = (1.0, 1.0, 0.8, 1.2, 1.0, 1.0)
    yaw_scale: tuple[float, ...] = (1.0, 0.0, 1.0, 1.0, 1.0, 1.0)
    yaw_bias: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.15, -0.15)  # rad/s
    fut_steps: int = FUT_STEPS
    dt: float = DT

    def __post_init__(self) -> None:
        sizes = {len(self.speed_scale), len(self.yaw_scale), len(self.yaw_bias)}
        if sizes != {NUM_MODES}:
            raise ValueError(f"physics variants must have {NUM_MODES} entries each, got {sorted(sizes)}")


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def estimate_motion(
    hist_xy: np.ndarray, hist_mask: np.ndarray, pose: np.ndarray, dt: float = DT
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step length, direction and turn per step from the history.

    Args:
        hist_xy: (B, A, H, 2) scene frame, metres; hist_mask: (B, A, H) bool; pose: (B, A, 3) x, y, heading.
    Returns:
        s (B, A) metres per step, theta (B, A) rad, w (B, A) rad per step.
    """
    d = np.diff(hist_xy, axis=-2)[..., -FIT_STEPS:, :]  # (B, A, F, 2)
    ok = (hist_mask[..., 1:] & hist_mask[..., :-1])[..., -FIT_STEPS:]
    length = np.linalg.norm(d, axis=-1)
    n = ok.sum(axis=-1)
    s = np.where(ok, length, 0.0).sum(axis=-1) / np.maximum(n, 1)
    moving = s >= MIN_SPEED * dt
    ang = np.arctan2(d[..., 1], d[..., 0])
    theta = np.where(moving & ok[..., -1], ang[..., -1], pose[..., 2])
    long_ok = ok & (length >= MIN_SPEED * dt)
    turn_ok = long_ok[..., 1:] & long_ok[..., :-1]
    turns = np.where(turn_ok, _wrap(np.diff(ang, axis=-1)), 0.0)
    w = turns.sum(-1) / np.maximum(turn_ok.sum(-1), 1)
    w = np.clip(np.where(moving, w, 0.0), -MAX_YAW_RATE * dt, MAX_YAW_RATE * dt)
    return s, theta, w


def rollout(origin: np.ndarray, s: np.ndarray, theta: np.ndarray, w: np.ndarray, steps: int) -> np.ndarray:
    """Discrete CTRV rollout. origin (..., 2), s/theta/w (...,) -> (..., steps, 2)."""
    n = np.arange(1, steps + 1)
    heading = theta[..., None] + w[..., None] * n
    d = s[..., None, None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return origin[..., None, :] + np.cumsum(d, axis=-2)


def predict_physics(
    hist_xy: np.ndarray, hist_mask: np.ndarray, pose: np.ndarray, config: PhysicsConfig | None = None
) -> np.ndarray:
    """K joint worlds from the history (see the module docstring).

    Args:
        hist_xy: (B, A, H, 2) scene frame, metres; hist_mask: (B, A, H) bool; pose: (B, A, 3).
    Returns:
        (B, A, K, T, 2) float32 scene frame, K = NUM_MODES, T = config.fut_steps.
    """
    config = config or PhysicsConfig()
    s, theta, w = estimate_motion(hist_xy, hist_mask, pose, config.dt)
    speed = np.asarray(config.speed_scale)
    w_k = w[..., None] * np.asarray(config.yaw_scale) + np.asarray(config.yaw_bias) * config.dt
    w_k = np.where(s[..., None] > 0, w_k, 0.0)
    origin = np.broadcast_to(hist_xy[..., -1, None, :], (*s.shape, len(speed), 2))
    theta_k = np.broadcast_to(theta[..., None], w_k.shape)
    out = rollout(origin, s[..., None] * speed, theta_k, w_k, config.fut_steps)
    return out.astype(np.float32)


# --- CLI -----------------------------------------------------------------------------------------------


def register(subparsers: argparse._SubParsersAction) -> None:
    from model.cli_args import add_data_args

    p = subparsers.add_parser("physics", help="score the physics reference forecaster on a cached split")
    add_data_args(p)
    p.add_argument("--split", default="val", choices=("train", "val", "all"))
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--max-batches", type=int, default=0, help="stop after this many batches (0: all)")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON result here")
    p.set_defaults(func=run_cli)


def run_cli(args: argparse.Namespace) -> int:
    from model.data.dataset import SceneDataset, iter_batches
    from model.data.split import split_recordings

    recordings = split_recordings(args.data_root, args.split)
    if not recordings:
        raise SystemExit(f"{args.data_root}: no recordings of split {args.split!r}")
    dataset = SceneDataset(args.cache_dir, recordings, data_root=args.data_root)
    result = evaluate_physics(iter_batches(dataset, args.batch_size, shuffle=False), args.max_batches)
    result.update(split=args.split, recordings=float(len(recordings)))
    text = json.dumps(result, indent=2, sort_keys=True)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0


def evaluate_physics(batches: Iterable[SceneBatch], max_batches: int = 0) -> dict[str, float | str]:
    """Joint metrics and safety figures of the physics reference over batches.

    Collision and off-lane figures use the scored agents only (their GT future is complete), the GT
    reference collision rate uses their GT futures as one world.
    """
    from model.metrics import Accumulator, final_heading, final_speed
    from model.safety import collision_counts, offlane_counts

    acc = Accumulator()
    counts = np.zeros(6, dtype=np.int64)  # pred collide, pairs, gt collide, gt pairs, off-lane, waypoints
    for n, batch in enumerate(batches):
        if max_batches and n >= max_batches:
            break
        pred = predict_physics(batch.hist_xy, batch.hist_mask, batch.pose)
        acc.update(pred, batch.fut_xy, batch.scored, final_heading(batch.fut_psi), final_speed(batch.fut_xy))
        gt_world = batch.fut_xy[:, :, None]
        h0 = batch.pose[..., 2]
        counts += (
            *collision_counts(pred, batch.size, batch.scored, h0),
            *collision_counts(gt_world, batch.size, batch.scored, h0),
            *offlane_counts(pred, batch.lanes, batch.lane_attr, batch.lane_mask, batch.scored),
        )
    result: dict[str, float | str] = {**acc.result(), **acc.result_av2()}
    ratio = counts[0::2] / np.maximum(counts[1::2], 1)
    result.update(collision_rate=ratio[0], collision_rate_gt=ratio[1], offlane_rate=ratio[2])
    return {k: (float(v) if not isinstance(v, str) else v) for k, v in result.items()}


def physics_modes(batch: SceneBatch) -> np.ndarray:
    """(B, A, K, T, 2) float32 physics-reference modes of a collated batch, scene frame."""
    return predict_physics(batch.hist_xy, batch.hist_mask, batch.pose).astype(np.float32)
