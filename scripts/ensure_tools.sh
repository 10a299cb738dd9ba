#!/usr/bin/env bash
# Install the system tools that the deploy tests and `make image` need, only when missing.
# Usage: scripts/ensure_tools.sh [prometheus] [containers] [cpp]   (no argument: prometheus and containers)
# Fails loudly (non-zero exit) when a tool cannot be installed.
set -euo pipefail

groups=("$@")
[ ${#groups[@]} -eq 0 ] && groups=(prometheus containers)

need=()
for g in "${groups[@]}"; do
  case "$g" in
    prometheus)
      command -v prometheus >/dev/null || need+=(prometheus)
      command -v promtool >/dev/null || need+=(prometheus) ;;
    containers)
      for t in buildah podman runc mmdebstrap catatonit; do
        command -v "$t" >/dev/null || need+=("$t")
      done
      [ -x /usr/lib/cni/bridge ] || need+=(containernetworking-plugins)
      command -v iptables >/dev/null || need+=(iptables) ;;
    cpp)  # the C++ client (clients/cpp): compiler, CMake, gRPC C++ and protoc with its gRPC plugin
      command -v g++ >/dev/null || need+=(g++)
      command -v cmake >/dev/null || need+=(cmake)
      command -v pkg-config >/dev/null || need+=(pkg-config)
      command -v protoc >/dev/null || need+=(protobuf-compiler)
      command -v grpc_cpp_plugin >/dev/null || need+=(protobuf-compiler-grpc)
      pkg-config --exists grpc++ 2>/dev/null || need+=(libgrpc++-dev libprotobuf-dev) ;;
    *) echo "ensure_tools: unknown group '$g'" >&2; exit 2 ;;
  esac
done

if [ ${#need[@]} -gt 0 ]; then
  mapfile -t need < <(printf '%s\n' "${need[@]}" | sort -u)
  echo "ensure_tools: installing ${need[*]}" >&2
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get install -y -q --no-install-recommends "${need[@]}" >/dev/null 2>&1 \
    || { $SUDO apt-get update -q >/dev/null && $SUDO apt-get install -y -q --no-install-recommends "${need[@]}" >/dev/null; }
fi

for g in "${groups[@]}"; do
  case "$g" in
    prometheus) prometheus --version 2>&1 | head -1; promtool --version 2>&1 | head -1 ;;
    containers) buildah --version; podman --version ;;
    cpp) echo "grpc++ $(pkg-config --modversion grpc++), $(protoc --version)" ;;
  esac
done
