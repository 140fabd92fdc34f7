#!/usr/bin/env bash
# Installs missing packages, configures and builds into build/ (or $DEMPREF_BUILD_DIR).
# ccache, when installed, caches compilations across build folders (optional).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${DEMPREF_BUILD_DIR:-$root/build}"
"$root/scripts/install-deps.sh"
configure=()
[ -f "$build/CMakeCache.txt" ] || configure=(-G Ninja)
if command -v ccache >/dev/null 2>&1; then
  configure+=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
cmake -S "$root" -B "$build" "${configure[@]}" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j "$(nproc)"
