#!/usr/bin/env bash
# Build the C++ client library and its example CLI (clients/cpp) into build/cpp, installing the
# compiler, CMake and gRPC C++ from apt first when missing (scripts/ensure_tools.sh cpp).
# Usage: scripts/cpp_client.sh   -> build/cpp/srefiner_refine, build/cpp/libsrefiner_client.a
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/ensure_tools.sh cpp >&2
cmake -S clients/cpp -B build/cpp -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/cpp -j "$(nproc)"
