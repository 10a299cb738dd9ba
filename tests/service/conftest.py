"""Service test fixtures: fixture ONNX models and in-process servers (helpers live in svc_helpers.py).

The helper modules are loaded by file path and registered under unique names, so test files can
`from svc_helpers import ...` without any sys.path change and without clashing with tests/conftest.py.
"""

from __future__ import annotations

import dataclasses
import importlib.util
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
        # queue-wait shedding off unless a test sets it (test_admission does): the flow tests build queues
        base = ServiceConfig(
            port=0, metrics_port=0, model_dir=model_dir, grace_s=5.0, max_queue_delay_ms=1.0,
            max_queue_wait_ms=6e4, overload_queue_wait_ms=6e4,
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
