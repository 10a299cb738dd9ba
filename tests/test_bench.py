"""`srefiner bench` helpers: the graph comparison runs each graph in blocks, the graphs taking turns."""

from __future__ import annotations

import numpy as np
import pytest

from tools import bench


class _Recorder:
    """Stands in for an onnxruntime session: records which graph ran, in order."""

    def __init__(self, name: str, calls: list[str]) -> None:
        self.name, self.calls = name, calls

    def get_inputs(self) -> list[object]:
        class _Input:
            name = "pose"

        return [_Input()]

    def run(self, _outputs: object, feed: dict[str, np.ndarray]) -> list[np.ndarray]:
        assert set(feed) == {"pose"}
        self.calls.append(self.name)
        return [feed["pose"]]


def _runs(calls: list[str]) -> list[tuple[str, int]]:
    """Consecutive runs of one graph: [(name, count), ...]."""
    out: list[tuple[str, int]] = []
    for c in calls:
        out = out[:-1] + [(c, out[-1][1] + 1)] if out and out[-1][0] == c else [*out, (c, 1)]
    return out


@pytest.mark.parametrize(
    ("iters", "expected"),
    [
        # 4 blocks of 12, 11, 11, 11 timed runs, each after one warm-up run; the first graph alternates
        (45, [("new", 13), ("old", 13 + 12), ("new", 12 + 12), ("old", 12 + 12), ("new", 12)]),
        (7, [("new", 8), ("old", 8)]),  # fewer than 10 runs per block: one block
    ],
)
def test_compare_graphs_runs_blocks_of_one_graph_in_turn(iters, expected):
    calls: list[str] = []
    feed = {"pose": np.zeros((1, 10, 3), np.float32), "lanes": np.zeros((1, 4, 10, 2), np.float32)}
    out = bench.compare_graphs(_Recorder("new", calls), _Recorder("old", calls), feed, iters=iters)
    assert _runs(calls) == expected
    assert out["agents"] == 10 and out["current_p50_ms"] > 0 and out["previous_p50_ms"] > 0
    assert out["ratio"] == out["current_p50_ms"] / out["previous_p50_ms"]


def test_compare_graphs_uses_at_most_ten_blocks():
    calls: list[str] = []
    bench.compare_graphs(_Recorder("new", calls), _Recorder("old", calls), {"pose": np.zeros((1, 3, 3))}, 1000)
    assert calls.count("new") == calls.count("old") == 1000 + bench.COMPARE_BLOCKS
    assert len(_runs(calls)) == bench.COMPARE_BLOCKS + 1  # blocks of one graph meet in pairs after the first


def test_a_missing_previous_baseline_is_refused_before_any_work(tmp_path):
    import argparse

    parser = argparse.ArgumentParser()
    bench.register(parser.add_subparsers())
    args = parser.parse_args(["bench", "--previous-baseline", str(tmp_path / "nope.onnx"), "--data-root", "/none"])
    with pytest.raises(SystemExit, match="--previous-baseline .*nope.onnx: no such file"):
        args.func(args)
