#!/usr/bin/env bash
# tcp-hub.sh [--java] [--hub PATH] [--log FILE] [PORT]
#
# Starts a hub for LCM's tcpq transport in the background, waits until 127.0.0.1:PORT (default
# 7700) accepts connections and prints the hub's pid on stdout; clients then use
# tcpq://127.0.0.1:PORT. Stop it with: kill PID.
#   default  dempref-hub --listen 127.0.0.1:PORT (hub/tcpq_hub.hpp; --hub PATH, else
#            $DEMPREF_BUILD_DIR/hub/dempref-hub, else build/hub/dempref-hub)
#   --java   LCM's own hub, java -cp lcm.jar lcm.lcm.TCPService PORT. It listens on every address
#            (new ServerSocket(port) binds 0.0.0.0), so it only runs inside a private namespace
#            made by private-net.sh or three-hosts.sh, where nothing outside can reach it; the
#            clients must run in the same namespace, e.g.
#   scripts/netns/private-net.sh bash -c 'pid=$(scripts/netns/tcp-hub.sh --java 7700); ...; kill $pid'
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"

log=""
port=7700
java=0
hub_bin="${DEMPREF_BUILD_DIR:-$repo/build}/hub/dempref-hub"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --java) java=1; shift ;;
    --hub) [[ $# -ge 2 ]] || dempref_die "--hub needs a path"; hub_bin="$2"; shift 2 ;;
    --log) [[ $# -ge 2 ]] || dempref_die "--log needs a file"; log="$2"; shift 2 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    *) port="$1"; shift ;;
  esac
done
[[ "$port" =~ ^[0-9]+$ && "$port" -ge 1024 && "$port" -le 65535 ]] || dempref_die "port $port: need 1024..65535"
[[ -n "$log" ]] || log="${TMPDIR:-/tmp}/dempref-tcp-hub-$$.log"

# Detached from our stdout so that $(tcp-hub.sh) returns once the pid is printed.
if [[ "$java" == 1 ]]; then
  dempref_in_private_netns || dempref_die "TCPService binds 0.0.0.0: run this inside scripts/netns/private-net.sh (or on a three-hosts.sh host)"
  lcm_jar="$(pkg-config --variable=classpath lcm-java 2>/dev/null || true)"
  [[ -n "$lcm_jar" ]] || lcm_jar=/usr/share/java/lcm.jar
  [[ -f "$lcm_jar" ]] || dempref_die "lcm.jar not found ($lcm_jar): install liblcm-java"
  java_bin="${JAVA:-java}"
  command -v "$java_bin" >/dev/null || dempref_die "java not found: install default-jdk-headless"
  "$java_bin" -cp "$lcm_jar" lcm.lcm.TCPService "$port" </dev/null >"$log" 2>&1 &
else
  [[ -x "$hub_bin" ]] || dempref_die "$hub_bin not found: build the project (scripts/build.sh) or give --hub PATH"
  "$hub_bin" --listen "127.0.0.1:$port" </dev/null >"$log" 2>&1 &
fi
pid=$!
for _ in $(seq 1 100); do
  if ! kill -0 "$pid" 2>/dev/null; then
    echo "tcp-hub.sh: the hub exited early; its log ($log):" >&2
    cat "$log" >&2
    exit 1
  fi
  if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
    echo "$pid"
    exit 0
  fi
  sleep 0.1
done
kill "$pid" 2>/dev/null || true
dempref_die "the hub did not accept on 127.0.0.1:$port within 10 s (log: $log)"
