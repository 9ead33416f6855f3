#!/usr/bin/env bash
# Long libFuzzer runs of every fuzz target (not part of CI): builds the clang
# libFuzzer binaries (ASan + UBSan) in a tree of their own, runs each target for
# --seconds from its seed corpus and its regression inputs, and writes a table
# of executions, edges and findings.
#
#   tests/fuzz/long_run.sh                      # every target, 600 s each, 2 at a time
#   tests/fuzz/long_run.sh --seconds 60 spp two_sphere
#
# Output (--out, default build-fuzz/long-run/): <target>.log (libFuzzer's log),
# crashes/<target>/ (inputs that crashed, leaked or timed out), summary.csv and
# summary.md. A finding is kept as a regression case by copying its input to
# tests/fuzz/corpus/<target>/ once it is fixed; the ctest drivers replay it.
# Exit status: 0 when no target found anything, 1 when one did, 2 on bad usage
# or a failed build.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
seconds=600
jobs=2
build="$src/build-fuzz"
out=""
targets=()

usage() {
  sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'
  echo "options: --seconds S (per target, default 600)  --jobs J (targets at once, default 2)"
  echo "         --build DIR (default build-fuzz)  --out DIR (default <build>/long-run)"
}

while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=${2:?--seconds needs a number}; shift 2 ;;
    --jobs) jobs=${2:?--jobs needs a number}; shift 2 ;;
    --build) build=${2:?--build needs a directory}; shift 2 ;;
    --out) out=${2:?--out needs a directory}; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) echo "long_run.sh: unknown option $1" >&2; usage >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
case "$seconds$jobs" in *[!0-9]*) echo "long_run.sh: --seconds and --jobs take whole numbers" >&2; exit 2 ;; esac
[ "$seconds" -ge 1 ] && [ "$jobs" -ge 1 ] || { echo "long_run.sh: --seconds and --jobs must be at least 1" >&2; exit 2; }
out=${out:-$build/long-run}
command -v clang++ >/dev/null || { echo "long_run.sh: clang++ not found (apt-get install clang)" >&2; exit 2; }

# Every target the CMake list names (the same list the ctest drivers use).
all=$(sed -n '/^set(LF_FUZZ_NAMES/,/)/p' "$here/CMakeLists.txt" | tr -d '()' | sed 's/setLF_FUZZ_NAMES//' | tr -s ' \n' ' ')
all="$all camera_trace"
if [ ${#targets[@]} -eq 0 ]; then
  # camera_trace needs the viewer's core, which the libFuzzer tree leaves out.
  read -r -a targets <<<"${all/ camera_trace/}"
fi
for t in "${targets[@]}"; do
  [ -n "$t" ] || continue
  case " $all " in *" $t "*) ;; *) echo "long_run.sh: no fuzz target '$t' (targets: $all)" >&2; exit 2 ;; esac
done

echo "== building the libFuzzer targets in $build (clang, ASan + UBSan)"
if [ ! -f "$build/CMakeCache.txt" ]; then
  launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  CC=clang CXX=clang++ cmake -S "$src" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DLF_FUZZ=ON "${launcher[@]}" \
    -DLF_BUILD_VIEWER=OFF -DLF_BUILD_BENCHMARKS=OFF >"$build.configure.log" 2>&1 ||
    { echo "long_run.sh: cmake configure failed, see $build.configure.log" >&2; exit 2; }
fi
bin_targets=()
for t in "${targets[@]}"; do [ -n "$t" ] && bin_targets+=("fuzz_$t" "fuzz_${t}_driver"); done
cmake --build "$build" -j"$jobs" --target "${bin_targets[@]}" >"$build.build.log" 2>&1 ||
  { echo "long_run.sh: build failed, see $build.build.log" >&2; exit 2; }
cmake --build "$build" --target fuzz_corpus >>"$build.build.log" 2>&1 ||
  { echo "long_run.sh: writing the seed corpora failed, see $build.build.log" >&2; exit 2; }

mkdir -p "$out/crashes" "$out/corpus"
run_one() {
  local t=$1 work="$out/corpus/$1"
  rm -rf "$work" "$out/crashes/$t"
  mkdir -p "$work" "$out/crashes/$t"
  cp -r "$build/fuzz-corpus/$t/." "$work/" 2>/dev/null || true
  [ -d "$here/corpus/$t" ] && cp -r "$here/corpus/$t/." "$work/"
  local rc=0
  "$build/tests/fuzz/fuzz_$t" "$work" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=30 \
    -print_final_stats=1 -artifact_prefix="$out/crashes/$t/" >"$out/$t.log" 2>&1 || rc=$?
  echo "$rc" >"$out/$t.rc"
}

echo "== running ${#targets[@]} targets, ${seconds} s each, $jobs at a time (logs in $out)"
start=$(date +%s)
running=0
for t in "${targets[@]}"; do
  [ -n "$t" ] || continue
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait || true

csv="$out/summary.csv"
md="$out/summary.md"
echo "target,seconds,executions,exec_per_s,edges,features,corpus,peak_rss_mb,findings" >"$csv"
{
  echo "| target | s | executions | exec/s | edges | features | corpus | peak RSS MB | findings |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|---|"
} >"$md"
found=0
for t in "${targets[@]}"; do
  [ -n "$t" ] || continue
  log="$out/$t.log"
  stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
  execs=$(stat number_of_executed_units)
  rate=$(stat average_exec_per_sec)
  rss=$(stat peak_rss_mb)
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  edges=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  feats=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  corp=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<<"$last")
  # crash-, leak-, timeout- and oom- inputs are findings; slow-unit- inputs
  # (over libFuzzer's 10 s report threshold, often a loaded machine) are listed.
  n=$(find "$out/crashes/$t" -type f ! -name 'slow-unit-*' | wc -l)
  slow=$(find "$out/crashes/$t" -type f -name 'slow-unit-*' | wc -l)
  what="none"
  if [ "$n" -gt 0 ] || [ "$(cat "$out/$t.rc")" != 0 ]; then
    found=1
    what="$n input(s) in crashes/$t/: $(grep -m1 -E 'ERROR: |SUMMARY: ' "$log" | sed 's/|/\\|/g' || echo "exit $(cat "$out/$t.rc")")"
  fi
  [ "$slow" -gt 0 ] && what="$what; $slow slow input(s), slowest $(stat slowest_unit_time_sec) s"
  echo "$t,$seconds,${execs:-0},${rate:-0},${edges:-0},${feats:-0},${corp:-0},${rss:-0},\"$what\"" >>"$csv"
  echo "| \`$t\` | $seconds | ${execs:-0} | ${rate:-0} | ${edges:-0} | ${feats:-0} | ${corp:-0} | ${rss:-0} | $what |" >>"$md"
done
echo "== done in $(( $(date +%s) - start )) s; $md"
cat "$md"
exit "$found"
