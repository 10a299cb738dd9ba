"""Tools for the deploy tests.

A missing venv tool (dev extra) or apt tool (installed by scripts/ensure_tools.sh) fails loudly, never skips.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
VENV_TOOLS = ("yamllint", "kubernetes-validate", "hadolint")  # pyproject dev extra
APT_TOOLS = {"promtool": "prometheus", "prometheus": "prometheus"}  # tool -> ensure_tools.sh group


def _venv_tool(name: str) -> str:
    path = Path(sys.executable).parent / name
    found = str(path) if path.exists() else shutil.which(name)
    if not found:
        pytest.fail(f"{name} not found: install the dev extra (pip install -e '.[dev]')")
    return found


def _apt_tool(name: str) -> str:
    if not shutil.which(name):
        proc = subprocess.run(
            [str(REPO / "scripts" / "ensure_tools.sh"), APT_TOOLS[name]], capture_output=True, text=True, timeout=300
        )
        if proc.returncode != 0 or not shutil.which(name):
            pytest.fail(f"{name} missing and scripts/ensure_tools.sh could not install it:\n{proc.stderr}")
    return str(shutil.which(name))


@pytest.fixture(scope="session")
def tool() -> Callable[[str], str]:
    """tool(name) -> executable path (installing apt tools once if needed)."""
    cache: dict[str, str] = {}

    def get(name: str) -> str:
        if name not in cache:
            cache[name] = _venv_tool(name) if name in VENV_TOOLS else _apt_tool(name)
        return cache[name]

    return get


def run(cmd: list[str], cwd: Path = REPO, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
