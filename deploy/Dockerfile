# syntax=docker/dockerfile:1
# SRefiner serving image: grpc.aio server + onnxruntime, no torch.
# Build context: the repository root, after scripts/image.sh has filled build/wheelhouse/ on the host
# (wheels of the project and of its `serve` extra; pip inside a build cannot reach the registries here).
#   buildah bud --isolation chroot --pull=never --format docker \
#     --build-arg BASE_IMAGE=localhost/pybase:bookworm -t localhost/srefiner:dev -f deploy/Dockerfile .
ARG BASE_IMAGE=python:3.11-slim

FROM ${BASE_IMAGE} AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_INDEX=1 \
    PIP_FIND_LINKS=/wheels
COPY build/wheelhouse/ /wheels/
# Only the serve extra: the requirements file pins srefiner[serve]==<version>; the wheelhouse holds
# exactly one version of every dependency. .pyc files are compiled here, so runtime never writes them.
RUN python3 -m venv /opt/venv \
    && /opt/venv/bin/pip install -r /wheels/requirements.txt \
    && /opt/venv/bin/python -c "import importlib.util as u, sys; sys.exit(u.find_spec('torch') is not None)" \
    && /opt/venv/bin/pip uninstall -y -q pip setuptools
# Shipped models, staged from artifacts/ by scripts/image.sh: refiner.onnx, baseline.onnx, JSON sidecars.
COPY build/models/ /opt/srefiner/models/

FROM ${BASE_IMAGE}
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PYTHONFAULTHANDLER=1 \
    OMP_NUM_THREADS=1 \
    HOME=/nonexistent \
    SREFINER_HOST=0.0.0.0 \
    SREFINER_PORT=50051 \
    SREFINER_METRICS_PORT=9464 \
    SREFINER_MODEL_DIR=/opt/srefiner/models \
    SREFINER_GRACE_S=20
RUN echo 'srefiner:x:10001:10001:srefiner:/nonexistent:/usr/sbin/nologin' >> /etc/passwd \
    && echo 'srefiner:x:10001:' >> /etc/group
COPY --from=build /opt/venv /opt/venv
COPY --from=build /opt/srefiner/models /opt/srefiner/models
COPY deploy/grpc_health_probe.py /usr/local/bin/srefiner-health
USER 10001:10001
WORKDIR /opt/srefiner
EXPOSE 50051 9464
# Readiness through the standard grpc.health.v1 service (the same check as the Kubernetes gRPC probes).
HEALTHCHECK --interval=10s --timeout=4s --start-period=30s --retries=3 \
    CMD ["/opt/venv/bin/python", "/usr/local/bin/srefiner-health"]
STOPSIGNAL SIGTERM
# Exec form: the server's python is PID 1 and receives SIGTERM itself (it drains, then exits).
ENTRYPOINT ["/opt/venv/bin/srefiner", "serve"]
