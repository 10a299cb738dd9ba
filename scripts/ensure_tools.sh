#!/usr/bin/env bash
# Install the system tools that the deploy tests and `make image` need, only when missing.
# Usage: scripts/ensure_tools.sh [prometheus] [containers]   (no argument: both)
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
  esac
done
