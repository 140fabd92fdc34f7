#!/usr/bin/env bash
# launch.sh [OPTIONS] [-- COORDINATOR ARGS...]
#
# Starts a whole distributed session on this machine: a coordinator, N workers and an interface,
# by default inside a private network namespace of its own (scripts/netns/private-net.sh), so LCM's
# multicast never leaves the machine. Waits for the coordinator, then stops the others by pid
# (also on Ctrl-C / TERM) and returns the coordinator's exit status.
#
#   --workers N         workers to start (default 2)
#   --threads T         optimisation threads per worker (default 1)
#   --interface KIND    simulated (dempref-human, default), terminal (dempref-terminal on this
#                       terminal; the coordinator's output then goes to OUT/coordinator.out), web
#                       (dempref-web: prints the URL to open; its HTTP socket is bound in the
#                       namespace the launcher started in, so a browser here reaches it on
#                       127.0.0.1 while the session's LCM stays in its private namespace) or none
#   --web-args "A"      extra arguments of dempref-web (e.g. "--listen 127.0.0.1:0" for any port)
#   --demonstrate       with --interface web: the person first demonstrates in the page; the
#                       coordinator starts once they are done, from OUT/demonstrations.json
#                       (every take is kept in OUT/demonstrations.json.takes.json)
#   --human-args "A"    extra arguments of dempref-human (e.g. "--human noisy --seed 3")
#   --worker-args "A"   extra arguments of every dempref-worker
#   --log FILE          record every message of the session with lcm-logger (replay with lcm-logplayer)
#   --url URL           LCM URL (default udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304)
#   --build DIR         where the executables were built (default $DEMPREF_BUILD_DIR, else build/)
#   --out DIR           logs and --stats/--result files of every process (default: a new temp folder)
#   --no-netns          run in the current network namespace (a tcpq:// URL, or already in one)
#   --key-file FILE     the deployment key every process signs and checks messages with (default
#                       $DEMPREF_KEY_FILE, else a fresh key for this session: OUT/session.key)
#   --insecure          run every process without a key (unauthenticated messages)
#
# Coordinator arguments after -- (e.g. --queries 5 --samples 10000 --domain driver); the launcher
# adds --wait-workers N and --result OUT/coordinator.json.
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/.." && pwd)"
# shellcheck source=netns/common.sh
source "$here/netns/common.sh"

workers=2
threads=1
interface=simulated
human_args=""
web_args=""
demonstrate=0
worker_args=""
log=""
url="udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
build="${DEMPREF_BUILD_DIR:-$repo/build}"
out=""
netns=1
key_file=""
insecure=0
original_args=("$@")
while [[ $# -gt 0 ]]; do
  case "$1" in
    --workers) [[ $# -ge 2 ]] || dempref_die "--workers needs a number"; workers="$2"; shift 2 ;;
    --threads) [[ $# -ge 2 ]] || dempref_die "--threads needs a number"; threads="$2"; shift 2 ;;
    --interface) [[ $# -ge 2 ]] || dempref_die "--interface needs simulated|terminal|web|none"; interface="$2"; shift 2 ;;
    --demonstrate) demonstrate=1; shift ;;
    --web-args) [[ $# -ge 2 ]] || dempref_die "--web-args needs a value"; web_args="$2"; shift 2 ;;
    --human-args) [[ $# -ge 2 ]] || dempref_die "--human-args needs a value"; human_args="$2"; shift 2 ;;
    --worker-args) [[ $# -ge 2 ]] || dempref_die "--worker-args needs a value"; worker_args="$2"; shift 2 ;;
    --log) [[ $# -ge 2 ]] || dempref_die "--log needs a file"; log="$2"; shift 2 ;;
    --url) [[ $# -ge 2 ]] || dempref_die "--url needs a URL"; url="$2"; shift 2 ;;
    --build) [[ $# -ge 2 ]] || dempref_die "--build needs a folder"; build="$2"; shift 2 ;;
    --out) [[ $# -ge 2 ]] || dempref_die "--out needs a folder"; out="$2"; shift 2 ;;
    --no-netns) netns=0; shift ;;
    --key-file) [[ $# -ge 2 ]] || dempref_die "--key-file needs a file"; key_file="$2"; shift 2 ;;
    --insecure) insecure=1; shift ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    --) shift; break ;;
    *) dempref_die "unknown argument '$1' (see --help)" ;;
  esac
done
coordinator_args=("$@")
[[ "$workers" =~ ^[0-9]+$ ]] || dempref_die "--workers $workers: need a number >= 0"
[[ "$threads" =~ ^[0-9]+$ && "$threads" -ge 1 ]] || dempref_die "--threads $threads: need a number >= 1"
[[ "$interface" == simulated || "$interface" == terminal || "$interface" == web || "$interface" == none ]] ||
  dempref_die "--interface $interface: need simulated, terminal, web or none"

[[ $demonstrate -eq 0 || "$interface" == web ]] || dempref_die "--demonstrate needs --interface web"
[[ $insecure -eq 0 || -z "$key_file" ]] || dempref_die "--key-file and --insecure contradict each other"

# The session's key, exported as DEMPREF_KEY_FILE (every process reads it when it has no --key-file):
# --key-file, else $DEMPREF_KEY_FILE, else a fresh one in $out; with --insecure, none (auth_args).
auth_args=()
setup_key() {
  if [[ $insecure -eq 1 ]]; then
    unset DEMPREF_KEY_FILE
    auth_args=(--insecure)
    echo "launch.sh: no key (--insecure): messages are not authenticated" >&2
    return
  fi
  [[ -n "$key_file" ]] || key_file="${DEMPREF_KEY_FILE:-}"
  if [[ -z "$key_file" ]]; then
    key_file="$out/session.key"
    rm -f "$key_file"
    "$build/tools/dempref" keygen "$key_file" 2>/dev/null ||
      dempref_die "could not write a session key with $build/tools/dempref keygen $key_file"
  fi
  key_file="$(readlink -f "$key_file")"
  export DEMPREF_KEY_FILE="$key_file"
}

web="$build/interface/dempref-web"
# dempref-web rolls the options out with the session's domain options: give it the same -c (and
# --domain, for the demonstrations).
web_config=()
for ((k = 0; k + 1 < ${#coordinator_args[@]}; k++)); do
  [[ "${coordinator_args[$k]}" == -c || "${coordinator_args[$k]}" == --config ]] &&
    web_config+=(-c "${coordinator_args[$((k + 1))]}")
  [[ "${coordinator_args[$k]}" == --domain ]] && web_config+=(--domain "${coordinator_args[$((k + 1))]}")
done
# Once the person has demonstrated, dempref-web writes the session JSON the coordinator starts from.
demo_web_args=()
demo_session() { echo "$out/session.json"; }

# Waits until dempref-web (pid $1) wrote its URL to $2 and prints it; dies if it exits first.
announce_web() {
  for _ in $(seq 1 200); do
    if [[ -s "$2" ]]; then
      echo "launch.sh: open $(cat "$2") in a browser" >&2
      return 0
    fi
    kill -0 "$1" 2>/dev/null || break
    sleep 0.05
  done
  tail -n 5 "$out/web.log" >&2 || true
  dempref_die "dempref-web did not start (see $out/web.log)"
}

if [[ $netns -eq 1 ]] && ! dempref_in_private_netns; then
  if [[ "$interface" != web ]]; then
    exec "$here/netns/private-net.sh" "$(readlink -f "${BASH_SOURCE[0]}")" "${original_args[@]}"
  fi
  # --interface web: the session runs in its private namespace (this launcher again, in the
  # background); dempref-web binds its socket here first and then joins that namespace.
  [[ -x "$web" ]] || dempref_die "$web not found: build the project (scripts/build.sh) or pass --build DIR"
  [[ -n "$out" ]] || out="$(mktemp -d "${TMPDIR:-/tmp}/dempref-launch.XXXXXX")"
  mkdir -p "$out"
  rm -f "$out/session.netns" "$out/web.url" "$(demo_session)"
  [[ $demonstrate -eq 1 ]] &&
    demo_web_args=(--demonstrate "$out/demonstrations.json" --session-out "$(demo_session)")
  setup_key  # the inner launcher finds it in DEMPREF_KEY_FILE
  session_pid=""
  web_pid=""
  stop_outside() {
    local rc=$?
    trap - EXIT INT TERM
    [[ -n "$session_pid" ]] && kill -TERM "$session_pid" 2>/dev/null && wait "$session_pid" 2>/dev/null
    [[ -n "$web_pid" ]] && kill -TERM "$web_pid" 2>/dev/null && wait "$web_pid" 2>/dev/null
    exit "$rc"
  }
  trap stop_outside EXIT
  trap 'exit 130' INT
  trap 'exit 143' TERM
  _DEMPREF_WEB_OUTSIDE=1 "$here/netns/private-net.sh" "$(readlink -f "${BASH_SOURCE[0]}")" \
    --out "$out" "${original_args[@]}" &
  session_pid=$!
  # The launcher keeps its pid through private-net.sh's execs; it says when it is inside.
  for _ in $(seq 1 200); do
    [[ -s "$out/session.netns" ]] && break
    kill -0 "$session_pid" 2>/dev/null || break
    sleep 0.05
  done
  [[ -s "$out/session.netns" ]] || dempref_die "the session's namespace did not come up"
  # shellcheck disable=SC2086  # web_args are words on purpose
  LCM_DEFAULT_URL="$url" "$web" "${auth_args[@]}" --netns "/proc/$session_pid/ns/net" --url-file "$out/web.url" \
    --stats "$out/web.json" "${web_config[@]}" "${demo_web_args[@]}" $web_args >"$out/web.out" 2>"$out/web.log" </dev/null &
  web_pid=$!
  announce_web "$web_pid" "$out/web.url"
  if [[ $demonstrate -eq 1 ]]; then
    while kill -0 "$session_pid" 2>/dev/null; do
      kill -0 "$web_pid" 2>/dev/null || [[ -s "$(demo_session)" ]] ||
        dempref_die "dempref-web exited before the person finished demonstrating (see $out/web.log)"
      sleep 0.2
    done
  fi
  status=0
  wait "$session_pid" || status=$?
  session_pid=""
  # dempref-web leaves by itself once its page has shown that the session is done and what the
  # robot does now (with --stay, when stopped).
  wait "$web_pid" 2>/dev/null || true
  web_pid=""
  exit "$status"
fi

coordinator="$build/coordinator/dempref-coordinator"
worker="$build/workers/dempref-worker"
human="$build/interface/dempref-human"
terminal="$build/interface/dempref-terminal"
exes=("$coordinator" "$worker" "$human" "$terminal")
[[ "$interface" == web ]] && exes+=("$web")
for exe in "${exes[@]}"; do
  [[ -x "$exe" ]] || dempref_die "$exe not found: build the project (scripts/build.sh) or pass --build DIR"
done
if [[ -n "$log" ]]; then
  command -v lcm-logger >/dev/null || dempref_die "lcm-logger not found: install liblcm-bin"
  log="$(readlink -f "$log" 2>/dev/null || echo "$log")"
fi
[[ -n "$out" ]] || out="$(mktemp -d "${TMPDIR:-/tmp}/dempref-launch.XXXXXX")"
mkdir -p "$out"
export LCM_DEFAULT_URL="$url"
setup_key

pids=()            # workers and the interface, stopped when the coordinator is done
logger_pid=""
coordinator_pid=""
stop_all() {
  local rc=$? pid
  trap - EXIT INT TERM
  if [[ -n "$coordinator_pid" ]] && kill -0 "$coordinator_pid" 2>/dev/null; then
    kill -TERM "$coordinator_pid" 2>/dev/null || true
    wait "$coordinator_pid" 2>/dev/null || true
  fi
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for _ in $(seq 1 50); do
    local alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [[ $alive -eq 0 ]] && break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  if [[ -n "$logger_pid" ]]; then
    # lcm-logger flushes and closes the log on SIGINT.
    kill -INT "$logger_pid" 2>/dev/null || true
    wait "$logger_pid" 2>/dev/null || true
  fi
  exit "$rc"
}
trap stop_all EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

echo "launch.sh: $workers worker(s), interface $interface, LCM $url; logs in $out" >&2
[[ $insecure -eq 1 ]] || echo "launch.sh: messages signed with the key $key_file" >&2
if [[ -n "$log" ]]; then
  lcm-logger --lcm-url="$url" -f "$log" >"$out/lcm-logger.log" 2>&1 &
  logger_pid=$!
  sleep 0.3
  kill -0 "$logger_pid" 2>/dev/null || dempref_die "lcm-logger did not start (see $out/lcm-logger.log)"
  echo "launch.sh: recording every message to $log" >&2
fi
for ((k = 1; k <= workers; k++)); do
  # shellcheck disable=SC2086  # worker_args are words on purpose
  "$worker" "${auth_args[@]}" --id "worker-$k" --threads "$threads" --stats "$out/worker-$k.json" $worker_args \
    2>"$out/worker-$k.log" &
  pids+=("$!")
done
coordinator_out=""  # empty: our own stdout
interface_pid=""
case "$interface" in
  simulated)
    # shellcheck disable=SC2086
    "$human" "${auth_args[@]}" --stats "$out/human.json" $human_args 2>"$out/human.log" &
    pids+=("$!")
    interface_pid=$!
    ;;
  terminal)
    "$terminal" "${auth_args[@]}" --stats "$out/terminal.json" 0<&0 2>"$out/terminal.log" &
    pids+=("$!")
    interface_pid=$!
    coordinator_out="$out/coordinator.out"
    echo "launch.sh: the coordinator's output goes to $coordinator_out" >&2
    ;;
  web)
    if [[ -n "${_DEMPREF_WEB_OUTSIDE:-}" ]]; then
      # The outer launcher starts dempref-web outside and joins it to this namespace.
      unset _DEMPREF_WEB_OUTSIDE
      echo "$DEMPREF_NETNS" >"$out/session.netns"
    else
      rm -f "$out/web.url" "$(demo_session)"
      [[ $demonstrate -eq 1 ]] &&
        demo_web_args=(--demonstrate "$out/demonstrations.json" --session-out "$(demo_session)")
      # shellcheck disable=SC2086
      "$web" "${auth_args[@]}" --url-file "$out/web.url" --stats "$out/web.json" "${web_config[@]}" \
        "${demo_web_args[@]}" $web_args >"$out/web.out" 2>"$out/web.log" </dev/null &
      pids+=("$!")
      interface_pid=$!
      announce_web "$interface_pid" "$out/web.url"
    fi
    ;;
esac
if [[ $demonstrate -eq 1 ]]; then
  # The coordinator starts from the person's demonstrations: the session JSON dempref-web writes
  # (the given -c with demonstrations_path) replaces the given -c.
  echo "launch.sh: waiting for the person's demonstrations (the page's demonstration view)" >&2
  until [[ -s "$(demo_session)" ]]; do sleep 0.2; done
  given=("${coordinator_args[@]}")
  coordinator_args=(-c "$(demo_session)")
  for ((k = 0; k < ${#given[@]}; k++)); do
    if [[ "${given[$k]}" == -c || "${given[$k]}" == --config ]]; then
      k=$((k + 1))
    else
      coordinator_args+=("${given[$k]}")
    fi
  done
  echo "launch.sh: starting the session from $out/demonstrations.json" >&2
fi
# In the background, so a TERM to this script stops everything at once (bash runs traps only
# between foreground commands).
if [[ -n "$coordinator_out" ]]; then
  "$coordinator" "${auth_args[@]}" --wait-workers "$workers" --result "$out/coordinator.json" "${coordinator_args[@]}" \
    >"$coordinator_out" 2>"$out/coordinator.log" </dev/null &
else
  "$coordinator" "${auth_args[@]}" --wait-workers "$workers" --result "$out/coordinator.json" "${coordinator_args[@]}" \
    2>"$out/coordinator.log" </dev/null &
fi
coordinator_pid=$!
status=0
wait "$coordinator_pid" || status=$?
coordinator_pid=""
# The interface leaves by itself once the session is done; give it a moment to do so (dempref-web
# once it has shown what the robot does now).
if [[ "$interface" == web && -n "$interface_pid" ]]; then
  wait "$interface_pid" 2>/dev/null || true
elif [[ -n "$interface_pid" ]]; then
  for _ in $(seq 1 30); do kill -0 "$interface_pid" 2>/dev/null || break; sleep 0.1; done
fi
echo "launch.sh: coordinator exited with status $status; result in $out/coordinator.json" >&2
exit "$status"
