"""Reshapes whose target shape the exporter computes from the tensor itself, rewritten with constant targets.

`x.flatten(-2)` or `x.reshape(*x.shape[:2], -1, 3)` export as `Reshape(x, Concat(Slice(Shape(x)), [-1, 3]))`:
three or four shape kernels per reshape at run time, on every inference (the dims are dynamic, so no constant
folding removes them). ONNX's Reshape reads a 0 in its target as "copy this dimension of the input" (unless
`allowzero=1`), so when every dimension taken from `Shape(x)` lands at the position it came from, the target is
the constant with 0 there and the other pieces unchanged: the same result for every input shape, without the
shape kernels. Only that exact pattern is rewritten; everything else is left as it is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

INT64_MAX = np.iinfo(np.int64).max
ONNX_DOMAINS = ("", "ai.onnx")


def _constants(graph: Any) -> dict[str, np.ndarray]:
    """Values of the tensors fixed in the graph: initializers that are not also graph inputs (a caller may feed
    those), and Constant nodes' outputs."""
    from onnx import numpy_helper

    fed = {i.name for i in graph.input}
    out = {i.name: numpy_helper.to_array(i) for i in graph.initializer if i.name not in fed}
    for n in graph.node:
        if n.op_type == "Constant" and len(n.attribute) == 1 and n.attribute[0].name == "value":
            out[n.output[0]] = numpy_helper.to_array(n.attribute[0].t)
    return out


def _ranks(proto: Any) -> dict[str, int]:
    """Rank of every tensor that shape inference can tell from the graph's inputs (the ranks are static even
    where the dims are not); the graph's own intermediate annotations, which may be stale, are not read."""
    import onnx

    clean = onnx.ModelProto()
    clean.CopyFrom(proto)
    del clean.graph.value_info[:]
    inferred = onnx.shape_inference.infer_shapes(clean)
    g = inferred.graph
    ranks = {}
    for v in list(g.value_info) + list(g.input) + list(g.output):
        t = v.type.tensor_type
        if t.HasField("shape"):
            ranks[v.name] = len(t.shape.dim)
    return ranks


def _attr(node: Any, name: str, default: int) -> int:
    """An integer attribute of `node`, or `default` when it is not set."""
    for a in node.attribute:
        if a.name == name:
            return int(a.i)
    return default


def _span(
    node: Any, producers: dict[str, Any], consts: dict[str, np.ndarray], x: str, rank: int
) -> tuple[int, int] | None:
    """(start, end) when `node` yields dims [start, end) of `Shape(x)`, else None: a Shape of x (its own start / end
    attributes give the span), or a Slice with constant starts / ends (axis 0, step 1) of a Shape of the whole of
    x. Negative and out-of-range bounds are normalised as ONNX does."""
    if node.domain not in ONNX_DOMAINS:
        return None
    if node.op_type == "Shape":
        if node.input[0] != x:
            return None
        lo, hi = _attr(node, "start", 0), _attr(node, "end", INT64_MAX)
    elif node.op_type == "Slice":
        shape = producers.get(node.input[0])
        if shape is None or shape.op_type != "Shape" or shape.domain not in ONNX_DOMAINS or shape.input[0] != x:
            return None
        if _attr(shape, "start", 0) != 0 or _attr(shape, "end", INT64_MAX) < rank:
            return None
        if any(i and i not in consts for i in node.input[1:]):  # every given start / end / axis / step fixed
            return None
        args = [consts[i].ravel() if i else None for i in node.input[1:]]
        starts, ends = args[0], args[1]
        axes, steps = (args + [None, None])[2:4]
        if starts is None or ends is None or starts.size != 1 or ends.size != 1:
            return None
        if (axes is not None and axes.tolist() != [0]) or (steps is not None and steps.tolist() != [1]):
            return None
        lo, hi = int(starts[0]), int(ends[0])
    else:
        return None
    norm = [min(max(v + rank if v < 0 else v, 0), rank) for v in (lo, hi)]
    return norm[0], max(norm)


def _folded_target(
    reshape: Any, producers: dict[str, Any], consts: dict[str, np.ndarray], ranks: dict[str, int]
) -> np.ndarray | None:
    """The constant target equal to `reshape`'s computed one for every input, or None when not that pattern."""
    x, target = reshape.input[0], producers.get(reshape.input[1])
    if _attr(reshape, "allowzero", 0) or x not in ranks or target is None or target.domain not in ONNX_DOMAINS:
        return None
    pieces = list(target.input) if target.op_type == "Concat" else [reshape.input[1]]
    if target.op_type == "Concat" and _attr(target, "axis", 0) != 0:
        return None
    out: list[int] = []
    for name in pieces:
        if name in consts:
            out.extend(int(v) for v in consts[name].ravel())  # a 0 here already meant "copy": unchanged
            continue
        node = producers.get(name)
        span = None if node is None else _span(node, producers, consts, x, ranks[x])
        if span is None or span[0] != len(out):  # a dim of x must land where it came from
            return None
        out.extend([0] * (span[1] - span[0]))
    return np.array(out, np.int64)


def fold_self_shaped_reshapes(proto: Any) -> int:
    """Rewrite in place every Reshape of the pattern in the module docstring; when any was, drop every node whose
    outputs nothing reads (the shape kernels left unused, and any other dead node). Returns the number of reshapes
    rewritten."""
    from onnx import numpy_helper

    g = proto.graph
    if any(a.type in (a.GRAPH, a.GRAPHS) for n in g.node for a in n.attribute):
        return 0  # subgraphs read tensors of the outer graph: not handled, leave the graph as it is
    producers = {o: n for n in g.node for o in n.output}
    consts, ranks = _constants(g), _ranks(proto)
    taken = {i.name for i in g.initializer} | {i.name for i in g.input} | set(producers)
    done = 0
    for node in g.node:
        if node.op_type != "Reshape" or node.domain not in ONNX_DOMAINS or node.input[1] in consts:
            continue
        folded = _folded_target(node, producers, consts, ranks)
        if folded is None:
            continue
        name = _unused_name(taken, f"{node.output[0]}__target")
        taken.add(name)
        g.initializer.append(numpy_helper.from_array(folded, name))
        node.input[1] = name
        done += 1
    if done:
        _drop_unused(g)
    return done


def _unused_name(taken: set[str], base: str) -> str:
    """`base`, or `base_<k>` for the first k that names no tensor in `taken`."""
    name, k = base, 0
    while name in taken:
        k += 1
        name = f"{base}_{k}"
    return name


def _drop_unused(graph: Any) -> None:
    """Remove nodes none of whose outputs is read (repeatedly), and initializers nothing reads (an initializer
    that is also a graph input stays: it is the input's default)."""
    keep_outputs = {o.name for o in graph.output}
    while True:
        used = keep_outputs | {i for n in graph.node for i in n.input}
        dead = [n for n in graph.node if not any(o in used for o in n.output)]
        if not dead:
            break
        for n in dead:
            graph.node.remove(n)
    used = keep_outputs | {i for n in graph.node for i in n.input} | {i.name for i in graph.input}
    for init in [i for i in graph.initializer if i.name not in used]:
        graph.initializer.remove(init)
