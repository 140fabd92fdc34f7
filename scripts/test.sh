#!/usr/bin/env bash
# The whole test suite: set up, build, run every test (unit and multiprocess) with ctest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/build.sh"
cd "${DEMPREF_BUILD_DIR:-$root/build}"
ctest --output-on-failure -j "$(nproc)" "$@"
