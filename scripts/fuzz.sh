#!/usr/bin/env bash
# Bounded libFuzzer runs (CI: after scripts/sanitize.sh asan, which builds the targets):
#   scripts/fuzz.sh [--merge] [SECONDS per target, default 10] [target regex]
# Each target starts from its seeds (tests/fuzz/corpus/<target>/, read only) and writes what it
# finds new into a scratch folder; prints executions and coverage (cov = edges, ft = features)
# per target. Exit 1 on any crash, leak, timeout (a hang: -timeout) or out-of-memory; the input
# that did it is kept in build-asan/fuzz-artifacts/ and named.
# --merge (by hand, not CI): afterwards seeds and finds are minimised with libFuzzer's -merge=1
# into the smallest set that keeps their coverage; it replaces the seeds libFuzzer named (by
# SHA-1), while seeds named by hand (regression inputs) stay.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
merge=0
if [ "${1:-}" = --merge ]; then
  merge=1
  shift
fi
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
# Every target that was built; each must have its seeds (a missing folder fails the run).
shopt -s nullglob
binaries=("$build"/tests/fuzz/*_fuzz)
[ ${#binaries[@]} -gt 0 ] || { echo "fuzz: no targets built in $build/tests/fuzz" >&2; exit 1; }
for binary in "${binaries[@]}"; do
  target="$(basename "$binary")"
  [[ "$target" =~ $filter ]] || continue
  seeds="$root/tests/fuzz/corpus/$target"
  if [ ! -d "$seeds" ]; then
    printf '%-26s no seeds in %s  FAILED\n' "$target" "$seeds"
    failed=1
    continue
  fi
  mkdir -p "$scratch/$target"
  log="$scratch/$target.log"
  if "$binary" "$scratch/$target" "$seeds" -max_total_time="$seconds" \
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
  if [ "$merge" = 1 ] && [ -z "$status" ]; then
    mkdir "$scratch/$target.merged"
    "$binary" -merge=1 "$scratch/$target.merged" "$seeds" "$scratch/$target" >"$log" 2>&1
    # libFuzzer names what it keeps by its SHA-1; seeds named by hand (regression inputs) stay.
    find "$seeds" -maxdepth 1 -regextype egrep -regex '.*/[0-9a-f]{40}' -delete
    cp "$scratch/$target.merged"/* "$seeds"/
    echo "  merged: $(ls "$seeds" | wc -l) seeds, $(du -sk "$seeds" | cut -f1) KiB"
  fi
done
exit "$failed"
