#!/usr/bin/env bash
# Sanitizer builds of the test suite (CI runs both after scripts/test.sh):
#   scripts/sanitize.sh asan [ctest args]  clang, AddressSanitizer + UndefinedBehaviorSanitizer, every
#                                          test, into build-asan/ (also builds the libFuzzer targets)
#   scripts/sanitize.sh tsan [ctest args]  clang, ThreadSanitizer, the threaded parts (executor, bus,
#                                          workers, coordinator, service, multiprocess), into build-tsan/
# A finding stops the process that made it (-fno-sanitize-recover=all, halt_on_error), so its test fails.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
kind="${1:-}"
shift || true
case "$kind" in
  asan) sanitize="address,undefined" ;;
  tsan) sanitize="thread" ;;
  *) echo "usage: scripts/sanitize.sh asan|tsan [ctest args]" >&2; exit 2 ;;
esac
build="${DEMPREF_SANITIZE_BUILD_DIR:-$root/build-$kind}"
"$root/scripts/install-deps.sh" >/dev/null

configure=(-DDEMPREF_SANITIZE="$sanitize" -DDEMPREF_BUILD_BENCHMARKS=OFF
           -DCMAKE_BUILD_TYPE=RelWithDebInfo
           # -O1 and line tables: half the compile time of -O2 -g, and stack traces still name lines.
           "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only -DNDEBUG"
           "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -gline-tables-only -DNDEBUG")
[ "$kind" = asan ] && configure+=(-DDEMPREF_BUILD_FUZZERS=ON)
[ -f "$build/CMakeCache.txt" ] || configure+=(-G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++)
if command -v ccache >/dev/null 2>&1; then
  configure+=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
cmake -S "$root" -B "$build" "${configure[@]}" >/dev/null

supp="$root/tests/sanitizers"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
if [ "$kind" = asan ]; then
  cmake --build "$build" -j "$(nproc)"
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_stack_use_after_return=1"
  export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
  cd "$build"
  ctest --output-on-failure -j "$(nproc)" "$@"
else
  # Only what the threaded tests need: their executables and the service's processes.
  targets=(executor_test parallel_for_test json_option_test bus_checksum_test bus_validation_test
           bus_bus_test bus_sample_set_test bus_auth_test bus_udpm_test bus_probe dempref-hub
           hub_tcpq_stream_test hub_tcpq_hub_test workers_worker_test
           distributed_query_generator_test lcm_answer_source_test coordinator_start_scheduler_test
           coordinator_worker_registry_test coordinator_candidate_scorer_test
           coordinator_speculation_plan_test coordinator_speculator_test service_query_task_test
           service_session_follower_test service_session_tracker_test service_service_flags_test
           service_session_test service_three_hosts_test coordinator_resume_test
           service_weak_answers_test service_speculation_test)
  cmake --build "$build" -j "$(nproc)" --target "${targets[@]}"
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"
  cd "$build"
  # Not the faults label: whole sessions against time limits, which the plain suite runs.
  ctest --output-on-failure -j "$(nproc)" -L '^(common|bus|workers|coordinator|service|multiprocess)$' \
    -LE '^faults$' "$@"
fi
