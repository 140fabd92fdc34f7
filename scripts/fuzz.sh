#!/usr/bin/env bash
# Bounded libFuzzer runs (CI: after scripts/sanitize.sh asan, which builds the targets):
#   scripts/fuzz.sh [SECONDS per target, default 10] [target regex]
# Each target starts from its seeds (tests/fuzz/corpus/<target>/, read only) and writes what it
# finds new into a scratch folder; prints executions and coverage (cov = edges, ft = features)
# per target. Exit 1 on any crash, leak, timeout (a hang: -timeout) or out-of-memory; the input
# that did it is kept in build-asan/fuzz-artifacts/ and named.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-10}"
filter="${2:-.}"
build="${DEMPREF_SANITIZE_BUILD_DIR:-$root/build-asan}"
[ -d "$build/tests/fuzz" ] || "$root/scripts/sanitize.sh" asan -L fuzz >/dev/null
artifacts="$build/fuzz-artifacts"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$artifacts"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$root/tests/sanitizers/ubsan.supp"
failed=0
printf '%-26s %10s %7s %7s %7s\n' target executions exec/s cov ft
for seeds in "$root"/tests/fuzz/corpus/*/; do
  target="$(basename "$seeds")"
  [[ "$target" =~ $filter ]] || continue
  mkdir -p "$scratch/$target"
  log="$scratch/$target.log"
  if "$build/tests/fuzz/$target" "$scratch/$target" "$seeds" -max_total_time="$seconds" \
      -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
      -artifact_prefix="$artifacts/$target-" >"$log" 2>&1; then
    status=""
  else
    status="  FAILED (log: $artifacts/$target.log)"
    cp "$log" "$artifacts/$target.log"
    failed=1
  fi
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")"
  rate="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log")"
  last="$(grep -E '^#[0-9]+' "$log" | tail -1)"
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")"
  ft="$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")"
  printf '%-26s %10s %7s %7s %7s%s\n' "$target" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "$status"
done
exit "$failed"
