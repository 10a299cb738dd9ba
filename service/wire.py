"""The hot per-agent fields as raw bytes: read and written with numpy instead of one Python float at a time.

A packed repeated scalar field (`repeated float modes_xy = 7`) has the same wire encoding as a `bytes` field of
the same number. The *view* messages here are built at import from the real descriptors
(`protos/srefiner/v1/refiner.proto`; no field number restated): the same fields, with every repeated scalar
field declared `bytes` (each must be packed, checked at import). Re-parsing a message's canonical
serialization (one packed record per repeated field, as protobuf writes it) with its view hands over each
payload as one `bytes` object, which `np.frombuffer` reads at C speed.

Reading: `scene_columns` returns every agent of a parsed `Scene` as columns (scalars (A,), each repeated field
as per-agent counts plus one flat array of all agents' values) and the lanes' serialized bytes (the lane
cache's key). Writing: `scene_result_agents` encodes the `agents` of a `SceneResult` from arrays, for
`SceneResult.MergeFromString`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.descriptor import Descriptor
from google.protobuf.descriptor import FieldDescriptor as F

from service._proto import refiner_pb2 as pb

FLOAT_LISTS = ("history_xy", "modes_xy", "mode_probs")  # repeated float fields of Agent
BOOL_LISTS = ("history_valid",)  # repeated bool
VIEW_PACKAGE = "srefiner.wireview"
_F32LE = np.dtype("<f4")


NOT_SCALAR = (F.TYPE_MESSAGE, F.TYPE_STRING, F.TYPE_BYTES, F.TYPE_GROUP)


def _view(desc: Descriptor, name: str) -> descriptor_pb2.DescriptorProto:
    """`desc` with its repeated scalar fields declared `bytes` (same numbers; presence and oneofs kept)."""
    scalar_lists = {f.name for f in desc.fields if f.is_repeated and f.type not in NOT_SCALAR}
    unpacked = sorted(n for n in scalar_lists if not desc.fields_by_name[n].is_packed)
    if unpacked:  # serialised one record per element: a bytes field would keep only the last
        raise TypeError(f"{desc.full_name}: repeated fields {unpacked} are not packed")
    proto = descriptor_pb2.DescriptorProto()
    desc.CopyToProto(proto)
    proto.name = name
    for f in proto.field:
        if f.name in scalar_lists:
            f.label, f.type = F.LABEL_OPTIONAL, F.TYPE_BYTES
    return proto


def _list_of(parent: descriptor_pb2.DescriptorProto, field: str, number: int, element: str | None) -> None:
    """Add `repeated <element view> field = number` (or `repeated bytes` when element is None)."""
    kind = {"type": F.TYPE_MESSAGE, "type_name": f".{VIEW_PACKAGE}.{element}"} if element else {"type": F.TYPE_BYTES}
    parent.field.add(name=field, number=number, label=F.LABEL_REPEATED, **kind)


def _view_classes() -> dict[str, Any]:
    """The view message classes by name, in a private descriptor pool."""
    file = descriptor_pb2.FileDescriptorProto(name="srefiner/wireview.proto", package=VIEW_PACKAGE, syntax="proto3")
    file.message_type.extend([_view(pb.Agent.DESCRIPTOR, "AgentView"), _view(pb.AgentResult.DESCRIPTOR, "ResultView")])
    scene = file.message_type.add(name="SceneView")  # only what the codec reads: other fields stay unknown
    _list_of(scene, "agents", pb.Scene.DESCRIPTOR.fields_by_name["agents"].number, "AgentView")
    _list_of(scene, "lanes", pb.Scene.DESCRIPTOR.fields_by_name["lanes"].number, None)
    result = file.message_type.add(name="SceneResultView")
    _list_of(result, "agents", pb.SceneResult.DESCRIPTOR.fields_by_name["agents"].number, "ResultView")
    pool = descriptor_pool.DescriptorPool()  # private: the default pool (and reflection) never sees the views
    pool.Add(file)
    names = ("AgentView", "ResultView", "SceneView", "SceneResultView")
    return {n: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{VIEW_PACKAGE}.{n}")) for n in names}


VIEWS = _view_classes()
SceneView, SceneResultView, ResultView = VIEWS["SceneView"], VIEWS["SceneResultView"], VIEWS["ResultView"]


@dataclass(frozen=True)
class Repeated:
    """One repeated field of every agent: counts (A,) int64; values (sum counts,) concatenated in agent order."""

    counts: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class SceneColumns:
    """Every agent of one scene, in request order (A agents), and the scene's lanes.

    ids (A,) int64; pose (A, 3) float32 (x, y, heading; proto3 default 0); length, width (A,) float32 with
    has_length, has_width (A,) bool (explicit presence); lists: name -> Repeated (float32 values, bool for
    history_valid); lanes: each `Lane`'s serialized bytes, in request order.
    """

    ids: np.ndarray
    pose: np.ndarray
    length: np.ndarray
    width: np.ndarray
    has_length: np.ndarray
    has_width: np.ndarray
    lists: dict[str, Repeated]
    lanes: list[bytes]

    @property
    def count(self) -> int:
        return int(self.ids.shape[0])


def _repeated(name: str, payloads: tuple[bytes, ...]) -> Repeated:
    """One repeated field from its per-agent packed payloads (a serializer writes all the elements of a packed
    field as one record: https://protobuf.dev/programming-guides/encoding/#packed)."""
    joined = b"".join(payloads)
    nbytes = np.fromiter(map(len, payloads), np.int64, count=len(payloads))
    if name in BOOL_LISTS:
        raw = np.frombuffer(joined, np.uint8)
        if raw.size and raw.max() > 1:  # bools serialize as one byte, 0 or 1
            raise ValueError(f"{name}: non-canonical bool encoding")
        return Repeated(nbytes, raw != 0)
    if len(joined) % 4:
        raise ValueError(f"{name}: packed float payload of {len(joined)} bytes")
    return Repeated(nbytes // 4, np.frombuffer(joined, _F32LE).astype(np.float32))  # a writeable native copy


_LISTS = FLOAT_LISTS + BOOL_LISTS


def scene_columns(scene: pb.Scene) -> SceneColumns:
    """Columns of every agent of a parsed `Scene` (see the module docstring)."""
    view = SceneView.FromString(scene.SerializeToString())
    rows = [
        (a.id, a.x, a.y, a.heading, a.length, a.width, a.HasField("length"), a.HasField("width"))
        + tuple(getattr(a, name) for name in _LISTS)
        for a in view.agents
    ]
    n = len(rows)
    cols = list(zip(*rows, strict=True)) if rows else [()] * (8 + len(_LISTS))
    floats = np.array(cols[1:6], np.float32).reshape(5, n)  # float32 fields: exact
    return SceneColumns(
        ids=np.array(cols[0], np.int64).reshape(n),
        pose=np.ascontiguousarray(floats[:3].T),
        length=floats[3],
        width=floats[4],
        has_length=np.array(cols[6], bool).reshape(n),
        has_width=np.array(cols[7], bool).reshape(n),
        lists={name: _repeated(name, cols[8 + k]) for k, name in enumerate(_LISTS)},
        lanes=list(view.lanes),
    )


def _rows(x: np.ndarray, n: int) -> np.ndarray:
    return np.ascontiguousarray(x, _F32LE).reshape(n, int(np.prod(x.shape[1:])))


def scene_result_agents(ids: np.ndarray, refined: np.ndarray, baseline: np.ndarray | None = None) -> bytes:
    """Serialized `SceneResult.agents`: one AgentResult per agent; ids (A,), refined/baseline (A, ...) floats."""
    n = len(ids)
    ref = _rows(refined, n)
    base = None if baseline is None else _rows(baseline, n)
    agents = [
        ResultView(id=agent_id, refined_xy=ref[i].tobytes(), baseline_xy=b"" if base is None else base[i].tobytes())
        for i, agent_id in enumerate(ids.tolist())
    ]
    out: bytes = SceneResultView(agents=agents).SerializeToString()
    return out
