"""Service test fixtures: fixture ONNX models and in-process servers (helpers live in svc_helpers.py).

The helper modules are loaded by file path and registered under unique names, so test files can
`from svc_helpers import ...` without any sys.path change and without clashing with tests/conftest.py.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


def _load(name: str):  # noqa: ANN202
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


fixture_models = _load("fixture_models")
svc_helpers = _load("svc_helpers")
ServerThread = svc_helpers.ServerThread
ServiceConfig = svc_helpers.ServiceConfig


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory) -> Path:
    return fixture_models.export_fixtures(tmp_path_factory.mktemp("models"))


@pytest.fixture(scope="session")
def nan_model_dir(tmp_path_factory) -> Path:
    return fixture_models.export_fixtures(tmp_path_factory.mktemp("nan_models"), nan_above=1000.0)


@pytest.fixture
def make_server(model_dir) -> Iterator[Callable[..., ServerThread]]:
    started: list[ServerThread] = []

    def make(ready: bool = True, **overrides) -> ServerThread:  # noqa: ANN003
        # queue-wait shedding off unless a test sets it (test_admission does): the flow tests build queues,
        # behind one inference worker (the served default is one per core)
        base = ServiceConfig(
            port=0,
            metrics_port=0,
            model_dir=model_dir,
            grace_s=5.0,
            max_queue_delay_ms=1.0,
            max_queue_wait_ms=6e4,
            overload_queue_wait_ms=6e4,
            inference_workers=1,
        )
        st = ServerThread(dataclasses.replace(base, **overrides))
        started.append(st)
        if ready:
            st.wait_ready()
        return st

    yield make
    for st in started:
        st.close()


@pytest.fixture
def server(make_server) -> ServerThread:
    return make_server()


# A throw-away PKI made with the openssl CLI: a CA, a server certificate for 127.0.0.1, two client
# certificates of that CA (planner, intruder) and one of another CA (foreign).
def _openssl(*args: str) -> None:
    subprocess.run(["openssl", *args], check=True, capture_output=True, timeout=30)


def _ca(d: Path, name: str) -> tuple[Path, Path]:
    key, crt = d / f"{name}.key", d / f"{name}.crt"
    _openssl(
        "req",
        "-x509",
        "-newkey",
        "rsa:2048",
        "-nodes",
        "-days",
        "2",
        "-subj",
        f"/CN={name}",
        "-keyout",
        str(key),
        "-out",
        str(crt),
    )
    return key, crt


def _leaf(d: Path, name: str, ca: tuple[Path, Path], san: str) -> tuple[Path, Path]:
    key, csr, crt, ext = d / f"{name}.key", d / f"{name}.csr", d / f"{name}.crt", d / f"{name}.ext"
    ext.write_text(f"subjectAltName={san}\n")
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", f"/CN={name}", "-keyout", str(key), "-out", str(csr))
    _openssl(
        "x509",
        "-req",
        "-in",
        str(csr),
        "-CA",
        str(ca[1]),
        "-CAkey",
        str(ca[0]),
        "-CAcreateserial",
        "-days",
        "2",
        "-extfile",
        str(ext),
        "-out",
        str(crt),
    )
    return key, crt


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    d = tmp_path_factory.mktemp("pki")
    ca, other = _ca(d, "ca"), _ca(d, "other-ca")
    return {
        "ca": ca,
        "server": _leaf(d, "server", ca, "IP:127.0.0.1,DNS:localhost"),
        "planner": _leaf(d, "planner", ca, "DNS:planner.example"),
        "intruder": _leaf(d, "intruder", ca, "DNS:intruder.example"),
        "foreign": _leaf(d, "foreign", other, "DNS:planner.example"),
    }
