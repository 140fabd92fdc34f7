#!/usr/bin/env bash
# bench-scaling.sh [OPTIONS]
#
# The coordinator against 1..64 SIMULATED workers (docs/scaling.md): for each domain, transport
# and worker count, one distributed session on simulated hosts (scripts/netns/three-hosts.sh -n H):
# the coordinator (and its in-process simulated person, no speculation) on host 1, the workers
# (dempref-worker --simulate-start-seconds DOMAIN, 1 thread each) spread round-robin over hosts
# 2..H, H = 1 + min(workers, --max-hosts - 1). udpm runs over the bridge (ttl=1); tcpq runs every
# process on host 1 through a hub (scripts/netns/tcp-hub.sh: tcpq = dempref-hub, tcpq-java = LCM's
# TCPService), because tcpq may only reach 127.0.0.1 here. Every query has --starts-per-worker x
# workers starts (default 4: each worker pulls about four, so the pull round trips and the tail
# of the last start both show).
# The first --warmup queries (default 1) are left out: each simulated worker computes its one real
# start there (the coordinator takes a start back as overdue only after 600 s, so that those real
# starts, all at once on few cores, are not run again in-process). Writes OUT/scaling.csv (one row per session: query latency p50/p95, the ideal
# = total start time / workers + the measured fixed costs, efficiency = ideal / actual, the
# coordinator's CPU per query by activity, its bus messages and bytes per query), OUT/scaling.png
# (latency and efficiency against workers, "SIMULATED workers" in the title) and every session's
# logs and coordinator.json under OUT/DOMAIN-TRANSPORT-W/.
# Options:
#   --workers "1 2 4 8 16 32 64"   worker counts        --domains "driver fetch"   domains
#   --transports "udpm tcpq"       transports (tcpq-java: LCM's TCPService as the hub)
#   --max-hosts N (default 17: 16 worker hosts)         --starts-per-worker K (default 4)
#   --warmup N (default 1)         --timeout S per session (default 1800)
#   --samples N (default the config's posterior samples)
#   --build DIR (default build/)   --out DIR (default a new folder under /tmp, printed)
#   --quick                        1, 2 and 8 workers, 2 queries, driver, at most 4 hosts (smoke run)
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/.." && pwd)"
# shellcheck source=netns/common.sh
source "$here/netns/common.sh"

workers_list="1 2 4 8 16 32 64"
domains="driver fetch"
transports="udpm tcpq"
queries=10
max_hosts=17
per_worker=4
warmup=1
timeout=1800
samples=""
build="$repo/build"
out=""
one=""  # inner mode: DOMAIN TRANSPORT WORKERS, run on the hosts of three-hosts.sh
while [[ $# -gt 0 ]]; do
  case "$1" in
    --workers) workers_list="$2"; shift 2 ;;
    --domains) domains="$2"; shift 2 ;;
    --transports) transports="$2"; shift 2 ;;
    --queries) queries="$2"; shift 2 ;;
    --max-hosts) max_hosts="$2"; shift 2 ;;
    --starts-per-worker) per_worker="$2"; shift 2 ;;
    --warmup) warmup="$2"; shift 2 ;;
    --timeout) timeout="$2"; shift 2 ;;
    --samples) samples="$2"; shift 2 ;;
    --build) build="$(readlink -f "$2")"; shift 2 ;;
    --out) mkdir -p "$2"; out="$(readlink -f "$2")"; shift 2 ;;
    --quick) workers_list="1 2 8"; queries=2; domains=driver; max_hosts=4; shift ;;
    --one) one="$2 $3 $4"; shift 4 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    *) dempref_die "unknown option $1 (see --help)" ;;
  esac
done
for n in $queries $max_hosts $per_worker $timeout; do
  [[ "$n" =~ ^[0-9]+$ && "$n" -ge 1 ]] || dempref_die "'$n': need a positive number"
done
[[ "$warmup" =~ ^[0-9]+$ ]] || dempref_die "--warmup $warmup: need a number"
[[ -z "$samples" || "$samples" =~ ^[0-9]+$ ]] || dempref_die "--samples $samples: need a number"
sample_flags=()
[[ -z "$samples" ]] || sample_flags=(--samples "$samples")
[[ "$max_hosts" -ge 2 && "$max_hosts" -le 200 ]] || dempref_die "--max-hosts $max_hosts: need 2..200"
for w in $workers_list; do
  [[ "$w" =~ ^[0-9]+$ && "$w" -ge 1 && "$w" -le 256 ]] || dempref_die "--workers: '$w' is not in 1..256"
done
for t in $transports; do
  [[ "$t" == udpm || "$t" == tcpq || "$t" == tcpq-java ]] ||
    dempref_die "--transports: '$t' is not udpm, tcpq or tcpq-java"
done
for d in $domains; do
  [[ -f "$repo/configs/$d.json" ]] || dempref_die "--domains: no configs/$d.json"
done
for b in coordinator/dempref-coordinator workers/dempref-worker tools/dempref; do
  [[ -x "$build/$b" ]] || dempref_die "$build/$b is not built (scripts/build.sh)"
done

if [[ -z "$one" ]]; then
  [[ "$(id -u)" -eq 0 ]] || dempref_die "ip netns needs root"
  [[ -n "$out" ]] || out="$(mktemp -d /tmp/dempref-scaling.XXXXXX)"
  echo "bench-scaling.sh: SIMULATED workers; results in $out (load: $(cut -d' ' -f1-3 /proc/loadavg))"
  failed=0
  for d in $domains; do
    for t in $transports; do
      for w in $workers_list; do
        hosts=$((1 + (w < max_hosts - 1 ? w : max_hosts - 1)))
        [[ "$t" == udpm ]] || hosts=1
        dir="$out/$d-$t-$w"
        mkdir -p "$dir"
        echo "  $d $t: $w SIMULATED worker(s) on $hosts host(s), $((per_worker * w)) starts a query"
        if ! "$here/netns/three-hosts.sh" -n "$hosts" -- "$here/bench-scaling.sh" \
            --queries "$queries" --warmup "$warmup" --starts-per-worker "$per_worker" \
            --max-hosts "$max_hosts" --timeout "$timeout" --build "$build" --out "$dir" \
            ${sample_flags[@]+"${sample_flags[@]}"} \
            --one "$d" "$t" "$w"; then
          echo "    FAILED (logs: $dir)" >&2
          failed=1
        fi
        echo "$hosts" >"$dir/hosts"
      done
    done
  done
  /usr/bin/python3 "$here/plot_scaling.py" --warmup "$warmup" "$out" "$out/scaling.csv" "$out/scaling.png"
  echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
  exit "$failed"
fi

# Inner mode: on the bridge of three-hosts.sh.
read -r domain transport workers <<<"$one"
[[ -n "${DEMPREF_ON_HOST:-}" ]] || dempref_die "--one runs under scripts/netns/three-hosts.sh"
read -r -a hosts <<<"$DEMPREF_HOSTS"
on_host() {
  local k="$1" name="${hosts[$(($1 - 1))]}"
  shift
  DEMPREF_NETNS="$(ip netns exec "$name" readlink /proc/self/ns/net)" DEMPREF_HOST_INDEX="$k" \
    exec nsenter --net="/run/netns/$name" -- "$@"
}
"$build/tools/dempref" keygen "$out/session.key" >/dev/null
export DEMPREF_KEY_FILE="$out/session.key"
hub=""
if [[ "$transport" == tcpq* ]]; then
  hub_kind=(--hub "$build/hub/dempref-hub")
  [[ "$transport" == tcpq ]] || hub_kind=(--java)
  hub="$( (on_host 1 "$here/netns/tcp-hub.sh" "${hub_kind[@]}" --log "$out/hub.log" 7700) )"
  url="tcpq://127.0.0.1:7700"
else
  url='udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304'
fi
pids=()
for ((i = 1; i <= workers; i++)); do
  k=1
  [[ "$transport" == tcpq* || ${#hosts[@]} -lt 2 ]] || k=$((2 + (i - 1) % (${#hosts[@]} - 1)))
  on_host "$k" "$build/workers/dempref-worker" --id "w$i" --host "host$k" --threads 1 \
    --url "$url" --simulate-start-seconds "$domain" --seed "$i" --log-level warn \
    --stats "$out/w$i.json" >"$out/w$i.log" 2>&1 &
  pids+=($!)
done
# --grant-timeout: in the warm-up every worker runs its one real start at once on the machine's few
# cores (64 Fetch starts on 2 cores: about 32 s each); the automatic 5 s would take them back as
# overdue and run the query in-process. After the warm-up no start is held that long.
on_host 1 "$build/coordinator/dempref-coordinator" -c "$repo/configs/$domain.json" \
  --grant-timeout 600 \
  --queries "$((queries + warmup))" --starts "$((per_worker * workers))" --seed 0 --url "$url" \
  --wait-workers "$workers" --wait-seconds 300 --interface simulated \
  ${sample_flags[@]+"${sample_flags[@]}"} \
  --result "$out/coordinator.json" >"$out/coordinator.log" 2>&1 &
coordinator=$!
# Not a verdict by time: a session that never ends is stopped (its result then says so).
( end=$((SECONDS + timeout))
  while kill -0 "$coordinator" 2>/dev/null; do
    if [[ "$SECONDS" -ge "$end" ]]; then kill -TERM "$coordinator" 2>/dev/null; break; fi
    sleep 1
  done ) &
watchdog=$!
status=0
wait "$coordinator" || status=$?
wait "$watchdog" 2>/dev/null || true
for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
[[ -z "$hub" ]] || kill "$hub" 2>/dev/null || true
printf '%s\n' "$domain" "$transport" "$workers" "$((per_worker * workers))" >"$out/session"
exit "$status"
