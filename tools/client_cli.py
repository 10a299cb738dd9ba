"""`srefiner refine` / `srefiner predict`: send real INTERACTION scenes to a server, print metrics.

Scenes come from `model.data` (the scene cache, built from --data-root if missing); Refine's input modes come
from the shipped baseline ONNX run locally with onnxruntime. Metrics via `model.metrics.evaluate_joint`.
Needs the [train] extra for reading recordings (pandas, lanelet2); torch is not imported.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from model import paths


def load_scenes(
    data_root: str | None, recording: str | None, count: int, cache_dir: str = str(paths.SCENE_CACHE)
) -> list[Any]:
    """The first `count` scenes of one recording as `model.data.scene.Scene` (scene frame). Without a
    recording: the first validation recording under `data_root`, else the first recording it holds."""
    from model.data import split
    from model.data.dataset import SceneDataset
    from model.data.interaction import default_data_root

    root = Path(data_root) if data_root else default_data_root()
    if recording is None:  # an empty root raises model.data.errors.DataError naming the expected layout
        recording = (split.val_recordings(root) or split.all_recordings(root))[0]
    ds = SceneDataset(Path(cache_dir), [recording], data_root=root)
    return [ds[i] for i in range(min(count, len(ds)))]


def baseline_modes(scenes: list[Any], model_dir: str) -> tuple[list[np.ndarray], np.ndarray]:
    """Run the shipped baseline ONNX on each scene: per-scene modes (A, K, T, 2) and logits (S, K)."""
    from model.data.scene import collate
    from tools.shipped_models import baseline_outputs, load_baseline

    model = load_baseline(Path(model_dir))
    modes, logits = [], []
    for s in scenes:
        m, lg = baseline_outputs(model, collate([s]))
        modes.append(m[0])
        logits.append(lg[0])
    return modes, np.stack(logits)


def to_protos(scenes: list[Any], modes: list[np.ndarray] | None) -> list[Any]:
    from service.client import scene_to_proto

    return [
        scene_to_proto(
            f"{s.recording}#{s.window}",
            s.track_ids,
            s.pose,
            None if modes is None else modes[i],
            s.hist_xy,
            s.hist_mask,
            s.lanes,
            s.lane_attr,
            s.size,
        )
        for i, s in enumerate(scenes)
    ]


def evaluate(scenes: list[Any], preds: list[np.ndarray]) -> dict[str, float]:
    """Joint metrics of per-scene predictions (A, K, T, 2) against the scenes' ground truth."""
    from model.data.scene import pad_stack
    from model.metrics import evaluate_joint, final_heading, final_speed

    a = max(s.num_agents for s in scenes)
    pred = pad_stack(preds, a)  # (B, A, K, T, 2)
    gt = pad_stack([s.fut_xy for s in scenes], a)
    scored = pad_stack([s.scored for s in scenes], a)
    psi = pad_stack([s.fut_psi for s in scenes], a)
    return evaluate_joint(pred, gt, scored, final_heading(psi), final_speed(gt))


def run(args: argparse.Namespace) -> int:
    import grpc

    from service.client import RefinerClient, credentials, read_token, result_arrays

    scenes = load_scenes(args.data_root, args.recording, args.scenes, args.cache_dir)
    creds = credentials(args.tls_ca, args.tls_cert, args.tls_key) if args.tls_ca else None
    token = read_token(args.token_file)
    with RefinerClient(args.target, timeout_s=args.timeout_s, creds=creds, token=token) as client:
        t0 = time.perf_counter()
        if args.command == "refine":
            modes, _ = baseline_modes(scenes, args.model_dir)
            resp = client.refine(to_protos(scenes, modes))
            inputs = {"baseline (local onnx)": modes}
        else:
            resp = client.predict(to_protos(scenes, None))
            inputs = {}
        elapsed = time.perf_counter() - t0
    ok = [i for i, r in enumerate(resp.results) if r.status.code == grpc.StatusCode.OK.value[0]]
    report: dict[str, Any] = {
        "scenes": len(scenes),
        "ok": len(ok),
        "rpc_ms": elapsed * 1e3,
        "errors": {r.scene_id: r.status.message for r in resp.results if r.status.code},
    }
    if ok:
        got = [result_arrays(resp.results[i]) for i in ok]
        sub = [scenes[i] for i in ok]
        report["refined"] = evaluate(sub, [g["refined"] for g in got])
        if "baseline" in got[0]:
            report["baseline (server)"] = evaluate(sub, [g["baseline"] for g in got])
        for name, preds in inputs.items():
            report[name] = evaluate(sub, [preds[i] for i in ok])
    print(json.dumps(report, indent=2, default=float))
    return 0 if len(ok) == len(scenes) else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    for name, text in (
        ("refine", "send real scenes + local baseline modes to Refine"),
        ("predict", "send real scenes (history) to Predict"),
    ):
        if name in subparsers.choices:
            continue
        p = subparsers.add_parser(name, help=text)
        p.add_argument("--target", default="127.0.0.1:50051")
        p.add_argument(
            "--data-root", help="INTERACTION root (default $SREFINER_DATA_ROOT or ../shared/data/interaction)"
        )
        p.add_argument(
            "--recording",
            help="LOCATION/vehicle_tracks_NNN (default: the first validation recording "
            "under --data-root, else its first recording)",
        )
        p.add_argument("--cache-dir", default=str(paths.SCENE_CACHE))
        p.add_argument("--scenes", type=int, default=16)
        p.add_argument("--model-dir", default=str(paths.ARTIFACTS), help="baseline ONNX for Refine's input modes")
        p.add_argument("--timeout-s", type=float, default=10.0)
        p.add_argument("--tls-ca", help="CA bundle: enables TLS")
        p.add_argument("--tls-cert", help="client certificate (mTLS)")
        p.add_argument("--tls-key", help="client key (mTLS)")
        p.add_argument("--token-file", help="file holding the bearer token to send (authorization metadata)")
        p.set_defaults(func=run)
