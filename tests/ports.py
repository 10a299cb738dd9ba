"""A free TCP port on 127.0.0.1 for tests that must name one before starting a process (torchrun, servers)."""

from __future__ import annotations

import socket


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
