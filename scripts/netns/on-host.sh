#!/usr/bin/env bash
# on-host.sh K PROG [ARGS...]
#
# Runs PROG on host K (1-based) of the three-hosts.sh run this is called from (it reads
# DEMPREF_HOSTS), via ip netns exec, with DEMPREF_NETNS and DEMPREF_HOST_INDEX=K exported.
set -euo pipefail
# shellcheck source=common.sh
source "$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)/common.sh"
[[ $# -ge 2 ]] || { dempref_usage "${BASH_SOURCE[0]}" >&2; exit 2; }
[[ -n "${DEMPREF_HOSTS:-}" ]] || { echo "on-host.sh: DEMPREF_HOSTS is not set: run under three-hosts.sh" >&2; exit 2; }
read -r -a hosts <<< "$DEMPREF_HOSTS"
k="$1"
shift
[[ "$k" =~ ^[0-9]+$ && "$k" -ge 1 && "$k" -le ${#hosts[@]} ]] || { echo "on-host.sh: host $k is not in 1..${#hosts[@]}" >&2; exit 2; }
name="${hosts[$((k - 1))]}"
exec ip netns exec "$name" env DEMPREF_HOST_INDEX="$k" bash -c \
  'DEMPREF_NETNS="$(readlink /proc/self/ns/net)"; export DEMPREF_NETNS; exec "$@"' on-host "$@"
