#!/usr/bin/env bash
# three-hosts.sh [-n N] [--subnet A.B.C] CMD [ARGS...]
#
# Simulates N machines (default 3) on one LAN, all inside a private network namespace
# (unshare -n, plus a private mount namespace so the named namespaces vanish with it):
#   a bridge br0, and per host k a named netns joined to br0 by a veth pair, whose end in the host
#   is eth0 with address A.B.C.k/24 (default subnet 10.213.0 - it exists only in here), lo up and
#   224.0.0.0/4 routed to eth0, so udpm://239.255.76.67:7667?ttl=1 crosses between hosts.
# CMD runs in the outer namespace (on no host) with:
#   DEMPREF_HOSTS       the hosts' netns names, space-separated (unique per run: pid + random)
#   DEMPREF_HOST_ADDRS  their addresses, same order
#   DEMPREF_ON_HOST     a command: "$DEMPREF_ON_HOST" K PROG [ARGS...] runs PROG on host K (1..N)
#                       with DEMPREF_NETNS and DEMPREF_HOST_INDEX set (ip netns exec).
# Every host's processes inherit CMD's environment, so one DEMPREF_KEY_FILE gives all of them the
# same deployment key, as on real machines that share one key file.
# On exit (also on INT/TERM) every process still running on a host is killed by pid and the
# named namespaces are deleted. CMD's exit status is returned.
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"

usage() {
  dempref_usage "${BASH_SOURCE[0]}"
}

num_hosts=3
subnet=10.213.0
while [[ $# -gt 0 ]]; do
  case "$1" in
    -n) [[ $# -ge 2 ]] || dempref_die "-n needs a number"; num_hosts="$2"; shift 2 ;;
    --subnet) [[ $# -ge 2 ]] || dempref_die "--subnet needs A.B.C"; subnet="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    --) shift; break ;;
    *) break ;;
  esac
done
[[ $# -gt 0 ]] || { usage >&2; exit 2; }
[[ "$num_hosts" =~ ^[0-9]+$ && "$num_hosts" -ge 1 && "$num_hosts" -le 200 ]] || dempref_die "-n $num_hosts: need 1..200 hosts"
[[ "$subnet" =~ ^[0-9]{1,3}\.[0-9]{1,3}\.[0-9]{1,3}$ ]] || dempref_die "--subnet $subnet: need three octets A.B.C"

if [[ -z "${_DEMPREF_THREE_HOSTS_PARENT:-}" ]]; then
  _DEMPREF_THREE_HOSTS_PARENT="$(dempref_current_netns)"
  export _DEMPREF_THREE_HOSTS_PARENT
  dempref_exec_unshare --net --mount -- "$here/three-hosts.sh" -n "$num_hosts" --subnet "$subnet" -- "$@"
fi

# Inside the outer namespace from here on.
parent="$_DEMPREF_THREE_HOSTS_PARENT"
unset _DEMPREF_THREE_HOSTS_PARENT
[[ "$(dempref_current_netns)" != "$parent" ]] || dempref_die "still in the parent namespace; refusing to configure it"

# Named netns live in /run/netns, which other runs may share: names carry our pid and a random tag.
tag="dp$$r${RANDOM}"
hosts=()
addrs=()
cmd_pid=""
cleanup() {
  local rc=$? name pid
  trap - EXIT INT TERM
  if [[ -n "$cmd_pid" ]] && kill -0 "$cmd_pid" 2>/dev/null; then
    kill -TERM "$cmd_pid" 2>/dev/null || true
  fi
  for name in "${hosts[@]}"; do
    # Only processes inside our own host namespaces: started by CMD through DEMPREF_ON_HOST.
    for pid in $(ip netns pids "$name" 2>/dev/null); do kill -TERM "$pid" 2>/dev/null || true; done
  done
  for name in "${hosts[@]}"; do
    for _ in 1 2 3 4 5 6 7 8 9 10; do
      [[ -z "$(ip netns pids "$name" 2>/dev/null)" ]] && break
      sleep 0.1
    done
    for pid in $(ip netns pids "$name" 2>/dev/null); do kill -KILL "$pid" 2>/dev/null || true; done
    ip netns del "$name" 2>/dev/null || echo "three-hosts.sh: could not delete netns $name" >&2
  done
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

ip link set lo up
ip link add br0 type bridge mcast_snooping 0
ip link set br0 up
for ((k = 1; k <= num_hosts; k++)); do
  name="${tag}h${k}"
  ip netns add "$name"
  hosts+=("$name")
  addrs+=("$subnet.$k")
  ip link add "vh$k" type veth peer name eth0 netns "$name"
  ip link set "vh$k" master br0 up
  ip -n "$name" link set lo up
  ip -n "$name" addr add "$subnet.$k/24" dev eth0
  ip -n "$name" link set eth0 multicast on up
  ip -n "$name" route add 224.0.0.0/4 dev eth0
done

DEMPREF_HOSTS="${hosts[*]}"
DEMPREF_HOST_ADDRS="${addrs[*]}"
DEMPREF_ON_HOST="$here/on-host.sh"
export DEMPREF_HOSTS DEMPREF_HOST_ADDRS DEMPREF_ON_HOST
# The outer namespace is private too (it only holds the bridge); mark it for policy checks.
DEMPREF_NETNS="$(dempref_current_netns)"
export DEMPREF_NETNS
# In the background with our stdin, so that a TERM to this script runs the cleanup at once
# (bash defers traps while a foreground command runs) and CMD can still read the terminal.
set +e
"$@" 0<&0 &
cmd_pid=$!
wait "$cmd_pid"
exit $?
