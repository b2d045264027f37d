#!/usr/bin/env bash
# The test command of the README: set up, build, run every test with CTest,
# then the readers under AddressSanitizer + UndefinedBehaviorSanitizer and a
# short libFuzzer run of every fuzz target (docs/validation.md §9).
#   scripts/test.sh          everything (what CI runs)
#   scripts/test.sh --fast   CTest only, for a quick look while developing; CI never uses it
set -euo pipefail
cd "$(dirname "$0")/.."
fast=0
case "${1:-}" in
  "") ;;
  --fast) fast=1 ;;
  *) echo "test.sh: unknown option $1 (expected --fast or nothing)" >&2; exit 2 ;;
esac
start=$(date +%s)
scripts/setup.sh
ctest --test-dir build --output-on-failure -j"$(nproc)"
ctest_done=$(date +%s)
if [ "$fast" -eq 0 ]; then
  # The sanitizer build (build-fuzz/) is shared by both steps: it is built once.
  scripts/sanitize.sh --quick
  # 10 s per target with a fixed seed (longer runs: scripts/fuzz.sh).  The
  # seed does not make runs repeatable across machines: libFuzzer's mutations
  # depend on how many inputs run in the time (docs/validation.md, "Reliability").
  scripts/fuzz.sh --seconds 10 --seed 1
fi
end=$(date +%s)
echo "test.sh: setup + build + ctest $((ctest_done - start)) s, sanitizers + fuzzing $((end - ctest_done)) s" >&2
