#!/usr/bin/env bash
# Run the built image locked down and check it end to end, then stop it:
#   podman run --read-only (no tmpfs either) --cap-drop ALL --security-opt no-new-privileges --user 10001,
#   ports published on 127.0.0.1 only; then: grpc.health.v1 SERVING on every name, real-scene Refine calls
#   through the published port (deploy/smoke_client.py, service/client.py), /metrics served, the image
#   HEALTHCHECK healthy, torch absent, and SIGTERM drains and exits 0 within the grace period.
# Env: IMAGE (default localhost/srefiner:dev), GRPC_PORT (50561), METRICS_PORT (19464), PY (.venv/bin/python).
set -euo pipefail
cd "$(dirname "$0")/.."
IMAGE=${IMAGE:-localhost/srefiner:dev}
GRPC_PORT=${GRPC_PORT:-50561}
METRICS_PORT=${METRICS_PORT:-19464}
PY=${PY:-.venv/bin/python}
export CONTAINERS_CONF=${CONTAINERS_CONF:-$PWD/deploy/containers.conf}
name="srefiner-image-test-$$"

podman image exists "$IMAGE" || { echo "image_test: $IMAGE not built (run: make image)" >&2; exit 1; }
if podman run --rm --health-interval disable --entrypoint /opt/venv/bin/python "$IMAGE" -c 'import torch' 2>/dev/null; then
  echo "image_test: FAIL: torch is importable in the serving image" >&2; exit 1
fi
if podman run --rm --health-interval disable --entrypoint /bin/ls "$IMAGE" /opt/srefiner/models | grep -q MODELS_MISSING; then
  echo "image_test: FAIL: the image was built without models (artifacts/*.onnx missing)" >&2; exit 1
fi

cleanup() { podman rm -f -t 0 "$name" >/dev/null 2>&1 || true; }  # (podman logs harmless systemd errors)
trap cleanup EXIT
podman run -d --name "$name" \
  --read-only --read-only-tmpfs=false --cap-drop ALL --security-opt no-new-privileges --user 10001:10001 \
  --health-interval disable \
  -p "127.0.0.1:$GRPC_PORT:50051" -p "127.0.0.1:$METRICS_PORT:9464" "$IMAGE" >/dev/null

echo "image_test: container $name started; smoke client:" >&2
if ! OMP_NUM_THREADS=1 "$PY" deploy/smoke_client.py --addr "127.0.0.1:$GRPC_PORT" \
    --metrics-url "http://127.0.0.1:$METRICS_PORT/metrics" --requests 5 --scenes-per-request 4 --ready-timeout 60; then
  podman logs "$name" >&2
  exit 1
fi
podman healthcheck run "$name" >&2 || { echo "image_test: FAIL: image HEALTHCHECK unhealthy" >&2; exit 1; }
echo "image_test: image HEALTHCHECK (grpc.health.v1 inside the container): healthy" >&2
user=$(podman exec "$name" id -u)
[ "$user" = 10001 ] || { echo "image_test: FAIL: runs as uid $user" >&2; exit 1; }
if podman exec "$name" sh -c 'touch /opt/srefiner/x || touch /tmp/x' 2>/dev/null; then
  echo "image_test: FAIL: the root filesystem is writable" >&2; exit 1
fi

t0=$(date +%s%3N)
podman stop -t 30 "$name" >/dev/null
t1=$(date +%s%3N)
code=$(podman inspect --format '{{.State.ExitCode}}' "$name")
podman logs "$name" 2>&1 | tail -4 >&2
stop_ms=$((t1 - t0))
echo "image_test: SIGTERM -> exit code $code after $stop_ms ms" >&2
[ "$code" = 0 ] || { echo "image_test: FAIL: exit code $code after SIGTERM (137 = killed)" >&2; exit 1; }
echo "image_test: PASS ($IMAGE, $(($(podman image inspect --format '{{.Size}}' "$IMAGE") / 1000000)) MB)"
