"""Helpers shared by every test folder (registered as `helpers` by tests/conftest.py)."""

from __future__ import annotations

import socket
from pathlib import Path

ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"  # the shipped models and reports
SMALL_RECORDING = "DR_USA_Intersection_EP0/vehicle_tracks_000"  # the real recording the test fixtures read


def free_port() -> int:
    """A free TCP port on 127.0.0.1, for tests that must name one before starting a process (torchrun)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
