"""Helpers shared by every test folder (registered as `helpers` by tests/conftest.py)."""

from __future__ import annotations

import gzip
import socket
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
