#!/usr/bin/env bash
# A sample set and a 1.6 MB message cross each tcpq hub (tcpq://127.0.0.1): LCM's TCPService,
# confined to a private network namespace, and dempref-hub; subscriptions made while another thread
# publishes stay intact.
# Usage: tcp_hub_test.sh BUS_PROBE DEMPREF_HUB
set -euo pipefail
probe="$1"
hub="$2"
repo="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../.." && pwd)"
# shellcheck source=../../scripts/netns/common.sh
source "$repo/scripts/netns/common.sh"

if ! dempref_in_private_netns; then
  "$repo/scripts/netns/private-net.sh" true >/dev/null 2>&1 || { echo "cannot make a network namespace here: skipped"; exit 77; }
  exec "$repo/scripts/netns/private-net.sh" "$(readlink -f "${BASH_SOURCE[0]}")" "$@"
fi

# Outside a private namespace TCPService is refused (it binds 0.0.0.0), and so is dempref-hub on
# any address but loopback without --allow-network (refused before it binds anything).
if env -u DEMPREF_NETNS "$repo/scripts/netns/tcp-hub.sh" --java 7712 2>/dev/null; then
  echo "FAIL: tcp-hub.sh --java started without a private namespace" >&2
  exit 1
fi
if out="$(env -u DEMPREF_NETNS "$hub" --listen 10.255.255.1:7712 2>&1)"; then
  echo "FAIL: dempref-hub listened on 10.255.255.1 without --allow-network" >&2
  exit 1
fi
grep -q "only 127.0.0.1 is allowed" <<<"$out" || { echo "FAIL: unexpected refusal: $out" >&2; exit 1; }

run() {  # PORT TCP-HUB-ARGS...
  local port="$1"
  shift
  local pid
  pid="$("$repo/scripts/netns/tcp-hub.sh" "$@" "$port")"
  echo "hub ($*) pid $pid on port $port"
  "$probe" selftest --url "tcpq://127.0.0.1:$port" --timeout-ms 30000
  # tcpq's client writes subscriptions on the socket that publishes use, without a lock: the bus
  # must keep a subscription out of the middle of another thread's message.
  "$probe" race --url "tcpq://127.0.0.1:$port" --timeout-ms 10000
  kill "$pid"
  wait "$pid" 2>/dev/null || true
}
run 7711 --java
run 7713 --hub "$hub"
