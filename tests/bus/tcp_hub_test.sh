#!/usr/bin/env bash
# A sample set and a 1.6 MB message cross LCM's TCP hub (tcpq://127.0.0.1), with the hub confined to
# a private network namespace, and subscriptions made while another thread publishes stay intact.
# Usage: tcp_hub_test.sh BUS_PROBE
set -euo pipefail
probe="$1"
repo="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../.." && pwd)"
# shellcheck source=../../scripts/netns/common.sh
source "$repo/scripts/netns/common.sh"

if ! dempref_in_private_netns; then
  "$repo/scripts/netns/private-net.sh" true >/dev/null 2>&1 || { echo "cannot make a network namespace here: skipped"; exit 77; }
  exec "$repo/scripts/netns/private-net.sh" "$(readlink -f "${BASH_SOURCE[0]}")" "$@"
fi

# Outside a private namespace the hub script refuses (TCPService binds 0.0.0.0).
if env -u DEMPREF_NETNS "$repo/scripts/netns/tcp-hub.sh" 7712 2>/dev/null; then
  echo "FAIL: tcp-hub.sh started without a private namespace" >&2
  exit 1
fi

port=7711
pid="$("$repo/scripts/netns/tcp-hub.sh" "$port")"
trap 'kill "$pid" 2>/dev/null || true' EXIT
echo "hub pid $pid on port $port"
"$probe" selftest --url "tcpq://127.0.0.1:$port" --timeout-ms 30000
# tcpq's client writes subscriptions on the socket that publishes use, without a lock: the bus must
# keep a subscription out of the middle of another thread's message.
"$probe" race --url "tcpq://127.0.0.1:$port" --timeout-ms 10000
