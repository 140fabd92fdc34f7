#!/usr/bin/env bash
# faults.sh [OPTIONS] CONDITION
#
# One whole distributed session under a fault, on three simulated hosts (three-hosts.sh): the
# coordinator and the simulated person on host 1, a worker (1 thread) on each of hosts 2 and 3,
# over udpm ttl=1, every message signed with one fresh key. Prints one line: queries completed /
# expected, answers counted once, m per query equal to the in-process session (dempref simulate,
# same config and seed) yes/no, and the person's wait p50/p95/max (query 1: its generation; every
# later query: from its predecessor's answer to its publication, which the speculative next query
# may have made ahead); writes OUT/summary.json. Exit status 0 when every query came, every answer
# was counted once and every m is identical (and, for kill, every kill was made); 1 otherwise.
#
# Faults are set off by events (a line in the coordinator's or a worker's log); the verdict is
# the session's result, never a duration.
#   none        no fault
#   loss:P      P % of the LCM port's UDP datagrams dropped at random on every host
#               (nft numgen random on an input hook in each host's namespace)
#   burst       every host drops all LCM datagrams for 2 s from request 2 on, then heals
#   cutoff      host 3 (a worker) drops everything in and out for 10 s from request 2 on
#   kill        worker 3 killed with kill -9 N times (--kills, default 20), each at a random
#               moment 0-0.3 s after it begins a start, and restarted (same --id) each time
#   stop        worker 3 SIGSTOPped at request 2 and never continued
#   stop-cont   worker 3 SIGSTOPped at request 2 and SIGCONTed at request 5
#   slow        worker 3 is 10x slower (--slowdown 10)
#   clock       worker 3's wall clock 32 s ahead, worker 2's 2 s behind; coordinator --deadline 30
#               (also fails unless worker 3 ran starts and no query hit the deadline)
# Options:
#   -c FILE       session config (default configs/driver.json); --queries N (default 15);
#   --samples N   posterior samples (default the config's); --seed S (default 0);
#   --kills N     kills of the kill condition (default 20); --build DIR (default build/);
#   --out DIR     logs, stats and summary.json (default a new temporary folder, removed if it passed)
#   --timeout S   a session still running after S seconds is stopped and fails (default 600)
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"

config="$repo/configs/driver.json"
queries=15
samples=""
seed=0
kills=20
timeout=600
build="$repo/build"
out=""
condition=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    -c) config="$(readlink -f "$2")"; shift 2 ;;
    --queries) queries="$2"; shift 2 ;;
    --samples) samples="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --kills) kills="$2"; shift 2 ;;
    --timeout) timeout="$2"; shift 2 ;;
    --build) build="$(readlink -f "$2")"; shift 2 ;;
    --out) mkdir -p "$2"; out="$(readlink -f "$2")"; shift 2 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    -*) dempref_die "unknown option $1 (see --help)" ;;
    *) [[ -z "$condition" ]] || dempref_die "one condition only (got $condition and $1)"; condition="$1"; shift ;;
  esac
done
[[ -n "$condition" ]] || { dempref_usage "${BASH_SOURCE[0]}" >&2; exit 2; }
case "$condition" in
  none|burst|cutoff|kill|stop|stop-cont|slow|clock) ;;
  loss:*) [[ "${condition#loss:}" =~ ^[0-9]+$ && "${condition#loss:}" -le 100 ]] || dempref_die "$condition: need loss:P with P in 0..100" ;;
  *) dempref_die "unknown condition '$condition' (see --help)" ;;
esac
[[ -f "$config" ]] || dempref_die "-c $config: no such file"
[[ "$queries" =~ ^[0-9]+$ && "$queries" -ge 1 ]] || dempref_die "--queries $queries: need a positive number"
[[ -z "$samples" || "$samples" =~ ^[0-9]+$ ]] || dempref_die "--samples $samples: need a number"
[[ "$seed" =~ ^[0-9]+$ ]] || dempref_die "--seed $seed: need a number"
[[ "$kills" =~ ^[0-9]+$ ]] || dempref_die "--kills $kills: need a number"
[[ "$timeout" =~ ^[0-9]+$ && "$timeout" -ge 1 ]] || dempref_die "--timeout $timeout: need a positive number"
for b in coordinator/dempref-coordinator workers/dempref-worker interface/dempref-human tools/dempref; do
  [[ -x "$build/$b" ]] || dempref_die "$build/$b is not built (scripts/build.sh)"
done
command -v nft >/dev/null || dempref_die "nft is missing (scripts/install-deps.sh installs nftables)"
[[ "$(id -u)" -eq 0 ]] || { echo "faults.sh: ip netns needs root: skipped" >&2; exit 77; }

if [[ -z "${DEMPREF_ON_HOST:-}" ]]; then
  # A folder of our own is removed when the session passed (a failed one keeps its logs).
  own_out=""
  [[ -n "$out" ]] || { out="$(mktemp -d /tmp/dempref-faults.XXXXXX)"; own_out=1; }
  args=(-c "$config" --queries "$queries" --seed "$seed" --kills "$kills" --timeout "$timeout"
        --build "$build" --out "$out")
  [[ -z "$samples" ]] || args+=(--samples "$samples")
  rc=0
  "$here/three-hosts.sh" -n 3 -- "$here/faults.sh" "${args[@]}" "$condition" || rc=$?
  [[ "$rc" -ne 0 || -z "$own_out" ]] || rm -rf "$out"
  exit "$rc"
fi

# On the bridge from here on (the outer namespace of three-hosts.sh).
read -r -a hosts <<< "$DEMPREF_HOSTS"
# Runs PROG on host K as this shell's child with PROG's own pid (nsenter execs it; ip netns exec
# would stay its parent, and kill -9 or SIGSTOP must reach the program itself).
on_host() {
  local k="$1" name="${hosts[$(($1 - 1))]}"
  shift
  DEMPREF_NETNS="$(ip netns exec "$name" readlink /proc/self/ns/net)" DEMPREF_HOST_INDEX="$k" \
    exec nsenter --net="/run/netns/$name" -- "$@"
}
nft_on() { local k="$1"; shift; ip netns exec "${hosts[$((k - 1))]}" nft "$@"; }
url='udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304'
session_flags=(-c "$config" --queries "$queries" --seed "$seed")
[[ -z "$samples" ]] || session_flags+=(--samples "$samples")
domain="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("domain","driver"))' "$config")"

# The in-process session the distributed one must reproduce, once per config (kept in the build).
ref_dir="$build/faults-reference"
mkdir -p "$ref_dir"
ref_key="$(printf '%s\n' "$(cat "$config")" "${session_flags[*]:2}" | sha256sum | cut -c1-16)"
reference="$ref_dir/$(basename "$config" .json)-$ref_key.json"
if [[ ! -f "$reference" ]]; then
  "$build/tools/dempref" simulate "${session_flags[@]}" --result "$reference.tmp.$$" >"$out/reference.log" 2>&1
  mv "$reference.tmp.$$" "$reference"
fi

"$build/tools/dempref" keygen "$out/session.key" >/dev/null
export DEMPREF_KEY_FILE="$out/session.key"

for k in 1 2 3; do
  nft_on "$k" add table inet dpfault
  nft_on "$k" add chain inet dpfault in '{ type filter hook input priority 0; policy accept; }'
  nft_on "$k" add chain inet dpfault out '{ type filter hook output priority 0; policy accept; }'
done
if [[ "$condition" == loss:* ]]; then
  for k in 1 2 3; do
    nft_on "$k" add rule inet dpfault in udp dport 7667 numgen random mod 100 '<' "${condition#loss:}" drop
  done
fi

coordinator_flags=("${session_flags[@]}" --url "$url" --wait-workers 2 --result "$out/coordinator.json")
w2_flags=()
w3_flags=()
human_flags=()
case "$condition" in
  slow) w3_flags=(--slowdown 10) ;;
  clock) coordinator_flags+=(--deadline 30); w2_flags=(--test-clock-offset -2); w3_flags=(--test-clock-offset 32) ;;
  # All N kills must fall in the session, whatever the machine's speed: the person thinks 1 s a
  # query (on a quiet machine 20 kill cycles fit in 15 queries) and holds the last answer until
  # the kills are done (the ones that come to that are made on an idle worker).
  kill) human_flags=(--think 1 --hold "$queries" --release "$out/release") ;;
esac

worker_pid=""
start_worker() {  # K LOG [FLAGS...]: the pid goes to worker_pid (a child of this shell)
  local k="$1" log="$2"
  shift 2
  on_host "$k" "$build/workers/dempref-worker" --id "w$k" --host "host$k" --threads 1 --url "$url" \
    --stats "$out/w$k.json" "$@" >>"$log" 2>&1 &
  worker_pid=$!
}
start_worker 2 "$out/w2.log" ${w2_flags[@]+"${w2_flags[@]}"}
w2=$worker_pid
start_worker 3 "$out/w3.log" ${w3_flags[@]+"${w3_flags[@]}"}
w3=$worker_pid
on_host 1 "$build/interface/dempref-human" --domain "$domain" --url "$url" --stats "$out/human.json" \
  ${human_flags[@]+"${human_flags[@]}"} >"$out/human.log" 2>&1 &
human=$!
started=$(date +%s.%N)
on_host 1 "$build/coordinator/dempref-coordinator" "${coordinator_flags[@]}" >"$out/coordinator.log" 2>&1 &
coordinator=$!
# Not a verdict by time: a session that never ends is stopped (its result then says so).
(
  end=$((SECONDS + timeout))
  while kill -0 "$coordinator" 2>/dev/null; do
    if [[ "$SECONDS" -ge "$end" ]]; then
      echo "faults.sh: still running after $timeout s: stopping the coordinator" >&2
      kill -TERM "$coordinator" 2>/dev/null
      break
    fi
    sleep 1
  done
) &
watchdog=$!

running() { kill -0 "$coordinator" 2>/dev/null; }
# Waits until FILE has a line matching the extended regex PATTERN; false when the session ended first.
wait_for_line() {
  until grep -qE "$2" "$1" 2>/dev/null; do
    running || return 1
    sleep 0.05
  done
}
at_request() { wait_for_line "$out/coordinator.log" "coordinator: request $1 \\("; }
random_pause() { sleep "$(awk -v r="$RANDOM" -v max="$1" 'BEGIN { printf "%.3f", r / 32767 * max }')"; }

kills_done=0
fault_note=""
case "$condition" in
  burst)
    if at_request 2; then
      for k in 1 2 3; do nft_on "$k" add rule inet dpfault in udp dport 7667 drop; done
      sleep 2
      for k in 1 2 3; do nft_on "$k" flush chain inet dpfault in; done
      fault_note="all LCM traffic dropped for 2 s at request 2"
    fi ;;
  cutoff)
    if at_request 2; then
      nft_on 3 add rule inet dpfault in drop
      nft_on 3 add rule inet dpfault out drop
      sleep 10
      nft_on 3 flush chain inet dpfault in
      nft_on 3 flush chain inet dpfault out
      fault_note="host 3 cut off for 10 s at request 2"
    fi ;;
  kill)
    RANDOM=$((seed + 1))
    log="$out/w3.log"
    kills_idle=0
    while [[ "$kills_done" -lt "$kills" ]]; do
      until grep -qE ' start [0-9]+ begun' "$log" 2>/dev/null; do
        running || break 2
        if grep -q ' held until ' "$out/human.log"; then kills_idle=$((kills_idle + 1)); break; fi
        sleep 0.05
      done
      random_pause 0.3
      kill -KILL "$w3" 2>/dev/null || true
      wait "$w3" 2>/dev/null || true
      kills_done=$((kills_done + 1))
      log="$out/w3-restart$kills_done.log"
      start_worker 3 "$log"
      w3=$worker_pid
    done
    touch "$out/release"
    fault_note="worker 3 killed $kills_done times ($kills_idle while the last query was held)" ;;
  stop|stop-cont)
    if at_request 2; then
      kill -STOP "$w3"
      fault_note="worker 3 stopped at request 2"
      if [[ "$condition" == stop-cont ]] && at_request 5; then
        kill -CONT "$w3"
        fault_note="$fault_note, continued at request 5"
      fi
    fi ;;
esac

status=0
wait "$coordinator" || status=$?
ended=$(date +%s.%N)
wait "$watchdog" 2>/dev/null || true
kill -CONT "$w3" 2>/dev/null || true
for pid in "$w2" "$w3" "$human"; do kill -TERM "$pid" 2>/dev/null || true; done
for pid in "$w2" "$w3" "$human"; do wait "$pid" 2>/dev/null || true; done

python3 - "$out" "$reference" "$condition" "$queries" "$status" "$kills_done" "$kills" \
  "$fault_note" "$started" "$ended" <<'EOF'
import json, math, os, re, sys
out, reference, condition, queries, status, kills_done, kills, note, started, ended = sys.argv[1:]
queries, status, kills_done, kills = int(queries), int(status), int(kills_done), int(kills)
ref = [r["m"] for r in json.load(open(reference))["records"]]
try:
    result = json.load(open(os.path.join(out, "coordinator.json")))
except (OSError, ValueError) as e:
    result = {"records": [], "error": f"no coordinator.json: {e}"}
records = result.get("records", [])
completed = max(0, len(records) - 1)
if not records:  # stopped without a result: count the queries its log says were generated
    log = open(os.path.join(out, "coordinator.log"), errors="replace").read()
    completed = len(re.findall(r"coordinator: request [0-9]+ done", log))
m = [r["m"] for r in records]
m_same = len(m) == len(ref) and all(abs(a - b) <= 1e-12 for a, b in zip(m, ref))
answers = result.get("answers", {})
accepted = answers.get("answers_accepted", 0)
answered = sum(1 for r in records[1:] if r.get("answer"))
answers_once = accepted == completed == answered
generator = result.get("generator", {})
# What the person waits: the first query's generation, then each answer's wait for the next query
# (a query prepared while the person answered shows at once).
live = generator.get("per_query", [])
lat = sorted(([live[0]["seconds"]] if live else [])
             + answers.get("answer_to_next_query_seconds", []))
speculation = result.get("speculation") or {}
def pct(p):
    if not lat:
        return float("nan")
    return lat[min(len(lat) - 1, max(0, math.ceil(p / 100 * len(lat)) - 1))]
# The clock condition also needs the worker whose clock is ahead to have worked (reading the
# deadline on its own clock it would never pull) and no query to have hit the deadline.
clock_ok = condition != "clock" or (
    generator.get("starts_by_worker", {}).get("w3", 0) > 0
    and not any(q.get("deadline_hit") for q in generator.get("per_query", [])))
ok = (status == 0 and result.get("completed", False) and completed == queries and answers_once
      and m_same and (condition != "kill" or kills_done == kills) and clock_ok)
summary = {
    "condition": condition, "fault": note, "ok": ok, "coordinator_status": status,
    "queries_completed": completed, "queries_expected": queries,
    "answers_accepted": accepted, "answers_duplicate": answers.get("answers_duplicate", 0),
    "answers_counted_once": answers_once, "m_identical": m_same,
    "latency_p50": pct(50), "latency_p95": pct(95), "latency_max": lat[-1] if lat else float("nan"),
    "session_seconds": float(ended) - float(started),
    "kills": kills_done if condition == "kill" else None,
    "queries_prepared_ahead": sum(
        1 for q in speculation.get("per_query", [])
        if q.get("outcome") == "hit" and q.get("answer_to_next_query_seconds") is not None),
    "starts_by_worker": generator.get("starts_by_worker", {}),
    "regrant_reasons": generator.get("regrant_reasons", {}),
    "starts_in_process": sum(q.get("starts_in_process", 0) for q in generator.get("per_query", [])),
    "error": result.get("error", ""),
}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=1)
print(f"faults {condition}: {'OK' if ok else 'FAILED'}: queries {completed}/{queries}, "
      f"answers counted once {'yes' if answers_once else 'no'} ({accepted} accepted, "
      f"{summary['answers_duplicate']} duplicates acknowledged again), m identical "
      f"{'yes' if m_same else 'no'}, wait p50/p95/max {summary['latency_p50']:.3f}/"
      f"{summary['latency_p95']:.3f}/{summary['latency_max']:.3f} s, session "
      f"{summary['session_seconds']:.1f} s, prepared ahead {summary['queries_prepared_ahead']}, starts {summary['starts_by_worker']}, in-process "
      f"{summary['starts_in_process']}, back in the pool {summary['regrant_reasons']}"
      + (f", {note}" if note else "") + (f"; error: {summary['error']}" if summary["error"] else "")
      + f" (logs: {out})")
sys.exit(0 if ok else 1)
EOF
