#!/usr/bin/env bash
# Build the serving image localhost/srefiner:dev with buildah (no Docker engine needed).
#   1. install buildah/podman/mmdebstrap if missing (scripts/ensure_tools.sh containers)
#   2. build the local base image localhost/pybase:bookworm with mmdebstrap (cached: skipped if present)
#   3. build a wheelhouse on the host (pip inside the build cannot verify TLS here)
#   4. buildah bud deploy/Dockerfile
# Env: MODELS (default artifacts), SHIPPED_MODELS (default "refiner baseline"), IMAGE (default localhost/srefiner:dev), BASE_IMAGE (default localhost/pybase:bookworm), PY (host python).
set -euo pipefail
cd "$(dirname "$0")/.."
t0=$(date +%s)
IMAGE=${IMAGE:-localhost/srefiner:dev}
BASE_IMAGE=${BASE_IMAGE:-localhost/pybase:bookworm}
PY=${PY:-.venv/bin/python}
MODELS=${MODELS:-artifacts}
WHEELS=build/wheelhouse
export CONTAINERS_CONF=${CONTAINERS_CONF:-$PWD/deploy/containers.conf}

scripts/ensure_tools.sh containers >/dev/null

if ! podman image exists "$BASE_IMAGE"; then
  echo "image.sh: building base image $BASE_IMAGE with mmdebstrap" >&2
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  mmdebstrap --quiet --variant=minbase --include=python3,python3-venv \
    --aptopt='Apt::Install-Recommends "false"' bookworm "$tmp/base.tar"
  podman import --change 'CMD ["python3"]' "$tmp/base.tar" "$BASE_IMAGE" >/dev/null
fi

echo "image.sh: building wheelhouse in $WHEELS" >&2
rm -rf "$WHEELS"
mkdir -p "$WHEELS"
log=build/wheelhouse.log
"$PY" -m pip wheel -q --no-deps -w "$WHEELS" . >"$log" 2>&1 || { cat "$log"; exit 1; }
"$PY" - >build/serve-requirements.txt <<'PYEOF'
import tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
print("\n".join(dict.fromkeys([*project["dependencies"], *project["optional-dependencies"]["serve"]])))
PYEOF
"$PY" -m pip download -q --only-binary=:all: -d "$WHEELS" -r build/serve-requirements.txt >>"$log" 2>&1 \
  || { cat "$log"; exit 1; }

# Shipped models: <name>.onnx for each name in SHIPPED_MODELS, with its <name>*.json sidecars.
echo "image.sh: staging models from $MODELS into build/models" >&2
rm -rf build/models
mkdir -p build/models
for name in ${SHIPPED_MODELS:-refiner baseline}; do
  if [ -f "$MODELS/$name.onnx" ]; then
    cp "$MODELS/$name.onnx" build/models/
    find "$MODELS" -maxdepth 1 -name "$name*.json" -exec cp {} build/models/ \;
  else
    echo "image.sh: WARNING: $MODELS/$name.onnx is missing: the image will not become ready" >&2
    echo "$name.onnx was missing at build time" >> build/models/MODELS_MISSING
  fi
done

version=$("$PY" -c 'import tomllib; print(tomllib.load(open("pyproject.toml","rb"))["project"]["version"])')
echo "srefiner[serve]==$version" > "$WHEELS/requirements.txt"

t1=$(date +%s)
buildah bud --isolation chroot --pull=never --format docker --layers=false -q \
  --build-arg BASE_IMAGE="$BASE_IMAGE" -t "$IMAGE" -f deploy/Dockerfile . >/dev/null
t2=$(date +%s)
size=$(podman image inspect --format '{{.Size}}' "$IMAGE")
echo "image.sh: built $IMAGE: buildah bud $((t2 - t1)) s, whole script $((t2 - t0)) s, size $((size / 1000000)) MB"
