#!/usr/bin/env python3
"""1-scene Refine latency from the C++ client next to the Python loadtest, same server, same run.

Starts `srefiner serve` (shipped models, 2 inference workers as `make serve`) on 127.0.0.1, then for each
concurrency sends the same real held-out scenes (64 scenes of a validation recording, 1 per request) from
build/cpp/srefiner_refine --bench and from tools.loadtest.run_load (closed loop), and writes
artifacts/cpp_latency.json.

    .venv/bin/python scripts/cpp_latency.py [--data-root DIR] [--requests 1000] [--concurrency 1 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from reliability import RECORDING, real_requests, start_server  # noqa: E402

from service._proto import refiner_pb2 as pb  # noqa: E402
from tools.loadtest import run_load  # noqa: E402

CPP = ROOT / "build" / "cpp" / "srefiner_refine"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data-root")
    p.add_argument("--requests", type=int, default=1000)
    p.add_argument("--concurrency", type=int, nargs="+", default=[1, 8])
    p.add_argument("--out", type=Path, default=ROOT / "artifacts" / "cpp_latency.json")
    args = p.parse_args()
    if not CPP.exists():
        raise SystemExit(f"{CPP} missing: run `make cpp`")
    reqs = real_requests(args.data_root, 64)
    scenes = [pb.RefineRequest.FromString(b).scenes[0] for b in reqs]
    proc, port, _ = start_server(None, workers=2)
    target = f"127.0.0.1:{port}"
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "scenes.pb"
            path.write_bytes(pb.RefineRequest(scenes=scenes).SerializeToString())
            for c in args.concurrency:
                run = subprocess.run(
                    [
                        str(CPP),
                        "--target",
                        target,
                        "--in",
                        str(path),
                        "--bench",
                        str(args.requests),
                        "--concurrency",
                        str(c),
                        "--deadline-ms",
                        "5000",
                    ],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                cpp = json.loads(run.stdout)
                py = asyncio.run(run_load(target, reqs, c, 600.0, 5.0, max_requests=args.requests))
                rows.append(
                    {
                        "concurrency": c,
                        "cpp": cpp,
                        "python": {
                            "requests": py["requests"],
                            "ok": py["ok_requests"],
                            "wall_s": py["wall_s"],
                            "errors": py["errors"],
                        }
                        | {f"{k}_ms": v for k, v in py["latency_ms"].items()},
                    }
                )
                print(json.dumps(rows[-1]))
    finally:
        proc.terminate()
        proc.wait(timeout=60)
    args.out.write_text(
        json.dumps(
            {
                "recording": RECORDING,
                "scenes_per_request": 1,
                "server": "srefiner serve --inference-workers 2 (shipped models)",
                "rows": rows,
            },
            indent=2,
        )
        + "\n"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
