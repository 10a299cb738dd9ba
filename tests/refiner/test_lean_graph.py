"""The lean refiner graph (issue 14): same outputs as the graph before the rewrite, no `If` nodes, fewer kernels.

`artifacts/bench/refiner_before_lean.onnx` is the refiner shipped when issue 14 was filed, as exported before the
rewrite, and `artifacts/bench/refiner_before_lean.pt` its checkpoint (kept for these checks and for `srefiner bench
--previous`): today's code must still reproduce that graph from that checkpoint. `artifacts/refiner.onnx` is the
shipped (lean) refiner; its sidecar records any inference-time overrides of its training configuration.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

from model.data.scene import collate
from model.physics import predict_physics
from model.refiner.network import build_from_checkpoint
from model.refiner.train import INPUTS
from tools.bench import session

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
BEFORE = ARTIFACTS / "bench" / "refiner_before_lean.onnx"
BEFORE_CKPT = ARTIFACTS / "bench" / "refiner_before_lean.pt"
SHIPPED = ARTIFACTS / "refiner.onnx"
SHIPPED_CKPT = ARTIFACTS / "refiner.pt"


@pytest.fixture(scope="module")
def padded_batch(real_scenes) -> dict[str, np.ndarray]:
    """Five real scenes in one batch, padded beyond the largest by 3 agents and 5 lanes; physics modes."""
    scenes = real_scenes[:5]
    b = collate(
        scenes, min_agents=max(s.num_agents for s in scenes) + 3, min_lanes=max(s.num_lanes for s in scenes) + 5
    )
    arrays = {**b.as_dict(), "modes": predict_physics(b.hist_xy, b.hist_mask, b.pose)}
    return {k: np.ascontiguousarray(arrays[k]) for k in INPUTS}


def _torch(ckpt: Path, overrides: dict | None, feeds: dict[str, np.ndarray]) -> np.ndarray:
    module, _ = build_from_checkpoint(ckpt, overrides)
    with torch.no_grad():
        return module(*(torch.from_numpy(feeds[k]) for k in INPUTS)).numpy()


def test_torch_refiner_matches_the_graph_before_the_rewrite(padded_batch):
    got = session(BEFORE).run(None, padded_batch)[0]
    ref = _torch(BEFORE_CKPT, None, padded_batch)  # the checkpoint's own (per-iteration) topology
    m = padded_batch["agent_mask"]
    assert np.abs(got[m] - ref[m]).max() <= 1e-4


def test_shipped_graph_matches_torch_with_its_recorded_overrides(padded_batch):
    side = json.loads(SHIPPED.with_suffix(".json").read_text())
    assert side["metadata"]["checkpoint"] == SHIPPED_CKPT.name
    assert side["metadata"]["refiner_config"]["topology"] == "full_static"  # computed once from Y0
    got = session(SHIPPED).run(None, padded_batch)[0]
    ref = _torch(SHIPPED_CKPT, side["metadata"].get("inference_overrides"), padded_batch)
    m = padded_batch["agent_mask"]
    assert np.abs(got[m] - ref[m]).max() <= 1e-4


def _kernels(path: Path, feeds: dict[str, np.ndarray], tmp: Path) -> int:
    tmp.mkdir(parents=True, exist_ok=True)
    sess = session(path, str(tmp / "prof"))
    sess.run(None, feeds)
    events = json.loads(Path(sess.end_profiling()).read_text())
    return sum(1 for e in events if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"))


def test_shipped_graph_has_no_if_nodes_and_about_half_the_kernels(padded_batch, tmp_path):
    ops = Counter(n.op_type for n in onnx.load(str(SHIPPED)).graph.node)
    assert ops["If"] == 0  # `.squeeze()` on a dynamic axis exports as If, which blocks folding
    one = {k: v[:1] for k, v in padded_batch.items()}
    before, after = (_kernels(p, one, tmp_path / p.stem) for p in (BEFORE, SHIPPED))
    assert after <= 0.55 * before, (after, before)
