#!/usr/bin/env bash
# The README's second command (CI runs it: .ci/run): installs what is missing,
# builds, runs every test; then the sanitizer stages (docs/testing.md says what
# runs where and how long each stage takes; docs/hardening.md, "Sanitizers"):
#   asan-build, asan-tests  the whole suite (no benchmarks, no packaging tests)
#                           under ASan + UBSan, in build-asan/
#   tsan-build, tsan-tests  the protocol, server and client tests under TSan,
#                           in build-tsan/
# Both are -O1 -g1 (line tables) unity builds of the default compiler (gcc 12: clang 14
# cannot compile lfserve's coroutines with libstdc++ 12), compiled under `nice -n 10`.
# Every sanitizer report, in a test or in a process a test started (lfserve,
# lfview, lfbuild ...), fails the stage: reports go to <tree>/sanitizer-logs/.
#
# The ASan tree leaves out the two tests whose assertions are about frame times
# (ASAN_EXCLUDE below): sanitizers change the relative cost of the renderer's
# modes, which is what those tests measure; they run in the normal tree.
# They run by default (CI too; docs/testing.md, "Sanitizer stages", gives their times).
#   ./deploy/test.sh                         # every stage, the sanitizer trees too
#   LF_SANITIZERS=0 ./deploy/test.sh         # the normal tree only
#   LF_ONLY_SANITIZERS=1 ./deploy/test.sh    # only the sanitizer stages
# A compiler cache is used when asked for the CMake way, e.g.
#   CMAKE_CXX_COMPILER_LAUNCHER=ccache CMAKE_C_COMPILER_LAUNCHER=ccache ./deploy/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
JOBS=${JOBS:-$(nproc)}

# Each stage logs its start, its wall time and the CPU time of what it ran
# (user + system of every process it waited for: the build's compilers, the tests).
cpu_now() {  # CPU_NOW = user + system seconds of this shell's finished children
  local f
  f=$(mktemp)
  times >"$f"
  CPU_NOW=$(tail -1 "$f" | awk '{ s = 0; for (i = 1; i <= 2; i++) { split($i, a, "m"); s += a[1] * 60 + a[2] } printf "%.0f", s }')
  rm -f "$f"
}
stage() {  # stage NAME
  stage_name=$1
  stage_start=$(date +%s)
  cpu_now
  stage_cpu=$CPU_NOW
  echo "test.sh: stage ${stage_name}: start ($(date -u +%H:%M:%S) UTC, load $(cut -d' ' -f1-3 /proc/loadavg))"
}
stage_done() {
  cpu_now
  echo "test.sh: stage ${stage_name}: done in $(( $(date +%s) - stage_start )) s" \
       "(CPU $(( CPU_NOW - stage_cpu )) s, load $(cut -d' ' -f1-3 /proc/loadavg))"
}

if [ "${LF_ONLY_SANITIZERS:-0}" != 1 ]; then
  stage install-deps
  ./deploy/install-deps.sh
  stage_done

  stage build
  # Unity batches (as the sanitizer trees): the same program, fewer compiler runs.
  ./deploy/build.sh -DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=16
  stage_done

  stage tests
  (cd "${BUILD_DIR:-build}" && ctest --output-on-failure -j "$JOBS" --timeout 900)
  stage_done
fi

if [ "${LF_SANITIZERS:-1}" = 0 ] && [ "${LF_ONLY_SANITIZERS:-0}" != 1 ]; then
  echo "test.sh: sanitizer stages not run (LF_SANITIZERS=0)"
  exit 0
fi

# configure_sanitized DIR SANITIZER CMAKE_ARGS...
configure_sanitized() {
  local dir=$1 san=$2
  shift 2
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DLF_SANITIZE="$san" \
    -DLF_BUILD_BENCHMARKS=OFF -DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=16 "$@" \
    >"$dir.configure.log" 2>&1 || { cat "$dir.configure.log"; exit 1; }
}

# run_sanitized DIR CTEST_ARGS...: ctest with every report written to DIR/sanitizer-logs;
# fails when a test fails twice or when any process left a report (a report in a
# first attempt fails the stage too: the second attempt only absorbs a wall-clock
# limit missed in the slower instrumented build).
run_sanitized() {
  local dir=$1
  shift
  local logs="$ROOT/$dir/sanitizer-logs"
  rm -rf "$logs"
  mkdir -p "$logs"
  local rc=0
  (cd "$dir" && \
    ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:detect_stack_use_after_return=1:strict_init_order=1:log_path=$logs/asan" \
    LSAN_OPTIONS="suppressions=$ROOT/deploy/sanitizers/lsan.supp:print_suppressions=0" \
    UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:log_path=$logs/ubsan" \
    TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:log_path=$logs/tsan:suppressions=$ROOT/deploy/sanitizers/tsan.supp" \
    ctest --output-on-failure -j "$JOBS" --timeout 900 --repeat until-pass:2 "$@") || rc=$?
  if compgen -G "$logs/*" >/dev/null; then
    echo "test.sh: sanitizer reports in $logs:"
    for f in "$logs"/*; do echo "---- $f"; cat "$f"; done
    rc=1
  fi
  return $rc
}

stage asan-build
configure_sanitized build-asan address -DLF_FUZZ_MUTATIONS=200 \
  "-DLF_TEST_AREAS=util;geometry;codec;acquire;render;model;protocol;server;client;tools;fuzz"
nice -n 10 cmake --build build-asan -j "$JOBS"
stage_done

# Frame-time assertions (the frame-rate controller against simulated costs).
ASAN_EXCLUDE='^LfviewTest\.(ControllerFollowsSimulatedCostAndSettlesNearTarget|KernelAutoPicksDepthKernelAndDepthCorrectionByCost)$'
stage asan-tests
run_sanitized build-asan -E "$ASAN_EXCLUDE"
stage_done

# TSan: the multi-threaded networking code (server sessions, client library,
# framing) and the tests that drive it against real lfserve processes.
TSAN_TARGETS=(protocol_test lfserve_unit_test lfserve_process_test lfserve_view_order_test client_test)
stage tsan-build
configure_sanitized build-tsan thread -DLF_BUILD_VIEWER=OFF "-DLF_TEST_AREAS=protocol;server;client"
nice -n 10 cmake --build build-tsan -j "$JOBS" --target "${TSAN_TARGETS[@]}"
stage_done

stage tsan-tests
run_sanitized build-tsan
stage_done
