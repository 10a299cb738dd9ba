"""Batched plane geometry: rotations, agent frames, finite differences (pure functions, ONNX-exportable).

Convention: R(h) is the counter-clockwise rotation acting on column vectors. A scene-frame point p is expressed
in the frame of an agent at origin O with heading h as R(h)^T (p - O), which is the paper's row-vector form
y^(i) = (y - O_i) [[cos, -sin], [sin, cos]]. `rotation(h)` holds R(h) as (..., 4) [cos h, -sin h, sin h, -sin h] (not R
flattened: the fourth entry is -sin so that R^T's sin terms are one Slice too; never reshape it to 2 x 2): every
use takes its coefficients with one Slice each (`rotate`, `rotate_inv`, `rotate_parts`, `rotate_inv_parts`,
`heading_vector`), where a (..., 2, 2) matrix needed a Slice and a Gather per coefficient and a sign product per call
in onnxruntime. Large tensors are rotated on separate x and y components (`rotate_parts`, `rotate_inv_parts`, and
`to_frame` / `from_frame` with an origin), small ones whole (`rotate`, `rotate_inv`).
"""

from __future__ import annotations

import torch
from torch import Tensor

ROTATION_DIM = 4  # last axis of `rotation`: cos, -sin, sin, -sin (R's and R^T's sin terms each one Slice)


def rotation(heading: Tensor) -> Tensor:
    """(...,) radians -> (..., ROTATION_DIM) counter-clockwise rotations R(h) as [cos h, -sin h, sin h, -sin h]."""
    c, s = torch.cos(heading), torch.sin(heading)
    return torch.stack([c, -s, s, -s], -1)


def rotation_of(direction: Tensor) -> Tensor:
    """(..., 2) unit vectors (cos, sin) -> (..., ROTATION_DIM) the rotations onto them (`rotation`)."""
    s = direction[..., 1:]
    return torch.cat([direction[..., :1], -s, s, -s], -1)


def heading_vector(rot: Tensor) -> Tensor:
    """(..., ROTATION_DIM) -> (..., 2) (cos h, sin h), the unit vector of the heading."""
    return rot[..., ::2]


def heading_of(vec: Tensor) -> Tensor:
    """(..., 2) -> (...,) atan2(y, x), and 0 for a zero vector in torch AND in onnxruntime.

    ONNX has no Atan2: the exporter writes atan(y / x) plus quadrant fixes, which gives NaN for (0, 0) (a
    zero-length or padded lane), where torch gives 0. Zero vectors are replaced by (1, 0) first, so every
    other input gives exactly torch.atan2."""
    zero = (vec[..., 0] == 0) & (vec[..., 1] == 0)
    x = torch.where(zero, torch.ones_like(vec[..., 0]), vec[..., 0])
    return torch.atan2(vec[..., 1], x)


def _rotated(vec: Tensor, cos: Tensor, signed_sin: Tensor) -> Tensor:
    """vec * cos + swap(vec) * signed_sin: (x, y) -> (c x + s0 y, c y + s1 x), as whole tensors.

    Written without a (..., 2, 2) product + reduction (slow in onnxruntime) and without splitting and
    re-stacking the components (four kernels more per call); the same floating-point operations as
    per-component code."""
    return vec * cos + vec.flip(-1) * signed_sin


def rotate(vec: Tensor, rot: Tensor) -> Tensor:
    """Apply R to vectors: vec (..., 2), rot (..., ROTATION_DIM) broadcastable -> (..., 2)."""
    return _rotated(vec, rot[..., :1], rot[..., 1:3])  # (c x - s y, c y + s x)


def rotate_inv(vec: Tensor, rot: Tensor) -> Tensor:
    """Apply R^T to vectors (scene-frame direction -> frame of R): vec (..., 2), rot (..., ROTATION_DIM)."""
    return _rotated(vec, rot[..., :1], rot[..., 2:])  # (c x + s y, c y - s x)


def _rotated_parts(x: Tensor, y: Tensor, rot: Tensor, sin_at: int) -> tuple[Tensor, Tensor]:
    """(x c + y s0, y c + x s1) with (s0, s1) = rot[..., sin_at], rot[..., sin_at + 1]: `_rotated` on separate
    components, the signs taken from the layout as there. rot must have x's rank (its last axis standing for x's
    points): one rotation per row of points, never an outer product of the two."""
    if rot.dim() != x.dim():
        raise ValueError(f"rotation of points: rot needs the rank of x ({x.dim()}), got {rot.dim()}")
    c, s0, s1 = rot[..., :1], rot[..., sin_at : sin_at + 1], rot[..., sin_at + 1 : sin_at + 2]
    return x * c + y * s0, y * c + x * s1


def rotate_parts(x: Tensor, y: Tensor, rot: Tensor) -> tuple[Tensor, Tensor]:
    """`rotate` on separate components x, y (..., N), rot (..., ROTATION_DIM) whose leading axes broadcast to theirs:
    (c x - s y, c y + s x), the same floating-point operations. For large tensors: a broadcast whose operand varies
    along a trailing axis of 2 (the sin terms of `rotate`) took ~8-9 ns per element in onnxruntime, against ~1 ns
    for these, whose operands are constant along the points (docs/latency_history.md, session 22)."""
    return _rotated_parts(x, y, rot, 1)


def rotate_inv_parts(x: Tensor, y: Tensor, rot: Tensor) -> tuple[Tensor, Tensor]:
    """`rotate_inv` on separate components (`rotate_parts`): (c x + s y, c y - s x)."""
    return _rotated_parts(x, y, rot, 2)


def _origin_parts(x: Tensor, origin: Tensor, rot: Tensor) -> tuple[Tensor, Tensor]:
    """origin (..., 2) cut into (..., 1) x and y, after checking that x, origin and rot have the same rank."""
    if not origin.dim() == rot.dim() == x.dim():  # an extra frame axis would broadcast to an outer product
        dims = f"{x.dim()}, {origin.dim()}, {rot.dim()}"
        raise ValueError(f"frame of points: x, origin and rot need the same number of axes, got {dims}")
    ox, oy = origin.split(1, -1)  # one Split
    return ox, oy


def to_frame(x: Tensor, y: Tensor, origin: Tensor, rot: Tensor) -> Tensor:
    """Scene-frame coordinates x, y (..., N) of N points per frame -> (..., N, 2) in the frame at origin (..., 2)
    with rotation rot (..., ROTATION_DIM), whose leading axes broadcast to x's: `rotate_inv(p - origin, rot)`'s
    floating-point operations on separate components (`rotate_inv_parts`)."""
    ox, oy = _origin_parts(x, origin, rot)
    return torch.stack(rotate_inv_parts(x - ox, y - oy, rot), -1)


def from_frame(x: Tensor, y: Tensor, origin: Tensor, rot: Tensor) -> Tensor:
    """Inverse of `to_frame`: frame coordinates x, y (..., N) -> (..., N, 2) scene frame, `rotate(p, rot) + origin`'s
    floating-point operations on separate components."""
    ox, oy = _origin_parts(x, origin, rot)
    rx, ry = rotate_parts(x, y, rot)
    return torch.stack([rx + ox, ry + oy], -1)


def safe_norm(vec: Tensor, eps: float = 1e-12) -> Tensor:
    """(..., 2) -> (...,) Euclidean norm with a finite gradient at zero."""
    return torch.sqrt(torch.clamp_min((vec * vec).sum(-1), eps))


def soft_direction(vec: Tensor, scale: float) -> Tensor:
    """(..., 2) -> (..., 2) vec / sqrt(|vec|^2 + scale^2): (cos, sin) of the angle for |vec| >> scale, fading
    continuously to 0 as |vec| -> 0 (the angle of a near-zero offset is numerical noise)."""
    return vec / torch.sqrt((vec * vec).sum(-1, keepdim=True) + scale * scale)


def velocity_acceleration(traj: Tensor, start: Tensor, dt: float) -> tuple[Tensor, Tensor]:
    """Finite-difference velocity and acceleration of future trajectories.

    Args:
        traj: (..., T, 2) future positions (any frame), metres.
        start: (..., 2) present position in the same frame, broadcastable to traj[..., 0, :]
            (prepended so that v(0) is defined).
        dt: seconds between steps.

    Returns:
        v: (..., T, 2) m/s, v(t) = (y(t) - y(t-1)) / dt with y(-1) = start.
        a: (..., T, 2) m/s^2, a(t) = (v(t) - v(t-1)) / dt for t >= 1 and a(0) = a(1) (T >= 2).
    """
    prev = torch.cat([start.unsqueeze(-2).expand_as(traj[..., :1, :]), traj[..., :-1, :]], -2)
    v = (traj - prev) / dt
    a_tail = (v[..., 1:, :] - v[..., :-1, :]) / dt
    a = torch.cat([a_tail[..., :1, :], a_tail], -2)
    return v, a
