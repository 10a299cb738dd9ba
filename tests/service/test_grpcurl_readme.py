"""The README's grpcurl examples, run line by line against a server with reflection and the shipped models."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
from pathlib import Path

from helpers import ARTIFACTS

from model import io_spec

ROOT = Path(__file__).resolve().parents[2]
GRPCURL = Path(sys.executable).parent / "grpcurl"


def _readme_lines() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("<!-- grpcurl-examples -->", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line.startswith("grpcurl ")]


def _run(line: str, port: int) -> str:
    line = line.replace("127.0.0.1:50051", f"127.0.0.1:{port}")
    cmd, _, stdin_file = line.partition(" < ")
    args = shlex.split(cmd)
    stdin = (ROOT / stdin_file.strip()).read_text() if stdin_file else None
    proc = subprocess.run([str(GRPCURL), *args[1:]], input=stdin, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 0, f"{line}\n{proc.stdout}{proc.stderr}"
    return proc.stdout


def test_readme_grpcurl_examples_work(make_server):
    lines = _readme_lines()
    wanted = (" list", " describe ", "RefinerService/Refine ", "Health/Check", "RefinerService/GetModelInfo")
    assert len(lines) == len(wanted) and all(w in x for w, x in zip(wanted, lines, strict=True)), lines
    srv = make_server(model_dir=ARTIFACTS, reflection=True)
    listed, described, refined, health, info = (_run(x, srv.port) for x in lines)
    assert {"srefiner.v1.RefinerService", "grpc.health.v1.Health"} <= set(listed.split())
    assert "rpc Refine ( .srefiner.v1.RefineRequest ) returns ( .srefiner.v1.RefineResponse );" in described
    result = json.loads(refined)["results"][0]
    assert "status" not in result or not result["status"].get("code")  # OK (proto3 JSON omits zero)
    assert len(result["agents"]) == 3
    # grpcurl names JSON fields after the descriptors it has: through reflection (the Python server sends no
    # json_name) the proto names, refined_xy; from the .proto files the lowerCamel JSON names, numModes
    assert all(len(a["refined_xy"]) == io_spec.NUM_MODES * io_spec.FUT_STEPS * 2 for a in result["agents"])
    assert json.loads(health)["status"] == "SERVING"
    assert json.loads(info)["numModes"] == io_spec.NUM_MODES
