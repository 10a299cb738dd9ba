# SRefiner: set-up, tests and serving. Every target creates/updates .venv first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
DATA_ROOT ?= ../shared/data/interaction
STAMP := $(VENV)/.installed

.PHONY: install test test-unit serve lint protos cpp image image-test clean-cache

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# torch is pinned to the local CPU wheel: anything else downloads a multi-GB CUDA build.
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[serve,train,dev]'
	touch $(STAMP)

install: $(STAMP)

protos: install
	$(BIN)/python scripts/gen_protos.py

# The C++ client (clients/cpp): apt packages when missing, then CMake into build/cpp.
cpp:
	scripts/cpp_client.sh

test: install cpp
	$(BIN)/python -m pytest -q tests

test-unit: install  # the suite without the integration tests (data-wide, multi-process, C++, Prometheus)
	$(BIN)/python -m pytest -q tests -m "not integration"

# mypy --strict: the tensor contract and the whole serving package (generated stubs excluded in pyproject.toml)
MYPY_STRICT := model/io_spec.py service

lint: install
	$(BIN)/ruff check model service tools tests scripts
	$(BIN)/ruff format --check model service tools tests scripts
	$(BIN)/python -m mypy --strict $(MYPY_STRICT)

serve: install
	$(BIN)/srefiner serve --host 127.0.0.1 --port 50051 --metrics-port 9464

clean-cache:
	rm -rf .cache

# Serving image (buildah, no Docker engine): local base image, host-built wheelhouse, deploy/Dockerfile.
image: install
	scripts/image.sh

# Runs the built image locked down on 127.0.0.1 and checks health, real Refine calls, /metrics, SIGTERM.
image-test: install
	scripts/image_test.sh
