"""The (..., ROTATION_DIM) rotation layout against the 2 x 2 matrix it stands for, hand-computed cases."""

import math

import pytest
import torch

from model.nn.geometry import (
    ROTATION_DIM,
    from_frame,
    heading_vector,
    rotate,
    rotate_inv,
    rotate_inv_parts,
    rotate_parts,
    rotation,
    rotation_of,
    to_frame,
)


def _matrix(h: torch.Tensor) -> torch.Tensor:
    """(...,) -> (..., 2, 2) R(h), counter-clockwise, on column vectors."""
    c, s = torch.cos(h), torch.sin(h)
    return torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)


def test_quarter_turns_by_hand() -> None:
    r = rotation(torch.tensor(math.pi / 2, dtype=torch.float64))
    assert r.shape == (ROTATION_DIM,)
    x = torch.tensor([1.0, 0.0], dtype=torch.float64)
    assert torch.allclose(rotate(x, r), torch.tensor([0.0, 1.0], dtype=torch.float64), atol=1e-15)  # +x -> +y
    assert torch.allclose(rotate_inv(x, r), torch.tensor([0.0, -1.0], dtype=torch.float64), atol=1e-15)
    assert torch.allclose(heading_vector(r), torch.tensor([0.0, 1.0], dtype=torch.float64), atol=1e-15)


def test_rotate_and_inverse_match_the_matrix_and_undo_each_other() -> None:
    g = torch.Generator().manual_seed(0)
    h = torch.rand(5, 3, generator=g, dtype=torch.float64) * 8.0 - 4.0
    v = torch.randn(5, 3, 2, generator=g, dtype=torch.float64) * 30.0
    m, r = _matrix(h), rotation(h)
    assert torch.allclose(rotate(v, r), (m @ v.unsqueeze(-1))[..., 0], atol=1e-12)
    assert torch.allclose(rotate_inv(v, r), (m.transpose(-1, -2) @ v.unsqueeze(-1))[..., 0], atol=1e-12)
    assert torch.allclose(rotate_inv(rotate(v, r), r), v, atol=1e-12)
    assert torch.equal(rotation_of(heading_vector(r)), r)  # the same layout from a unit vector


def test_to_frame_is_rotate_inv_of_the_offset_for_every_point() -> None:
    g = torch.Generator().manual_seed(1)
    h = torch.rand(2, 4, generator=g) * 6.0
    origin = torch.randn(2, 4, 2, generator=g) * 50.0
    pts = torch.randn(2, 4, 7, 2, generator=g) * 50.0  # 7 points per frame
    local = to_frame(pts[..., 0], pts[..., 1], origin, rotation(h))  # frames (2, 4), their points on the last axis
    want = rotate_inv(pts - origin[:, :, None], rotation(h)[:, :, None])
    assert local.shape == (2, 4, 7, 2)
    assert torch.equal(local, want)  # the same floating-point operations


def test_to_frame_refuses_frames_of_another_rank() -> None:
    """origin with an extra axis (the (..., 2, 2) era's convention) would broadcast to an outer product silently."""
    x = torch.zeros(2, 4, 7)
    with pytest.raises(ValueError, match="same number of axes"):
        to_frame(x, x, torch.zeros(2, 4, 1, 2), rotation(torch.zeros(2, 4, 1)))


def test_component_rotations_are_the_whole_vector_ones_bit_for_bit() -> None:
    g = torch.Generator().manual_seed(2)
    h = torch.rand(3, 5, generator=g) * 6.0
    origin = torch.randn(3, 5, 2, generator=g) * 80.0
    pts = torch.randn(3, 5, 9, 2, generator=g) * 80.0
    r = rotation(h)  # (3, 5, ROTATION_DIM): one frame for the 9 points of each component tensor (3, 5, 9)
    rv = r[:, :, None]  # the same for the whole (3, 5, 9, 2) vectors
    x, y = pts[..., 0], pts[..., 1]
    assert torch.equal(torch.stack(rotate_parts(x, y, r), -1), rotate(pts, rv))
    assert torch.equal(torch.stack(rotate_inv_parts(x, y, r), -1), rotate_inv(pts, rv))
    back = from_frame(x, y, origin, r)
    assert torch.equal(back, rotate(pts, rv) + origin[:, :, None])  # what the refiner's outputs were computed as
    there = to_frame(back[..., 0], back[..., 1], origin, r)
    assert torch.allclose(there, pts, atol=1e-3)  # float32 round trip at ~100 m


def test_component_rotations_and_from_frame_refuse_rotations_of_another_rank() -> None:
    x = torch.zeros(3, 3)
    with pytest.raises(ValueError, match="rank of x"):
        rotate_parts(x, x, rotation(torch.zeros(3, 3)))  # one rotation per point would broadcast to (3, 3, 3)
    with pytest.raises(ValueError, match="same number of axes"):
        from_frame(x, x, torch.zeros(3, 1, 2), rotation(torch.zeros(3)))
