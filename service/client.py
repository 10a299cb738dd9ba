"""Small client library: numpy scenes -> protos, a blocking client, and result decoding (torch-free)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import grpc
import numpy as np

from model import io_spec
from service._proto import refiner_pb2 as pb
from service._proto import refiner_pb2_grpc as pb_grpc

K, T = io_spec.NUM_MODES, io_spec.FUT_STEPS
DEFAULT_MAX_MESSAGE_BYTES = io_spec.MAX_MESSAGE_BYTES


def scene_to_proto(
    scene_id: str,
    ids: np.ndarray,
    pose: np.ndarray,
    modes: np.ndarray | None = None,
    hist_xy: np.ndarray | None = None,
    hist_mask: np.ndarray | None = None,
    lanes: np.ndarray | None = None,
    lane_attr: np.ndarray | None = None,
    size: np.ndarray | None = None,
) -> pb.Scene:
    """Build a Scene from scene-frame numpy arrays.

    Args: ids (A,); pose (A, 3) x, y, heading; modes (A, K, T, 2); hist_xy (A, H, 2); hist_mask (A, H);
        lanes (L, N, 2) polylines; lane_attr (L, C) in io_spec.LANE_ATTRS order; size (A, 2) length, width.
    """
    n = len(ids)
    cols: dict[str, list[Any]] = {"id": [int(i) for i in ids]}
    cols["x"], cols["y"], cols["heading"] = (pose[:, j].tolist() for j in range(3))
    if modes is not None:
        cols["modes_xy"] = np.asarray(modes, np.float32).reshape(n, -1).tolist()
    if hist_xy is not None:
        cols["history_xy"] = np.asarray(hist_xy, np.float32).reshape(n, -1).tolist()
    if hist_mask is not None:
        cols["history_valid"] = np.asarray(hist_mask, bool).tolist()
    if size is not None:
        cols["length"], cols["width"] = size[:, 0].tolist(), size[:, 1].tolist()
    agents = [pb.Agent(**{k: v[i] for k, v in cols.items()}) for i in range(n)]
    return pb.Scene(scene_id=scene_id, agents=agents, lanes=_lanes(lanes, lane_attr))


def _lanes(lanes: np.ndarray | None, attr: np.ndarray | None) -> list[pb.Lane]:
    if lanes is None or len(lanes) == 0:
        return []
    flat = np.asarray(lanes, np.float32).reshape(len(lanes), -1).tolist()
    if attr is None:
        return [pb.Lane(points_xy=p) for p in flat]
    sub = pb.LANE_SUBTYPE_ROAD + np.argmax(attr[:, io_spec.LANE_SUBTYPES], axis=1)  # road, highway, other
    return [
        pb.Lane(
            points_xy=p,
            width=float(a[io_spec.LANE_WIDTH]),
            one_way=bool(a[io_spec.LANE_ONE_WAY] > 0.5),
            intersection=bool(a[io_spec.LANE_INTERSECTION] > 0.5),
            subtype=pb.LaneSubtype.ValueType(int(s)),
        )
        for p, a, s in zip(flat, attr, sub, strict=True)
    ]


def result_arrays(res: pb.SceneResult) -> dict[str, np.ndarray]:
    """ids (A,), refined (A, K, T, 2), baseline (A, K, T, 2) when present, mode_probs (K,) when present."""
    n = len(res.agents)
    out: dict[str, np.ndarray] = {
        "ids": np.array([a.id for a in res.agents], np.int64),
        "refined": np.array([a.refined_xy for a in res.agents], np.float32).reshape(n, K, T, 2),
    }
    if n and len(res.agents[0].baseline_xy):
        out["baseline"] = np.array([a.baseline_xy for a in res.agents], np.float32).reshape(n, K, T, 2)
    if len(res.mode_probs):
        out["mode_probs"] = np.array(res.mode_probs, np.float32)
    return out


# Client-side load balancing and health checking: round_robin over every address the target resolves to, and
# per backend a watch of grpc.health.v1 readiness ("" service), so a draining or unready replica gets no new
# calls (they go to the others) instead of racing its shutdown. A call that still meets UNAVAILABLE (a
# replica that stopped between the watch and the call, or no replica ready yet) is retried by the channel:
# Refine, Predict and GetModelInfo are pure functions of their request, so a retry is safe.
SERVICE_CONFIG = json.dumps(
    {
        "loadBalancingConfig": [{"round_robin": {}}],
        "healthCheckConfig": {"serviceName": ""},
        "methodConfig": [
            {
                "name": [{"service": "srefiner.v1.RefinerService"}],
                "retryPolicy": {
                    "maxAttempts": 4,
                    "initialBackoff": "0.05s",
                    "maxBackoff": "0.5s",
                    "backoffMultiplier": 2,
                    "retryableStatusCodes": ["UNAVAILABLE"],
                },
            }
        ],
    }
)


def channel_options(
    max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES, balanced: bool = False
) -> list[tuple[str, Any]]:
    """Message size limits; with `balanced`, SERVICE_CONFIG (round_robin + client-side health checking)."""
    opts: list[tuple[str, Any]] = [
        ("grpc.max_receive_message_length", max_message_bytes),
        ("grpc.max_send_message_length", max_message_bytes),
    ]
    if balanced:
        opts.append(("grpc.service_config", SERVICE_CONFIG))
    return opts


def _read(path: str | None) -> bytes | None:
    return Path(path).read_bytes() if path else None


def credentials(ca: str | None, cert: str | None = None, key: str | None = None) -> grpc.ChannelCredentials:
    creds: grpc.ChannelCredentials = grpc.ssl_channel_credentials(_read(ca), _read(key), _read(cert))
    return creds


CODE_NAMES = {c.value[0]: c.name for c in grpc.StatusCode}  # status code number -> name


def read_token(path: str | Path | None) -> str | None:
    """The bearer token held by a file (surrounding whitespace dropped); None without a file."""
    return Path(path).read_text().strip() if path else None


def token_metadata(token: str | None) -> tuple[tuple[str, str], ...]:
    """Call metadata carrying a bearer token (empty without one)."""
    return (("authorization", f"Bearer {token}"),) if token else ()


class RefinerClient:
    """Blocking client; every call carries a deadline (`timeout_s`) and, if given, a bearer token. By default
    the channel balances over all resolved addresses and skips backends whose readiness is NOT_SERVING
    (`SERVICE_CONFIG`); `balanced=False` gives a plain single-connection channel."""

    def __init__(
        self,
        target: str,
        timeout_s: float = 5.0,
        creds: grpc.ChannelCredentials | None = None,
        max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES,
        token: str | None = None,
        balanced: bool = True,
    ) -> None:
        opts = channel_options(max_message_bytes, balanced)
        self.channel = grpc.secure_channel(target, creds, opts) if creds else grpc.insecure_channel(target, opts)
        self.stub = pb_grpc.RefinerServiceStub(self.channel)  # type: ignore[no-untyped-call]
        self.timeout_s = timeout_s
        self.metadata = token_metadata(token)

    def refine(self, scenes: Sequence[pb.Scene]) -> pb.RefineResponse:
        req = pb.RefineRequest(scenes=scenes)
        res: pb.RefineResponse = self.stub.Refine(req, timeout=self.timeout_s, metadata=self.metadata)
        return res

    def predict(self, scenes: Sequence[pb.Scene]) -> pb.PredictResponse:
        req = pb.PredictRequest(scenes=scenes)
        res: pb.PredictResponse = self.stub.Predict(req, timeout=self.timeout_s, metadata=self.metadata)
        return res

    def model_info(self) -> pb.GetModelInfoResponse:
        req = pb.GetModelInfoRequest()
        res: pb.GetModelInfoResponse = self.stub.GetModelInfo(req, timeout=self.timeout_s, metadata=self.metadata)
        return res

    def close(self) -> None:
        self.channel.close()

    def __enter__(self) -> RefinerClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
