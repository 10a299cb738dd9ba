"""service.wire against the protobuf message API: the columns are what the parsed message holds, whatever
encoding the client sent (packed or not, a message split over several records, unknown fields, wrong wire
types); the views mirror the real descriptors; the result bytes parse to the message the API would build."""

from __future__ import annotations

import numpy as np
import pytest
from google.protobuf.descriptor import FieldDescriptor as F
from hypothesis import given, settings
from hypothesis import strategies as st

from model import io_spec
from service import wire
from service._proto import refiner_pb2 as pb

K, T = io_spec.NUM_MODES, io_spec.FUT_STEPS
FLOAT = st.floats(width=32, allow_nan=False)
INT64 = st.integers(-(2**63), 2**63 - 1)


def _reference(scene: pb.Scene) -> dict[str, np.ndarray | list[bytes]]:
    """The columns, read one field at a time through the message API."""
    agents = scene.agents
    ref: dict[str, np.ndarray | list[bytes]] = {
        "ids": np.array([a.id for a in agents], np.int64),
        "pose": np.array([(a.x, a.y, a.heading) for a in agents], np.float32).reshape(-1, 3),
        "has_length": np.array([a.HasField("length") for a in agents], bool),
        "has_width": np.array([a.HasField("width") for a in agents], bool),
        "length": np.array([a.length for a in agents], np.float32),
        "width": np.array([a.width for a in agents], np.float32),
        "lanes": [ln.SerializeToString() for ln in scene.lanes],
    }
    for name in wire.FLOAT_LISTS + wire.BOOL_LISTS:
        values = [v for a in agents for v in getattr(a, name)]
        ref[name + ".counts"] = np.array([len(getattr(a, name)) for a in agents], np.int64)
        ref[name + ".values"] = np.array(values, bool if name in wire.BOOL_LISTS else np.float32)
    return ref


def _assert_columns_match(raw: bytes) -> None:
    scene = pb.Scene.FromString(raw)  # what the server's deserializer hands the codec
    cols, ref = wire.scene_columns(scene), _reference(scene)
    for name in ("ids", "pose", "has_length", "has_width", "length", "width"):
        np.testing.assert_array_equal(getattr(cols, name), ref[name], err_msg=name)
    assert cols.lanes == ref["lanes"]
    for name in wire.FLOAT_LISTS + wire.BOOL_LISTS:
        np.testing.assert_array_equal(cols.lists[name].counts, ref[name + ".counts"], err_msg=name)
        np.testing.assert_array_equal(cols.lists[name].values, ref[name + ".values"], err_msg=name)
    assert cols.count == len(ref["ids"])


@st.composite
def agents(draw: st.DrawFn) -> pb.Agent:
    a = pb.Agent(id=draw(INT64), x=draw(FLOAT), y=draw(FLOAT), heading=draw(FLOAT))
    for name in wire.FLOAT_LISTS:
        getattr(a, name).extend(draw(st.lists(FLOAT, max_size=40)))
    a.history_valid.extend(draw(st.lists(st.booleans(), max_size=12)))
    for name in ("length", "width"):
        if draw(st.booleans()):
            setattr(a, name, draw(FLOAT))
    return a


@st.composite
def scenes(draw: st.DrawFn) -> pb.Scene:
    sc = pb.Scene(scene_id=draw(st.text(max_size=5)), agents=draw(st.lists(agents(), max_size=5)))
    for _ in range(draw(st.integers(0, 3))):
        sc.lanes.add(points_xy=draw(st.lists(FLOAT, max_size=6)), one_way=draw(st.booleans()))
    sc.mode_probs.extend(draw(st.lists(FLOAT, max_size=3)))
    return sc


VARINT, FIXED64, LEN, START_GROUP, END_GROUP, FIXED32 = range(6)  # protobuf wire types


def _uvarint(v: int) -> bytes:
    v &= 2**64 - 1
    out = bytearray()
    while v >= 0x80:
        out.append(v & 0x7F | 0x80)
        v >>= 7
    return bytes(out + bytes([v]))


def _tag(field: int, wire_type: int) -> bytes:
    return _uvarint(field << 3 | wire_type)


def _record(field: int, payload: bytes) -> bytes:
    return _tag(field, LEN) + _uvarint(len(payload)) + payload


@settings(max_examples=200, deadline=None)
@given(scenes())
def test_columns_of_canonical_bytes_are_the_messages_fields(scene):
    _assert_columns_match(scene.SerializeToString())


@settings(max_examples=100, deadline=None)
@given(agents(), agents(), st.lists(FLOAT, min_size=1, max_size=5), st.lists(st.integers(0, 300), max_size=4))
def test_non_canonical_bytes_read_as_the_parser_reads_them(first, second, extra, bools):
    """Two records of one agent (merged: scalars last, lists concatenated), unpacked floats and multi-byte bool
    varints, unknown fields of every wire type (a group too), known numbers with the wrong wire type."""
    modes = _AGENT["modes_xy"]
    unpacked = b"".join(_tag(modes, FIXED32) + np.float32(v).tobytes() for v in extra)
    multibyte = _record(_AGENT["history_valid"], b"".join(_uvarint(v) for v in bools))
    unknown = (
        _tag(99, VARINT)
        + _uvarint(2**40)
        + _tag(98, FIXED64)
        + bytes(8)
        + _record(97, b"junk")
        + _tag(96, FIXED32)
        + bytes(4)
        + _tag(95, START_GROUP)
        + _tag(1, VARINT)
        + b"\x05"
        + _tag(95, END_GROUP)
    )
    wrong_type = _tag(_AGENT["x"], VARINT) + b"\x07" + _record(_AGENT["id"], b"\x01\x02")
    agent = first.SerializeToString() + unpacked + multibyte + unknown + wrong_type + second.SerializeToString()
    agents = _SCENE["agents"]
    raw = _record(agents, agent) + _record(_SCENE["lanes"], b"") + _record(agents, first.SerializeToString())
    _assert_columns_match(raw)


_AGENT = {f.name: f.number for f in pb.Agent.DESCRIPTOR.fields}
_SCENE = {f.name: f.number for f in pb.Scene.DESCRIPTOR.fields}


@pytest.mark.parametrize(("real", "view"), [(pb.Agent, "AgentView"), (pb.AgentResult, "ResultView")])
def test_views_mirror_the_real_messages_with_packed_fields_as_bytes(real, view):
    got = {f.name: f for f in wire.VIEWS[view].DESCRIPTOR.fields}
    assert set(got) == {f.name for f in real.DESCRIPTOR.fields}
    for f in real.DESCRIPTOR.fields:
        g = got[f.name]
        assert g.number == f.number and g.has_presence == f.has_presence
        assert f.is_packed == f.is_repeated  # every repeated field of these messages is a packed scalar
        assert (g.type, g.is_repeated) == ((f.TYPE_BYTES, False) if f.is_packed else (f.type, f.is_repeated))


def test_a_message_with_an_unpacked_repeated_field_gets_no_view():
    from google.protobuf import descriptor_pb2, descriptor_pool

    file = descriptor_pb2.FileDescriptorProto(name="t.proto", package="t", syntax="proto3")
    msg = file.message_type.add(name="M")
    field = msg.field.add(name="v", number=1, label=F.LABEL_REPEATED, type=F.TYPE_FLOAT)
    field.options.packed = False
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    with pytest.raises(TypeError, match=r"\['v'\] are not packed"):
        wire._view(pool.FindMessageTypeByName("t.M"), "MView")


@pytest.mark.parametrize(("name", "payload"), [("modes_xy", b"\x00\x00\x80"), ("history_valid", b"\x01\x02")])
def test_a_payload_no_serializer_writes_is_refused_not_misread(name, payload):
    with pytest.raises(ValueError, match=name):
        wire._repeated(name, (payload,))


@settings(max_examples=100, deadline=None)
@given(st.lists(INT64, max_size=6), st.booleans(), st.integers(0, 2**31))
def test_result_bytes_parse_to_what_the_message_api_builds(ids, predict, seed):
    rng = np.random.default_rng(seed)
    n = len(ids)
    refined = rng.normal(0, 50, (n, K, T, 2)).astype(np.float32)
    baseline = rng.normal(0, 50, (n, K, T, 2)).astype(np.float32) if predict else None
    got = pb.SceneResult(scene_id="s")
    got.MergeFromString(wire.scene_result_agents(np.array(ids, np.int64), refined, baseline))
    want = pb.SceneResult(scene_id="s")
    for i, agent_id in enumerate(ids):
        r = want.agents.add(id=agent_id, refined_xy=refined[i].ravel().tolist())
        if baseline is not None:
            r.baseline_xy.extend(baseline[i].ravel().tolist())
    assert got == want
    assert got.SerializeToString() == want.SerializeToString()
