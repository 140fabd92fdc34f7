#!/usr/bin/env bash
# bench.sh [--build DIR] [--domain NAME] [--workers "1 2"] [--out DIR] [-- BENCH_SERVICE ARGS...]
#   (e.g. -- -c configs/fetch.json --repeats 5: a session config's domain, demonstrations and budget;
#   without -c, configs/DOMAIN.json is used, DOMAIN driver by default)
#
# Query-latency benchmark of the distributed service, inside a private network namespace: for each
# worker count N it starts N dempref-worker processes (one thread each), runs bench_service --workers
# N (50,000 samples, 3-option ranking queries with IC by default), and stops the workers by pid.
# The first run also times the in-process optimiser (1 and 2 threads, same starts) and the
# paper-style baseline (1 start, finite differences over the whole objective). JSON figures go to
# OUT/bench-N.json (default OUT: a fresh temporary folder, printed).
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/.." && pwd)"
# shellcheck source=netns/common.sh
source "$here/netns/common.sh"

build="${DEMPREF_BUILD_DIR:-$repo/build}"
domain=""
worker_counts="1 2"
out=""
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --workers) worker_counts="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) dempref_die "unknown argument '$1' (see --help)" ;;
  esac
done
has_config=0
for arg in "${extra[@]}"; do
  [[ "$arg" == -c || "$arg" == --config || "$arg" == --config=* ]] && has_config=1
done
if [[ $has_config -eq 0 && -f "$repo/configs/${domain:-driver}.json" ]]; then
  extra=(-c "$repo/configs/${domain:-driver}.json" "${extra[@]}")
fi
if ! dempref_in_private_netns; then
  exec "$here/netns/private-net.sh" "$(readlink -f "${BASH_SOURCE[0]}")" --build "$build" \
    ${domain:+--domain "$domain"} --workers "$worker_counts" ${out:+--out "$out"} -- "${extra[@]}"
fi
worker="$build/workers/dempref-worker"
bench="$build/tools/bench_service"
[[ -x "$worker" && -x "$bench" ]] || dempref_die "build dempref-worker and bench_service in $build first"
[[ -n "$out" ]] || out="$(mktemp -d "${TMPDIR:-/tmp}/dempref-bench.XXXXXX")"
mkdir -p "$out"
export LCM_DEFAULT_URL="${LCM_DEFAULT_URL:-udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304}"
# Signed messages, as in a session: $DEMPREF_KEY_FILE, else a fresh key; --insecure (a
# bench_service argument) runs the workers without one too.
worker_auth=()
for arg in "${extra[@]}"; do [[ "$arg" == --insecure ]] && worker_auth=(--insecure); done
if [[ ${#worker_auth[@]} -eq 0 && -z "${DEMPREF_KEY_FILE:-}" ]]; then
  rm -f "$out/bench.key"
  "$build/tools/dempref" keygen "$out/bench.key" 2>/dev/null || dempref_die "could not write $out/bench.key"
  export DEMPREF_KEY_FILE="$out/bench.key"
fi

pids=()
stop_workers() {
  local pid
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
  pids=()
}
trap stop_workers EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

echo "bench.sh: $(nproc) CPU(s), load $(cut -d' ' -f1-3 /proc/loadavg); figures in $out"
first=1
for n in $worker_counts; do
  for ((k = 1; k <= n; k++)); do
    "$worker" "${worker_auth[@]}" --id "bench-worker-$k" --threads 1 --log-level warn 2>"$out/worker-$n-$k.log" &
    pids+=("$!")
  done
  args=(${domain:+--domain "$domain"} --workers "$n" --json "$out/bench-$n.json" "${extra[@]}")
  # The in-process runs and the baseline do not depend on N: only with the first N.
  if [[ $first -eq 0 ]]; then args+=(--no-in-process --baseline-repeats 0); fi
  "$bench" "${args[@]}"
  stop_workers
  first=0
done
