# shellcheck shell=bash
# Shared helpers of scripts/netns/*.sh and scripts/lcm-spy.sh (source it; it defines functions only).

# The network namespace this process is in, as the kernel names it ("net:[4026532...]").
dempref_current_netns() {
  readlink /proc/self/ns/net
}

# Succeeds when this process runs in a namespace made by private-net.sh or three-hosts.sh: those
# export DEMPREF_NETNS as the namespace they made, and it must be the one we are in now (an
# inherited variable alone proves nothing).
dempref_in_private_netns() {
  [[ -n "${DEMPREF_NETNS:-}" && "$(dempref_current_netns)" == "$DEMPREF_NETNS" ]]
}

# Replaces this shell with unshare ARGS...: directly for root, with a user namespace (mapped root)
# for everyone else.
dempref_exec_unshare() {
  if [[ "$(id -u)" -eq 0 ]]; then
    exec unshare "$@"
  else
    exec unshare --map-root-user "$@"
  fi
}

dempref_die() {
  echo "$(basename "$0"): $*" >&2
  exit 2
}

# Prints the comment block at the top of FILE (after the #! line): the script's usage.
dempref_usage() {
  awk 'NR == 1 { next } /^#/ { sub(/^# ?/, ""); print; next } { exit }' "$1"
}
