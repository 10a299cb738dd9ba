"""model.onnx_reshape: self-shaped reshapes get constant targets with the same result on every input shape, and
every other reshape is left alone; the exported refiner keeps none of the pattern."""

from __future__ import annotations

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from onnx import TensorProto, helper, numpy_helper

from model.onnx_reshape import fold_self_shaped_reshapes

SHAPES = [(2, 3, 4, 6), (1, 1, 1, 2), (3, 7, 2, 6), (5, 1, 9, 4)]  # every size even: the "2" targets fit


def _model(
    pieces: list[onnx.NodeProto], concat_inputs: list[str], allowzero: int = 0, out_rank: int = 1
) -> onnx.ModelProto:
    """y = Reshape(x, Concat(concat_inputs)) after `pieces`; x (a, b, c, d) with every dim dynamic."""
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, ["a", "b", "c", "d"])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [f"y{i}" for i in range(out_rank)])
    nodes = [
        *pieces,
        helper.make_node("Concat", concat_inputs, ["target"], axis=0),
        helper.make_node("Reshape", ["x", "target"], ["y"], allowzero=allowzero),
    ]
    consts = {"one": np.float32([1.0]), "m1": np.int64([-1]), "k0": np.int64([0]), "k1": np.int64([1])}
    consts |= {"k2": np.int64([2]), "km2": np.int64([-2]), "kmax": np.int64([2**63 - 1]), "k6": np.int64([6])}
    inits = [numpy_helper.from_array(v, k) for k, v in consts.items()]
    graph = helper.make_graph(nodes, "g", [x], [y], initializer=inits)
    opsets = [helper.make_opsetid("", 17), helper.make_opsetid("com.example", 1)]  # the second for a foreign Shape
    return helper.make_model(graph, opset_imports=opsets)


def _run(model: onnx.ModelProto, x: np.ndarray) -> np.ndarray:
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    out: np.ndarray = sess.run(None, {"x": x})[0]
    return out


def _constant(name: str, values: list[int]) -> onnx.NodeProto:
    return helper.make_node("Constant", [], [name], value=numpy_helper.from_array(np.int64(values)))


def _shape_of(source: str, start: str, end: str, name: str) -> list[onnx.NodeProto]:
    return [
        helper.make_node("Shape", [source], [f"{name}_shape"]),
        helper.make_node("Slice", [f"{name}_shape", start, end, "k0"], [name]),
    ]


FOLDED = {
    "flatten last two": (_shape_of("x", "k0", "km2", "p"), ["p", "m1"], [0, 0, -1]),
    "leading dim, then constants": (_shape_of("x", "k0", "k1", "p"), ["p", "m1", "k2"], [0, -1, 2]),
    "two spans in place": (
        _shape_of("x", "k0", "k1", "p") + _shape_of("x", "k1", "k2", "q"),
        ["p", "q", "m1"],
        [0, 0, -1],
    ),
    "the whole shape": ([helper.make_node("Shape", ["x"], ["p"])], ["p"], [0, 0, 0, 0]),
    "Shape's own bounds, a Constant node": (
        [helper.make_node("Shape", ["x"], ["p"], end=2), _constant("c", [-1])],
        ["p", "c"],
        [0, 0, -1],
    ),
}
KEPT = {
    "dims after their place": (_shape_of("x", "k2", "kmax", "p"), ["m1", "p"]),
    "another tensor's shape": (
        [helper.make_node("Add", ["x", "one"], ["z"]), *_shape_of("z", "k0", "km2", "p")],
        ["p", "m1"],
    ),
    "a dim before its place": (_shape_of("x", "k1", "k2", "p"), ["p", "m1"]),
    "Shape's own start off its place": ([helper.make_node("Shape", ["x"], ["p"], start=1, end=2)], ["p", "m1"]),
    "a step computed at run time": (
        [
            helper.make_node("Shape", ["x"], ["s"]),
            helper.make_node("Add", ["k1", "k1"], ["two"]),
            helper.make_node("Slice", ["s", "k0", "kmax", "k0", "two"], ["p"]),
        ],
        ["p", "m1"],
    ),
    "a bare Shape of another domain": ([helper.make_node("Shape", ["x"], ["p"], domain="com.example")], ["p"]),
    "a Shape of another domain": (
        [
            helper.make_node("Shape", ["x"], ["s"], domain="com.example"),
            helper.make_node("Slice", ["s", "k0", "k2"], ["p"]),
        ],
        ["p", "m1"],
    ),
}


@pytest.mark.parametrize("case", sorted(FOLDED))
def test_self_shaped_reshapes_get_constant_targets_and_the_same_results(case):
    pieces, inputs, want = FOLDED[case]
    model = _model(pieces, inputs, out_rank=len(want))
    rng = np.random.default_rng(0)
    before = {s: _run(model, rng.normal(size=s).astype(np.float32)) for s in SHAPES}
    assert fold_self_shaped_reshapes(model) == 1
    onnx.checker.check_model(model, full_check=True)
    ops = sorted(n.op_type for n in model.graph.node)
    assert ops == ["Reshape"], ops  # the shape kernels are gone
    target = next(numpy_helper.to_array(i) for i in model.graph.initializer if i.name.endswith("__target"))
    assert target.tolist() == want
    rng = np.random.default_rng(0)
    for s in SHAPES:
        after = _run(model, rng.normal(size=s).astype(np.float32))
        assert after.shape == before[s].shape
        np.testing.assert_array_equal(after, before[s])


@pytest.mark.parametrize("case", sorted(KEPT))
def test_other_reshapes_are_left_as_they_are(case):
    pieces, inputs = KEPT[case]
    model = _model(pieces, inputs)
    ops = [n.op_type for n in model.graph.node]
    assert fold_self_shaped_reshapes(model) == 0
    assert [n.op_type for n in model.graph.node] == ops


def test_a_bound_the_caller_may_feed_is_not_taken_for_a_constant():
    """An initializer that is also a graph input is only a default: not folded, and kept."""
    model = _model(_shape_of("x", "k0", "k2", "p"), ["p", "m1"], out_rank=3)
    model.graph.input.append(helper.make_tensor_value_info("k2", TensorProto.INT64, [1]))
    assert fold_self_shaped_reshapes(model) == 0
    assert "k2" in {i.name for i in model.graph.initializer}


def test_ranks_come_from_the_inputs_not_from_stale_annotations():
    """x2 = Unsqueeze(x) is rank 5; an annotation saying rank 4 must not make `-2` mean the wrong dimension."""
    model = _model(
        [
            helper.make_node("Unsqueeze", ["x", "k0"], ["x2"]),
            helper.make_node("Shape", ["x2"], ["s"]),
            helper.make_node("Slice", ["s", "k0", "km2"], ["p"]),
        ],
        ["p", "m1"],
        out_rank=4,
    )
    model.graph.node[-1].input[0] = "x2"
    model.graph.value_info.append(helper.make_tensor_value_info("x2", TensorProto.FLOAT, ["a", "b", "c", "d"]))
    x = np.random.default_rng(0).normal(size=SHAPES[0]).astype(np.float32)
    before = _run(model, x)
    assert fold_self_shaped_reshapes(model) == 1
    assert _run(model, x).shape == before.shape == (1, 2, 3, 24)


def test_allowzero_reshapes_are_left_as_they_are():
    pieces, inputs, _ = FOLDED["flatten last two"]
    model = _model(pieces, inputs, allowzero=1)
    assert fold_self_shaped_reshapes(model) == 0


@pytest.mark.parametrize("name", ["refiner", "baseline"])
def test_the_shipped_models_keep_no_self_shaped_reshape(name):
    from helpers import ARTIFACTS

    model = onnx.load(str(ARTIFACTS / f"{name}.onnx"))
    assert fold_self_shaped_reshapes(model) == 0
