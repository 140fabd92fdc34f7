#!/usr/bin/env bash
# bench-speculation.sh [--build DIR] [--domains "driver lander fetch"] [--think "2 5 10"]
#                      [--queries N] [--out DIR]
#
# Answer -> next query shown, with the speculative next query and without it (--no-speculate), on
# the same session, back to back: for each domain (configs/DOMAIN.json, --queries queries, 6 by
# default) and each think time T it runs scripts/launch.sh with 2 workers (one thread each) and a
# simulated person who waits T s before each answer (dempref-human --think T), once with
# speculation and once without. The latency is taken on the coordinator's steady clock: from the
# moment an answer is accepted (journaled) to the first publication of the next query_t
# (coordinator.json: answers.answer_to_next_query_seconds). Prints one table row per run: p50 and
# p95 of that latency, the fraction of answers whose next query was ready (speculation hits), and
# the median cold query (the generator's optimisation time per query of the run without
# speculation). Each run's files are in OUT/DOMAIN-thinkT-MODE/ (default OUT: a fresh temporary
# folder, printed).
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/.." && pwd)"
# shellcheck source=netns/common.sh
source "$here/netns/common.sh"

build="${DEMPREF_BUILD_DIR:-$repo/build}"
domains="driver lander fetch"
thinks="2 5 10"
queries=6
out=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --domains) domains="$2"; shift 2 ;;
    --think) thinks="$2"; shift 2 ;;
    --queries) queries="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    *) dempref_die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ -n "$out" ]] || out="$(mktemp -d "${TMPDIR:-/tmp}/dempref-bench-speculation.XXXXXX")"
mkdir -p "$out"
echo "bench-speculation: results in $out ($(uptime))"

summarise() {  # DIR MODE DOMAIN THINK
  python3 - "$@" <<'EOF'
import json, statistics, sys
d, mode, domain, think = sys.argv[1:5]
r = json.load(open(d + "/coordinator.json"))
lat = sorted(r["answers"]["answer_to_next_query_seconds"])
def pct(p):
    if not lat:
        return float("nan")
    return lat[min(len(lat) - 1, int(round(p * (len(lat) - 1))))]
spec = r.get("speculation") or {}
per = [q for q in spec.get("per_query", []) if q.get("answer_to_next_query_seconds") is not None]
ready = sum(1 for q in per if q["outcome"] == "hit") / len(per) if per else 0.0
cold = [q["seconds"] for q in r["generator"]["per_query"]]
cold_median = statistics.median(cold) if cold else float("nan")
print(f"| {domain} | {think} | {mode} | {len(lat)} | {pct(0.5):.3f} | {pct(0.95):.3f} | "
      f"{ready:.2f} | {cold_median:.3f} |")
EOF
}

echo "| domain | think s | mode | answers | p50 s | p95 s | next query ready | median live query s |"
echo "|---|---|---|---|---|---|---|---|"
for domain in $domains; do
  for think in $thinks; do
    for mode in speculate cold; do
      dir="$out/$domain-think$think-$mode"
      extra=()
      [[ "$mode" == cold ]] && extra=(--no-speculate)
      "$here/launch.sh" --build "$build" --workers 2 --out "$dir" --human-args "--think $think --domain $domain" \
        -- -c "$repo/configs/$domain.json" --queries "$queries" "${extra[@]}" >"$dir.log" 2>&1 ||
        dempref_die "$domain think $think $mode failed: see $dir.log and $dir/"
      summarise "$dir" "$mode" "$domain" "$think"
    done
  done
done
echo "bench-speculation: done ($(uptime))"
