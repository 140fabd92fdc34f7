#!/usr/bin/env bash
# bench-compare.sh --before CONFIG --after CONFIG [--rounds R] [--workers N] [--repeats K]
#                  [--build DIR] [--before-build DIR] [--after-build DIR] [--out DIR]
#                  [-- BENCH_SERVICE ARGS...]
#
# Query latency of two session configs (budgets, searches) or two builds (the same config, two
# commits' build folders) through the distributed service, side by side: R rounds, each running
# scripts/bench.sh (N workers, K queries) on BEFORE and then on AFTER, so that both see the same
# machine state; then the pooled figures per side (latency median
# and p95, objective median and worst, where the time goes) and the ratio after / before.
# Queries use the same seeds on both sides (1..K). Extra arguments go to bench_service on both
# sides (e.g. -- --options 5). Figures: OUT/{before,after}-ROUND/bench-N.json and OUT/summary.json.
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
# shellcheck source=netns/common.sh
source "$here/netns/common.sh"

before=""
after=""
rounds=3
workers=2
repeats=10
before_build=()
after_build=()
out=""
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --before) before="$(readlink -f "$2")"; shift 2 ;;
    --after) after="$(readlink -f "$2")"; shift 2 ;;
    --rounds) rounds="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --repeats) repeats="$2"; shift 2 ;;
    --build) before_build=(--build "$2"); after_build=(--build "$2"); shift 2 ;;
    --before-build) before_build=(--build "$2"); shift 2 ;;
    --after-build) after_build=(--build "$2"); shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    --) shift; extra=("$@"); break ;;
    *) dempref_die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ -f "$before" ]] || dempref_die "--before: no config file '${before}'"
[[ -f "$after" ]] || dempref_die "--after: no config file '${after}'"
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || dempref_die "--rounds must be a positive integer, got '$rounds'"
[[ -n "$out" ]] || out="$(mktemp -d "${TMPDIR:-/tmp}/dempref-compare.XXXXXX")"
mkdir -p "$out"
echo "bench-compare.sh: $rounds round(s), $workers worker(s), $repeats queries a side and round; figures in $out"
for ((r = 1; r <= rounds; r++)); do
  for side in before after; do
    config="$before"
    build_args=("${before_build[@]}")
    if [[ "$side" == after ]]; then
      config="$after"
      build_args=("${after_build[@]}")
    fi
    echo "--- round $r, $side: $config ${build_args[*]}"
    "$here/bench.sh" "${build_args[@]}" --workers "$workers" --out "$out/$side-$r" -- -c "$config" \
      --repeats "$repeats" --no-in-process --baseline-repeats 0 "${extra[@]}" | grep -E "distributed|breakdown|CPU"
  done
done
python3 - "$out" "$workers" <<'EOF'
import json, pathlib, statistics, sys
out, workers = pathlib.Path(sys.argv[1]), sys.argv[2]

def pct(values, p):
    values = sorted(values)
    pos = p * (len(values) - 1)
    lo = int(pos)
    hi = min(lo + 1, len(values) - 1)
    return values[lo] + (pos - lo) * (values[hi] - values[lo])

summary = {}
for side in ("before", "after"):
    seconds, objectives, breakdown = [], [], {}
    for run in sorted(out.glob(f"{side}-*/bench-{workers}.json")):
        figures = json.loads(run.read_text())
        seconds += figures["distributed"]["seconds"]
        objectives += figures["distributed"]["objectives"]
        for key, value in figures.get("breakdown", {}).items():
            breakdown.setdefault(key, []).append(value)
    summary[side] = {"queries": len(seconds), "median_seconds": pct(seconds, 0.5),
                     "p95_seconds": pct(seconds, 0.95), "median_objective": pct(objectives, 0.5),
                     "worst_objective": min(objectives),
                     "breakdown_ms": {k: 1e3 * statistics.median(v) for k, v in breakdown.items()}}
    s = summary[side]
    print(f"{side:6s}: {s['queries']} queries, latency median {s['median_seconds']:.4f} s, p95 "
          f"{s['p95_seconds']:.4f} s; objective median {s['median_objective']:.5f}, worst "
          f"{s['worst_objective']:.5f}")
    print("        ms a query (median of rounds): " +
          ", ".join(f"{k} {v:.1f}" for k, v in s["breakdown_ms"].items()))
ratio = summary["after"]["median_seconds"] / summary["before"]["median_seconds"]
summary["latency_ratio_after_before"] = ratio
print(f"after / before, median latency: {ratio:.2f}x")
(out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
EOF
