#!/usr/bin/env bash
# The tests under AddressSanitizer + UndefinedBehaviorSanitizer, in a build of
# their own; undefined behaviour fails the test (-fno-sanitize-recover).
#   scripts/sanitize.sh [--quick | --full] [--gcc] [BUILD_DIR]
#     --quick (default)  the programs that read input files — tables, HDF5
#                        chunks, images and height maps, material and CIE files,
#                        recipes and the lutgen command line — and every fuzz
#                        replay (tests/fuzz)
#     --full             every test program and test
#     (default)          clang, in build-fuzz/: the build scripts/fuzz.sh fuzzes in
#                        (-fsanitize=address,undefined plus libFuzzer's coverage
#                        instrumentation, -O1, line tables), so CI builds once
#     --gcc              gcc, in build-asan/: -fsanitize=address,undefined
#                        -fno-sanitize-recover=undefined -fno-omit-frame-pointer -O1 -g
# Exits non-zero on any sanitizer report or failing test.
set -euo pipefail
cd "$(dirname "$0")/.."

mode=quick
compiler=clang
build_dir=
for arg in "$@"; do
  case "$arg" in
    --quick) mode=quick ;;
    --full) mode=full ;;
    --gcc) compiler=gcc ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    -*) echo "sanitize.sh: unknown option $arg" >&2; exit 2 ;;
    *) build_dir="$arg" ;;
  esac
done
jobs=$(( $(nproc) < 2 ? $(nproc) : 2 ))

start=$(date +%s)
if [ "$compiler" = clang ]; then
  build_dir=${build_dir:-build-fuzz}
  bash scripts/fuzz.sh --configure-only "$build_dir"
else
  build_dir=${build_dir:-build-asan}
  flags="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -O1 -g"
  generator=()
  [ -f "$build_dir/CMakeCache.txt" ] || generator=(-G Ninja)
  cmake -S . -B "$build_dir" "${generator[@]}" -DCMAKE_BUILD_TYPE=Debug -DFILMCOLOR_BUILD_BENCHMARKS=OFF \
        -DCMAKE_C_FLAGS_DEBUG="$flags" -DCMAKE_CXX_FLAGS_DEBUG="$flags" >/dev/null
fi
quick_programs=(test_table_io test_hdf5_chunks test_image_io test_image_codecs test_material test_cie_data
                test_lutgen_cli)
fuzz_replays=()
while read -r name _; do fuzz_replays+=("fuzz_replay_$name"); done < "$build_dir/tests/fuzz/fuzz_targets.txt"
if [ "$mode" = quick ]; then
  cmake --build "$build_dir" -j"$jobs" --target "${quick_programs[@]}" "${fuzz_replays[@]}"
else
  cmake --build "$build_dir" -j"$jobs"
fi
built=$(date +%s)

# Quick: exactly the tests of those programs (GoogleTest names, from the files
# gtest_discover_tests wrote) and the replays, whatever else the folder has built.
selection=()
if [ "$mode" = quick ]; then
  names=()
  for p in "${quick_programs[@]}"; do
    while read -r name; do names+=("${name//./\\.}"); done \
      < <(sed -n 's/^add_test(\[=\[\([^]]*\)\]=\].*/\1/p' "$build_dir/tests/${p}[1]_tests.cmake")
  done
  regex="^fuzz_replay_"
  for n in "${names[@]}"; do regex+="|^$n\$"; done
  selection=(-R "$regex")
fi

# Sizes a file claims are bounded: an allocation above 4 GiB is a report, not a
# swapped machine.  Leaks are checked, except inside libhdf5, which leaks some
# buffers when it gives up on a damaged file (tests/fuzz/lsan_suppressions.txt).
export ASAN_OPTIONS="detect_leaks=1:max_allocation_size_mb=4096:allocator_may_return_null=0:strict_string_checks=1:check_initialization_order=1"
export LSAN_OPTIONS="suppressions=$PWD/tests/fuzz/lsan_suppressions.txt"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export OMP_WAIT_POLICY=PASSIVE
ctest --test-dir "$build_dir" --output-on-failure -j"$jobs" -E '_NOT_BUILT$' "${selection[@]}"
echo "sanitize.sh ($mode, $compiler): build $((built - start)) s, tests $(( $(date +%s) - built )) s" >&2
