#!/usr/bin/env bash
# Runs the libFuzzer targets (tests/fuzz) for a fixed time each and fails on
# any finding.  Builds them first in a folder of their own with clang
# (-DFILMCOLOR_FUZZ=ON: -fsanitize=fuzzer,address,undefined, -O1, line tables),
# then fuzzes each target over a fresh copy of its seed corpus, two at a time.
#   scripts/fuzz.sh [--quick] [--seconds N] [--seed N] [--configure-only] [BUILD_DIR]   (BUILD_DIR: build-fuzz/)
#     --seconds N       fuzzing time per target (default 120)
#     --quick           20 s per target
#     --seed N          libFuzzer's -seed (default: its own, from the clock); scripts/test.sh
#                       fixes it, which does not make time-limited runs repeatable
#     --configure-only  only configure BUILD_DIR (scripts/sanitize.sh runs its tests there)
# A finding's input is kept as BUILD_DIR/fuzz-findings/<target>-crash-* (or
# leak-, timeout-, oom-); `BUILD_DIR/tests/fuzz/fuzz_<target> FILE` reproduces
# it.  Crashes and timeouts inside libhdf5 itself (HDF5 1.10.8 trusts some
# metadata of a damaged file) are known defects of the library: for the HDF5
# targets they are counted, kept in BUILD_DIR/fuzz-known/, and fuzzing goes on
# (tests/fuzz/fuzz_replay_main.cpp, docs/validation.md "Reliability").
set -euo pipefail
cd "$(dirname "$0")/.."
source_dir=$PWD

seconds=120
build_dir=build-fuzz
configure_only=0
seed=
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) seconds=20 ;;
    --seconds) seconds="$2"; shift ;;
    --seed) seed="$2"; shift ;;
    --configure-only) configure_only=1 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) build_dir="$1" ;;
  esac
  shift
done
jobs=$(( $(nproc) < 2 ? $(nproc) : 2 ))

start=$(date +%s)
# Ninja builds several targets at once (make runs them one after another).
generator=()
[ -f "$build_dir/CMakeCache.txt" ] || generator=(-G Ninja)
CC=clang CXX=clang++ cmake -S "$source_dir" -B "$build_dir" "${generator[@]}" -DFILMCOLOR_FUZZ=ON \
  -DCMAKE_BUILD_TYPE=Debug -DCMAKE_C_FLAGS_DEBUG="-O1 -gline-tables-only" \
  -DCMAKE_CXX_FLAGS_DEBUG="-O1 -gline-tables-only" -DFILMCOLOR_BUILD_BENCHMARKS=OFF >/dev/null
[ "$configure_only" -eq 1 ] && exit 0
build_dir=$(cd "$build_dir" && pwd)
targets_file="$build_dir/tests/fuzz/fuzz_targets.txt"
targets=()
while read -r name _; do targets+=("$name"); done < "$targets_file"
programs=()
for t in "${targets[@]}"; do programs+=("fuzz_$t"); done
cmake --build "$build_dir" -j"$jobs" --target "${programs[@]}" fuzz_seed_tables
built=$(date +%s)

# Leaks inside libhdf5 are suppressed (tests/fuzz/lsan_suppressions.txt says why).
export ASAN_OPTIONS="detect_leaks=1:allocator_may_return_null=0:strict_string_checks=1"
export LSAN_OPTIONS="suppressions=$source_dir/tests/fuzz/lsan_suppressions.txt"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export OMP_WAIT_POLICY=PASSIVE OMP_NUM_THREADS=1
symbolizer=$(command -v llvm-symbolizer || command -v llvm-symbolizer-14 || true)
[ -n "$symbolizer" ] && export ASAN_SYMBOLIZER_PATH="$symbolizer"
findings="$build_dir/fuzz-findings"
known_dir="$build_dir/fuzz-known"
logs="$build_dir/fuzz-logs"
rm -rf "$findings" "$logs"
mkdir -p "$findings" "$known_dir" "$logs"

# True when the log's first stack trace starts, past libFuzzer, the sanitizer
# runtime and the C/C++ runtime (malloc, the string and memory functions that
# AddressSanitizer intercepts, the signal trampoline), in a frame of library
# $2, and the memory the report is about (its "allocated by" / "freed by"
# traces, if any) was also allocated or freed inside $2.  So an overflow of
# our own buffer that libhdf5 writes into (pread into a buffer we sized) is a
# finding, and a string read past the end of HDF5's own object header (strdup
# in H5MM_xstrdup, from a damaged attribute message) is a known crash.
crash_is_in() {
  awk -v lib="$2" '
    function runtime(line) {
      return line ~ /compiler-rt|sanitizer_common|libFuzzer|fuzzer::|__sanitizer|__asan|__ubsan|__interceptor|libc\.so|sysdeps\/|csu\/|nptl\/|libstdc\+\+|libgcc_s| in (malloc|calloc|realloc|free|abort|raise|operator new|operator delete)/ ||
             line ~ / in (strdup|strndup|strlen|strnlen|strcpy|strncpy|strcat|strncat|strcmp|strncmp|strchr|strrchr|memcpy|memmove|memset|memcmp|memchr|pread|pread64|read|fread|__memcpy_chk|__memmove_chk|__memset_chk) /
    }
    /(allocated|freed) by thread/ { memory = 1; decided = 0; next }
    /^ *#[0-9]+ 0x/ {
      if (runtime($0) || decided) next
      decided = 1
      if (!memory) { started = 1; found = index($0, lib) > 0 }
      else if (index($0, lib) == 0) elsewhere = 1
    }
    END { exit started && found && !elsewhere ? 0 : 1 }' "$1"
}

# Inputs run by the libFuzzer run that wrote log $1 (its final statistics,
# printed also when it stops at a crash).
execs_of() { awk '/stat::number_of_executed_units/ {n = $NF} END {print n + 0}' "$1"; }

# Fuzzes target $1 for $seconds; writes one summary line to $logs/$1.summary
# and, on a finding, the log's name to $logs/$1.finding.
fuzz_one() {
  local t="$1" dict="$2" known="$3"
  shift 3
  local corpus="$build_dir/fuzz-corpus/$t"
  # The targets' scratch files (tests/fuzz/fuzz_target.h), which a crashed run leaves behind.
  local scratch="$build_dir/fuzz-tmp/$t"
  rm -rf "$corpus" "$scratch"
  mkdir -p "$corpus" "$scratch"
  for seeds in "$@"; do
    if [ -d "$seeds" ]; then cp "$seeds"/* "$corpus"/; else cp "$seeds" "$corpus"/; fi
  done
  # Memory: the table readers take the programs' limits; the image and height-map
  # targets read within 128 MiB (tests/fuzz/fuzz_target.h, kFuzzReadLimits).
  local args=(-timeout=5 -rss_limit_mb=3584 -malloc_limit_mb=2560 -print_final_stats=1 -max_len=65536
              "-artifact_prefix=$findings/$t-")
  [ "$dict" != - ] && args+=("-dict=$dict")
  [ -n "$seed" ] && args+=("-seed=$seed")
  local left=$seconds execs=0 known_crashes=0 status=ok round=0
  local t0
  t0=$(date +%s)
  while [ "$left" -gt 0 ]; do
    round=$((round + 1))
    local log="$logs/$t.$round.log"
    local code=0
    TMPDIR="$scratch" "$build_dir/tests/fuzz/fuzz_$t" "${args[@]}" -max_total_time="$left" "$corpus" >"$log" 2>&1 ||
      code=$?
    execs=$((execs + $(execs_of "$log")))
    [ "$code" -eq 0 ] && break
    if [ "$known" != - ] && crash_is_in "$log" "$known" && [ "$round" -lt 100 ]; then
      known_crashes=$((known_crashes + 1))
      mv "$findings/$t-"* "$known_dir"/ 2>/dev/null || true
    else
      status=finding
      echo "$log" >"$logs/$t.finding"
      break
    fi
    left=$((seconds - ($(date +%s) - t0)))
  done
  rm -rf "$scratch"
  local exec_s=$(( execs / ( $(date +%s) - t0 > 0 ? $(date +%s) - t0 : 1 ) ))
  local known_text=""
  [ "$known" != - ] && known_text="  $known_crashes known crashes in $known"
  printf '%-17s %4d s %9d execs %6d exec/s  corpus %4d  %s%s\n' "$t" "$(( $(date +%s) - t0 ))" "$execs" \
    "$exec_s" "$(ls "$corpus" | wc -l)" "$status" "$known_text" >"$logs/$t.summary"
  [ "$status" = ok ]
}

failed=0
running=0
while read -r t dict known corpus_dirs; do
  # shellcheck disable=SC2086  # the corpus folders are space-separated words
  fuzz_one "$t" "$dict" "$known" $corpus_dirs &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait -n || failed=1
    running=$((running - 1))
  fi
done < "$targets_file"
while [ "$running" -gt 0 ]; do
  wait -n || failed=1
  running=$((running - 1))
done

cat "$logs"/*.summary
echo "fuzz.sh: build $((built - start)) s, fuzzing $(( $(date +%s) - built )) s ($seconds s per target, $jobs at a time)" >&2
if [ "$failed" -ne 0 ]; then
  for finding in "$logs"/*.finding; do
    log=$(cat "$finding")
    echo "--- $log" >&2
    grep -B2 -A40 "ERROR: \|SUMMARY: \|uncaught\|fuzz_recipe:" "$log" | head -60 >&2
  done
  echo "fuzz.sh: FINDINGS (inputs in $findings)" >&2
  exit 1
fi
