"""The decoded-lane cache: a hit returns exactly what decoding returns, keys follow the bytes, invalid lanes are
never stored, LRU eviction, and a served request that repeats its map region hits."""

from __future__ import annotations

import numpy as np
import pytest
from svc_helpers import metric

from model import io_spec
from service import codec, wire
from service._proto import refiner_pb2 as pb
from service.client import scene_to_proto
from service.lane_cache import LaneCache, lanes_key

K, T = io_spec.NUM_MODES, io_spec.FUT_STEPS


def _proto(scene, scene_id: str = "s") -> pb.Scene:
    modes = np.repeat(scene.pose[:, None, None, :2], K, 1).repeat(T, 2).astype(np.float32)
    return scene_to_proto(
        scene_id, scene.track_ids, scene.pose, modes, scene.hist_xy, scene.hist_mask, scene.lanes, scene.lane_attr
    )


def _key(scene: pb.Scene) -> bytes:
    return lanes_key(wire.scene_columns(scene).lanes)


def _hits() -> tuple[float, float]:
    return metric("srefiner_lane_cache_lookups_total", result="hit"), metric(
        "srefiner_lane_cache_lookups_total", result="miss"
    )


def test_a_hit_returns_the_arrays_that_decoding_returns(real_scenes):
    cache = LaneCache(8)
    for s in real_scenes[:3]:
        p = _proto(s)
        plain = codec.decode_scene(p, 0, True, False)
        h0, m0 = _hits()
        first = codec.decode_scene(p, 0, True, False, cache)
        second = codec.decode_scene(pb.Scene.FromString(p.SerializeToString()), 0, True, False, cache)
        assert _hits() == (h0 + 1, m0 + 1)
        for got in (first, second):
            np.testing.assert_array_equal(got.lanes, plain.lanes)
            np.testing.assert_array_equal(got.lane_attr, plain.lane_attr)
        assert second.lanes is first.lanes and not second.lanes.flags.writeable  # shared, read-only
    assert len(cache) == 3


def test_the_key_follows_the_bytes_of_every_lane(real_scenes):
    p = _proto(real_scenes[0])
    q = pb.Scene.FromString(p.SerializeToString())
    assert _key(q) == _key(p)
    q.lanes[3].width = q.lanes[3].width + 0.5
    assert _key(q) != _key(p)
    r = pb.Scene.FromString(p.SerializeToString())
    r.lanes[0].points_xy[0] += 1e-3
    assert _key(r) != _key(p)
    s = pb.Scene.FromString(p.SerializeToString())
    s.lanes[0].CopyFrom(p.lanes[1])
    s.lanes[1].CopyFrom(p.lanes[0])  # the same lanes in another order: other pieces order, other key
    assert _key(s) != _key(p)
    cache = LaneCache(8)
    a = codec.decode_scene(p, 0, True, False, cache)
    b = codec.decode_scene(q, 0, True, False, cache)
    np.testing.assert_array_equal(b.lane_attr, codec.decode_scene(q, 0, True, False).lane_attr)
    assert not np.array_equal(a.lane_attr, b.lane_attr)


def test_invalid_lanes_are_never_stored(real_scenes):
    p = _proto(real_scenes[0])
    p.lanes[2].points_xy[1] = float("nan")
    cache = LaneCache(8)
    for _ in range(2):
        with pytest.raises(codec.Invalid, match=r"scenes\[0\]\.lanes\[2\]\.points_xy"):
            codec.decode_scene(p, 0, True, False, cache)
    assert len(cache) == 0


def test_least_recently_used_entries_are_evicted_and_zero_capacity_keeps_nothing(real_scenes):
    protos = [_proto(s, str(i)) for i, s in enumerate(real_scenes[:3])]
    keys = [_key(p) for p in protos]
    cache = LaneCache(2)
    for p in protos[:2]:
        codec.decode_scene(p, 0, True, False, cache)
    assert cache.get(keys[0]) is not None  # 0 is now the most recent
    codec.decode_scene(protos[2], 0, True, False, cache)
    assert cache.get(keys[1]) is None and cache.get(keys[0]) is not None and cache.get(keys[2]) is not None
    off = LaneCache(0)
    codec.decode_scene(protos[0], 0, True, False, off)
    assert len(off) == 0
    with pytest.raises(ValueError, match=">= 0"):
        LaneCache(-1)


def test_a_served_request_that_repeats_its_lanes_hits_and_answers_the_same(server, real_scenes):
    req = pb.RefineRequest(scenes=[_proto(real_scenes[0], "a"), _proto(real_scenes[1], "b")])
    first = server.stub.Refine(req, timeout=10)
    h0, m0 = _hits()
    again = server.stub.Refine(req, timeout=10)
    assert _hits() == (h0 + 2, m0)
    assert again.SerializeToString() == first.SerializeToString()
