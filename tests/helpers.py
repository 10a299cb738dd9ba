"""Helpers shared by every test folder (registered as `helpers` by tests/conftest.py)."""

from __future__ import annotations

import gzip
import os
import socket
import subprocess
import sys
from pathlib import Path

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"  # the shipped models and reports
FIXTURE_ROOT = Path(__file__).resolve().parent / "fixtures" / "interaction"  # scripts/make_test_fixture.py
SMALL_RECORDING = "DR_USA_Intersection_EP0/vehicle_tracks_000"  # the real recording the test fixtures read


def free_port() -> int:
    """A free TCP port on 127.0.0.1, for tests that must name one before starting a process (torchrun)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def unpack_fixture(fixture: Path, out: Path) -> Path:
    """The fixture as a data root under `out`: track files copied, maps gunzipped (lanelet2 reads plain .osm)."""
    for src in fixture.rglob("*.gz"):
        rel = src.relative_to(fixture)
        is_map = rel.parts[0] == "maps"
        dst = out / (rel.with_suffix("") if is_map else rel)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(gzip.decompress(src.read_bytes()) if is_map else src.read_bytes())
    return out


def torchrun_replicas(worker: Path, cache_dir: Path, out: Path, timeout: float = 180) -> list[dict]:
    """Run a DDP test worker (WORKER CACHE_DIR SMALL_RECORDING OUT) in 2 gloo processes on 127.0.0.1; returns
    what each rank saved to OUT/rank{r}.pt ({"initial", "final" parameters, "steps"})."""
    import torch

    repo = Path(__file__).resolve().parents[1]
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--nnodes",
        "1",
        "--master_addr",
        "127.0.0.1",
        "--master_port",
        str(free_port()),
        str(worker),
        str(cache_dir),
        SMALL_RECORDING,
        str(out),
    ]
    env = {**os.environ, "PYTHONPATH": str(repo), "OMP_NUM_THREADS": "1", "GLOO_SOCKET_IFNAME": "lo"}
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return [torch.load(out / f"rank{r}.pt") for r in (0, 1)]


def assert_replicas_identical_and_trained(ranks: list[dict], steps: int) -> None:
    """Both ranks took `steps` steps, end with bitwise equal parameters, and those moved from the start."""
    import torch

    r0, r1 = ranks
    assert r0["steps"] == r1["steps"] == steps
    for a, b in zip(r0["final"], r1["final"], strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert sum(float((a - b).abs().sum()) for a, b in zip(r0["final"], r0["initial"], strict=True)) > 0
