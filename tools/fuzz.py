"""`srefiner fuzz`: malformed Refine/Predict requests against a running server, and what came back.

Every request starts from a small valid scene batch and is broken in one seeded way, either in a field
(NaN/Inf/huge/negative values, wrong packed lengths, duplicate ids, bad lanes, lane bombs, too many scenes,
agents or lanes, bad probabilities) or in its bytes (truncated, bit-flipped, spliced garbage, invalid
UTF-8 in a string). The bytes go over the wire unchanged. The report counts RPC codes and per-scene codes;
UNKNOWN and INTERNAL mean the server failed to classify bad input. At the end a valid request must still
return exactly what it returned before the fuzzing, and health must be SERVING.

    srefiner fuzz --target 127.0.0.1:50051 --requests 10000 --report artifacts/fuzz.json
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import grpc
import numpy as np
from grpc_health.v1 import health_pb2, health_pb2_grpc

from model import io_spec
from service._proto import refiner_pb2 as pb
from service.client import CODE_NAMES, channel_options, scene_to_proto, token_metadata

K, T, H = io_spec.NUM_MODES, io_spec.FUT_STEPS, io_spec.HIST_STEPS
BAD_FLOATS = (float("nan"), float("inf"), float("-inf"), 1e30, -1e30, 2e5, -0.0, 1e-45)
FAILURES = ("UNKNOWN", "INTERNAL")


def valid_scene(rng: np.random.Generator, scene_id: str, agents: int = 4, lanes: int = 3) -> pb.Scene:
    """A plausible scene: agents along +x with fanned modes and history, straight lanes with attributes."""
    pose = np.zeros((agents, 3), np.float32)
    pose[:, :2] = rng.uniform(-20, 20, (agents, 2))
    steps = np.arange(1, T + 1, dtype=np.float32)
    modes = np.zeros((agents, K, T, 2), np.float32)
    modes[..., 0] = pose[:, None, None, 0] + steps
    modes[..., 1] = pose[:, None, None, 1] + np.linspace(-0.05, 0.05, K)[None, :, None] * steps
    back = np.arange(H - 1, -1, -1, dtype=np.float32)[None, :, None] * np.array([1.0, 0.0], np.float32)
    hist = pose[:, None, :2] - back
    pts = np.array([np.stack([np.linspace(-30, 30, 7), np.full(7, 3.5 * j)], -1) for j in range(lanes)])
    attr = np.zeros((lanes, io_spec.LANE_ATTR_DIM), np.float32)
    attr[:, 0], attr[:, 3] = 3.5, 1.0
    size = np.tile(np.array([[4.5, 1.8]], np.float32), (agents, 1))
    return scene_to_proto(scene_id, np.arange(agents), pose, modes, hist, None, pts.astype(np.float32), attr, size)


def _pick(rng: np.random.Generator, n: int) -> int:
    return int(rng.integers(0, max(1, n)))


def _bad_float(rng: np.random.Generator) -> float:
    return BAD_FLOATS[_pick(rng, len(BAD_FLOATS))]


def _m_value(rng: np.random.Generator, sc: pb.Scene) -> None:
    a = sc.agents[_pick(rng, len(sc.agents))]
    name = ("x", "y", "heading", "length", "width")[_pick(rng, 5)]
    setattr(a, name, _bad_float(rng) if rng.random() < 0.8 else -abs(float(rng.normal(2, 1))))


def _m_packed_value(rng: np.random.Generator, sc: pb.Scene) -> None:
    a = sc.agents[_pick(rng, len(sc.agents))]
    arr = a.modes_xy if rng.random() < 0.6 else a.history_xy
    arr[_pick(rng, len(arr))] = _bad_float(rng)


def _m_length(rng: np.random.Generator, sc: pb.Scene) -> None:
    a = sc.agents[_pick(rng, len(sc.agents))]
    name = ("modes_xy", "history_xy", "history_valid", "mode_probs")[_pick(rng, 4)]
    arr = getattr(a, name)
    if rng.random() < 0.5 and len(arr):
        del arr[_pick(rng, len(arr)) :]
    elif name == "history_valid":
        arr.extend([bool(rng.random() < 0.5) for _ in range(1 + _pick(rng, 2 * H))])
    else:
        arr.extend(rng.normal(0, 1, 1 + _pick(rng, 3 * T)).tolist())


def _m_history_present(rng: np.random.Generator, sc: pb.Scene) -> None:
    a = sc.agents[_pick(rng, len(sc.agents))]
    del a.history_valid[:]
    a.history_valid.extend([True] * (H - 1) + [False])


def _m_ids(rng: np.random.Generator, sc: pb.Scene) -> None:
    if len(sc.agents) > 1:
        sc.agents[-1].id = sc.agents[0].id
    else:
        del sc.agents[:]


def _m_lane(rng: np.random.Generator, sc: pb.Scene) -> None:
    kind = _pick(rng, 6)
    lane = sc.lanes[_pick(rng, len(sc.lanes))] if len(sc.lanes) else sc.lanes.add()
    if kind == 0:  # lane bomb: far corners alternating, millions of pieces if resampled
        del lane.points_xy[:]
        lane.points_xy.extend([-9e4, -9e4, 9e4, 9e4] * (1 + _pick(rng, 200)))
    elif kind == 1:
        del lane.points_xy[_pick(rng, 4) :]
    elif kind == 2:
        lane.points_xy[_pick(rng, len(lane.points_xy))] = _bad_float(rng)
    elif kind == 3:
        lane.width = _bad_float(rng) if rng.random() < 0.7 else -1.0
    elif kind == 4:
        lane.subtype = int(rng.integers(-5, 50))  # unknown enum values are read as ROAD
        lane.points_xy.append(1.0)
    else:
        lane.points_xy.extend([0.0, 0.0] * (io_spec.MAX_LANE_POINTS_PER_SCENE + 1))


def _m_probs(rng: np.random.Generator, sc: pb.Scene) -> None:
    target = sc.mode_probs if rng.random() < 0.5 else sc.agents[_pick(rng, len(sc.agents))].mode_probs
    n = K if rng.random() < 0.6 else _pick(rng, 2 * K) + 1
    values = rng.uniform(0, 1, n).tolist()
    values[_pick(rng, n)] = _bad_float(rng) if rng.random() < 0.7 else 1.5
    target.extend(values)


def _m_counts(rng: np.random.Generator, req: pb.RefineRequest) -> None:
    kind = _pick(rng, 4)
    if kind == 0:
        del req.scenes[:]
    elif kind == 1:
        req.scenes.extend([req.scenes[0]] * (io_spec.MAX_SCENES_PER_REQUEST + 1 - len(req.scenes)))
    elif kind == 2:
        sc = req.scenes[0]
        sc.agents.extend([sc.agents[0]] * (io_spec.MAX_AGENTS + 1 - len(sc.agents)))
    else:
        sc = req.scenes[0]
        sc.lanes.extend([sc.lanes[0]] * (io_spec.MAX_LANES + 1 - len(sc.lanes)))


SCENE_MUTATIONS: tuple[Callable[[np.random.Generator, pb.Scene], None], ...] = (
    _m_value,
    _m_packed_value,
    _m_length,
    _m_history_present,
    _m_ids,
    _m_lane,
    _m_probs,
)


def _bytes_mutation(rng: np.random.Generator, data: bytes) -> bytes:
    kind = _pick(rng, 5)
    buf = bytearray(data)
    if kind == 0 and buf:  # truncated
        return bytes(buf[: _pick(rng, len(buf))])
    if kind == 1 and buf:  # bit flips
        for _ in range(1 + _pick(rng, 8)):
            buf[_pick(rng, len(buf))] ^= 1 << _pick(rng, 8)
        return bytes(buf)
    if kind == 2:  # garbage spliced in
        at = _pick(rng, len(buf) + 1)
        return bytes(buf[:at]) + rng.bytes(1 + _pick(rng, 64)) + bytes(buf[at:])
    if kind == 3:  # scene_id with invalid UTF-8 (field 1 of a Scene inside field 1 of the request)
        scene = b"\x0a\x02\xff\xfe"
        return b"\x0a" + bytes([len(scene)]) + scene + bytes(buf)
    return rng.bytes(_pick(rng, 256))  # pure noise (may even parse)


@dataclass(frozen=True)
class Case:
    method: str  # "Refine" or "Predict"
    kind: str  # mutation name
    data: bytes


def cases(seed: int, n: int) -> Iterator[Case]:
    """`n` seeded malformed requests (about a third broken at the byte level)."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        method = "Refine" if rng.random() < 0.8 else "Predict"
        scenes = [valid_scene(rng, f"s{i}.{j}", 1 + _pick(rng, 5)) for j in range(1 + _pick(rng, 3))]
        req = pb.RefineRequest(scenes=scenes)
        r = rng.random()
        if r < 0.33:
            kind, data = "bytes", _bytes_mutation(rng, req.SerializeToString())
        elif r < 0.4:
            _m_counts(rng, req)
            kind, data = "counts", req.SerializeToString()
        else:
            fn = SCENE_MUTATIONS[_pick(rng, len(SCENE_MUTATIONS))]
            for _ in range(1 + _pick(rng, 2)):
                fn(rng, req.scenes[_pick(rng, len(req.scenes))])
            kind, data = fn.__name__[3:], req.SerializeToString()
        yield Case(method, kind, data)  # RefineRequest and PredictRequest share the wire layout


def _raw(channel: grpc.Channel, method: str) -> Callable[..., bytes]:
    return channel.unary_unary(f"/srefiner.v1.RefinerService/{method}")  # bytes in, bytes out


def run_fuzz(
    channel: grpc.Channel, n: int, seed: int = 0, timeout_s: float = 5.0, metadata: tuple = ()
) -> dict[str, object]:
    """Send `n` malformed requests; returns the report (see module docstring)."""
    probe = pb.RefineRequest(scenes=[valid_scene(np.random.default_rng(seed + 1), "probe")]).SerializeToString()
    call = {m: _raw(channel, m) for m in ("Refine", "Predict")}
    before = call["Refine"](probe, timeout=timeout_s, metadata=metadata)
    rpc: Counter[str] = Counter()
    scene: Counter[str] = Counter()
    failures: list[dict[str, object]] = []
    t0 = time.monotonic()
    for i, case in enumerate(cases(seed, n)):
        try:
            out = call[case.method](case.data, timeout=timeout_s, metadata=metadata)
            rpc["OK"] += 1
            for res in pb.RefineResponse.FromString(out).results:
                scene[CODE_NAMES.get(res.status.code, str(res.status.code))] += 1
                if res.status.code == grpc.StatusCode.INTERNAL.value[0]:
                    failures.append({"case": i, "kind": case.kind, "scene": res.status.message})
        except grpc.RpcError as e:
            rpc[e.code().name] += 1
            if e.code().name in FAILURES:
                failures.append({"case": i, "kind": case.kind, "rpc": e.code().name, "details": e.details()})
    elapsed = time.monotonic() - t0
    after = call["Refine"](probe, timeout=timeout_s, metadata=metadata)
    health = health_pb2_grpc.HealthStub(channel).Check(health_pb2.HealthCheckRequest(service=""), timeout=timeout_s)
    return {
        "requests": n,
        "seed": seed,
        "seconds": round(elapsed, 2),
        "rpc_codes": dict(rpc),
        "scene_codes": dict(scene),
        "unknown_or_internal": sum(rpc[c] for c in FAILURES) + scene["INTERNAL"],
        "failures": failures[:20],
        "valid_request_unchanged": after == before,
        "health_serving": health.status == health_pb2.HealthCheckResponse.SERVING,
    }


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fuzz", help="send seeded malformed requests to a running server and report the codes")
    p.add_argument("--target", default="127.0.0.1:50051")
    p.add_argument("--requests", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timeout-s", type=float, default=5.0)
    p.add_argument("--token", help="bearer token when the server requires one")
    p.add_argument("--report", type=Path, help="JSON report path")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    metadata = token_metadata(args.token)
    with grpc.insecure_channel(args.target, channel_options()) as channel:
        report = run_fuzz(channel, args.requests, args.seed, args.timeout_s, metadata)
    text = json.dumps(report, indent=2)
    if args.report:
        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(text + "\n")
    print(text)
    ok = report["unknown_or_internal"] == 0 and report["valid_request_unchanged"] and report["health_serving"]
    return 0 if ok else 1
