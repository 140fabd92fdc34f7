#!/usr/bin/env bash
# The main job: set up, build, then run a distributed learning session on this machine: a
# coordinator, 2 workers and a simulated person over LCM, inside a private network namespace
# (scripts/launch.sh). Default session: Driver, 1 MPC demonstration, 10 ranking queries of 3
# options with iterated correction, optimal simulated person.
#   run.sh [ARGS...]              extra arguments go to dempref-coordinator (e.g. --domain lander)
#   run.sh --web [ARGS...]        the same with the browser interface for a person (prints the URL):
#                                 the person demonstrates first, answers the queries, and sees what
#                                 the robot does now (the page stays until Ctrl-C)
#   run.sh --in-process [ARGS...] the same session in one process (`dempref simulate`)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${DEMPREF_BUILD_DIR:-$root/build}"
interface=simulated
case "${1:-}" in
  --web) interface=web; shift ;;
  --in-process)
    shift
    "$root/scripts/build.sh"
    exec "$build/tools/dempref" simulate "$@" ;;
esac
"$root/scripts/build.sh"
web=()
[[ "$interface" == web ]] && web=(--demonstrate --web-args "--stay")
exec "$root/scripts/launch.sh" --build "$build" --workers 2 --interface "$interface" "${web[@]}" -- "$@"
