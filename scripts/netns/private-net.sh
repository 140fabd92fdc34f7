#!/usr/bin/env bash
# private-net.sh CMD [ARGS...]
#
# Runs CMD in a fresh network namespace of its own (unshare -n) in which only lo exists: lo is up,
# its multicast flag is on and 224.0.0.0/4 is routed to it, so LCM udpm URLs work between the
# processes CMD starts and reach nothing else. CMD's exit status is returned. DEMPREF_NETNS is
# exported (the namespace's kernel name) so programs can check where they run (bus/net_policy.hpp).
#
# Root uses unshare directly; other users get a user namespace with mapped root (unshare -r).
# To join the namespace from outside (e.g. lcm-spy): nsenter --net=/proc/<pid of CMD>/ns/net ...
# and export DEMPREF_NETNS="$(readlink /proc/<pid>/ns/net)" there.
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"

if [[ -n "${_DEMPREF_PRIVATE_NET_PARENT:-}" ]]; then
  # Second stage, inside the new namespace. Refuse to touch a namespace we did not just make:
  # configuring lo and routes of the parent (e.g. the host's) namespace would be wrong.
  parent="$_DEMPREF_PRIVATE_NET_PARENT"
  unset _DEMPREF_PRIVATE_NET_PARENT
  [[ "$(dempref_current_netns)" != "$parent" ]] || dempref_die "still in the parent namespace; refusing to configure it"
  ip link set lo up
  ip link set lo multicast on
  ip route add 224.0.0.0/4 dev lo
  DEMPREF_NETNS="$(dempref_current_netns)"
  export DEMPREF_NETNS
  exec "$@"
fi

if [[ $# -eq 0 || "$1" == "-h" || "$1" == "--help" ]]; then
  dempref_usage "${BASH_SOURCE[0]}"
  [[ $# -eq 0 ]] && exit 2 || exit 0
fi

_DEMPREF_PRIVATE_NET_PARENT="$(dempref_current_netns)"
export _DEMPREF_PRIVATE_NET_PARENT
dempref_exec_unshare --net -- "$here/private-net.sh" "$@"
