"""`srefiner bench` helpers: the graph comparison runs each graph in blocks, the graphs taking turns."""

from __future__ import annotations

import numpy as np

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


def test_compare_graphs_runs_blocks_of_one_graph_in_turn():
    calls: list[str] = []
    feed = {"pose": np.zeros((1, 10, 3), np.float32), "lanes": np.zeros((1, 4, 10, 2), np.float32)}
    out = bench.compare_graphs(_Recorder("new", calls), _Recorder("old", calls), feed, iters=40)
    timed = calls[6:]  # after three warm-up runs of each
    per_block = 40 // bench.COMPARE_BLOCKS
    assert calls[:6] == ["new"] * 3 + ["old"] * 3
    assert timed == (["new"] * per_block + ["old"] * per_block) * bench.COMPARE_BLOCKS
    assert out["agents"] == 10 and out["current_p50_ms"] > 0 and out["previous_p50_ms"] > 0
    assert out["ratio"] == out["current_p50_ms"] / out["previous_p50_ms"]
