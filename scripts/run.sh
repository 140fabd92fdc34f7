#!/usr/bin/env bash
# The main job: set up, build, then run a simulated learning session (default: Driver, 1 MPC
# demonstration, 10 ranking queries of 3 options with iterated correction, optimal simulated person).
# Extra arguments go to `dempref simulate` (see `build/tools/dempref simulate --help`).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/build.sh"
exec "${DEMPREF_BUILD_DIR:-$root/build}/tools/dempref" simulate "$@"
