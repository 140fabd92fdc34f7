#!/usr/bin/env bash
# faults-table.sh OUT [CONDITION...] [-- FAULTS_OPTIONS...]
#
# Runs scripts/netns/faults.sh once per condition (default: every one, Driver's kill also on
# Lander), each into OUT/<condition>/, and prints the table of docs/robustness.md: queries
# completed / expected, answers counted once, m identical to the in-process session, the
# person's wait p50/p95/max, queries prepared ahead (speculation hits), the session's length and
# the load average when each run began. Options after -- go to every faults.sh run (e.g.
# --queries 15). Exit status 1 when any condition failed.
set -uo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
[[ $# -ge 1 ]] || { awk 'NR == 1 { next } /^#/ { sub(/^# ?/, ""); print; next } { exit }' "$0" >&2; exit 2; }
out="$1"
shift
conditions=()
while [[ $# -gt 0 && "$1" != "--" ]]; do conditions+=("$1"); shift; done
[[ "${1:-}" != "--" ]] || shift
[[ ${#conditions[@]} -gt 0 ]] || conditions=(none loss:5 loss:20 loss:40 burst cutoff kill kill-lander stop stop-cont slow clock)
mkdir -p "$out"
failed=0
for c in "${conditions[@]}"; do
  dir="$out/${c//:/}"
  extra=()
  condition="$c"
  if [[ "$c" == kill-lander ]]; then
    condition=kill
    extra=(-c "$repo/configs/lander.json")
  fi
  load="$(cut -d' ' -f1-3 /proc/loadavg)"
  "$here/faults.sh" --out "$dir" "${extra[@]}" "$@" "$condition" | tail -1
  [[ ${PIPESTATUS[0]} -eq 0 ]] || failed=1
  echo "$c" >"$dir/name"
  echo "$load" >"$dir/load"
done
python3 - "$out" "${conditions[@]}" <<'EOF'
import json, os, sys
out, names = sys.argv[1], sys.argv[2:]
print("| condition | queries completed / expected | answers counted once | m identical | wait p50 / p95 / max (s) | prepared ahead | back in the pool | session (s) | load at start |")
print("|---|---|---|---|---|---|---|---|---|")
for n in names:
    d = os.path.join(out, n.replace(":", ""))
    try:
        s = json.load(open(os.path.join(d, "summary.json")))
    except (OSError, ValueError):
        print(f"| {n} | no summary | | | | | | | |")
        continue
    load = open(os.path.join(d, "load")).read().strip()
    pool = ", ".join(f"{k} {v}" for k, v in sorted(s["regrant_reasons"].items())) or "-"
    kills = f" ({s['kills']} kills)" if s.get("kills") is not None else ""
    print(f"| {n}{kills} | {s['queries_completed']} / {s['queries_expected']} | "
          f"{'yes' if s['answers_counted_once'] else 'no'} | {'yes' if s['m_identical'] else 'no'} | "
          f"{s['latency_p50']:.2f} / {s['latency_p95']:.2f} / {s['latency_max']:.2f} | "
          f"{s.get('queries_prepared_ahead', 0)} | {pool} | {s['session_seconds']:.0f} | {load} |")
EOF
exit "$failed"
