import numpy as np
import pytest

from model.data.polyline import arc_length, cut_and_resample, num_pieces, resample


def test_resample_straight_line_is_evenly_spaced() -> None:
    line = np.array([[0.0, 0.0], [1.0, 0.0], [10.0, 0.0]])
    out = resample(line, 11)
    np.testing.assert_allclose(out, np.stack([np.arange(11.0), np.zeros(11)], axis=1), atol=1e-12)


def test_resample_keeps_ends_and_handles_duplicate_points() -> None:
    line = np.array([[0.0, 0.0], [0.0, 0.0], [3.0, 4.0], [3.0, 4.0]])
    out = resample(line, 6)
    np.testing.assert_allclose(out[[0, -1]], [[0, 0], [3, 4]])
    np.testing.assert_allclose(np.diff(arc_length(out)), 1.0, atol=1e-12)


def test_degenerate_polyline_repeats_its_point() -> None:
    np.testing.assert_allclose(resample(np.array([[2.0, 5.0]]), 4), np.tile([[2.0, 5.0]], (4, 1)))


@pytest.mark.parametrize(
    ("length", "pieces"), [(5.0, 1), (20.0, 1), (20.5, 2), (45.0, 3)], ids=["short", "exact", "over", "long"]
)
def test_length_cut(length: float, pieces: int) -> None:
    line = np.array([[0.0, 0.0], [0.0, length]])
    assert num_pieces(line, 20.0) == pieces
    out = cut_and_resample(line, 20.0, 10)
    assert out.shape == (pieces, 10, 2)
    piece_len = np.linalg.norm(out[:, -1] - out[:, 0], axis=1)
    np.testing.assert_allclose(piece_len, length / pieces)
    assert (piece_len <= 20.0 + 1e-9).all()
    np.testing.assert_allclose(out[1:, 0], out[:-1, -1])  # pieces are contiguous
    np.testing.assert_allclose(out[0, 0], [0, 0])
    np.testing.assert_allclose(out[-1, -1], [0, length])  # direction kept


def test_cut_follows_a_corner() -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    out = cut_and_resample(line, 10.0, 3)
    np.testing.assert_allclose(out, [[[0, 0], [5, 0], [10, 0]], [[10, 0], [10, 5], [10, 10]]], atol=1e-12)
