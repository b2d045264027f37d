#!/usr/bin/env bash
# lutgen throughput: the Google Benchmark program, then `lutgen table`
# end to end (generate + step check + write, whole-process wall time) on the
# issue-12 grid of 161 x 481 x 40 = 3.1 M nodes, against the independent numpy
# reference bench/numpy_table.py on the same grid (its time and its agreement
# with the table), and the ratio of the two.
#   scripts/bench_lutgen.sh            # writes bench/results/lutgen.txt
#   BUILD_DIR=/tmp/build scripts/bench_lutgen.sh
# Timings are best of N (the machine is shared; ratios come from one run).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
python=/usr/bin/python3  # Debian's, with numpy and h5py
mkdir -p bench/results
out=bench/results/lutgen.txt
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
grid=(--d0 100:180:0.5 --theta=-12:12:0.05 --roughness 0:78:2)
substrate=tests/data/optics/Ti_Rakic1998_LD.yml  # a file both programs read (numpy_table.py's default)

# best_wall N CMD...: runs CMD N times and prints the best whole-process wall
# time in seconds; the last run's stdout is kept in $work/stdout.
best_wall() {
  "$python" - "$work/stdout" "$@" <<'EOF'
import subprocess, sys, time
stdout_path, n, cmd = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
best = float("inf")
for _ in range(n):
    start = time.perf_counter()
    run = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True)
    best = min(best, time.perf_counter() - start)
with open(stdout_path, "w") as f:
    f.write(run.stdout)
print(f"{best:.4f}")
EOF
}

{
  echo "# $(date -u +%Y-%m-%dT%H:%M:%SZ) on $(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
  echo "# load average before the run: $(cut -d' ' -f1-3 /proc/loadavg)"
  "$build"/bench/bench_lutgen --benchmark_min_time=0.5 2>/dev/null
  echo
  echo "# lutgen table, 161 x 481 x 40 nodes, default settings, end to end (whole-process wall time, best of 5)"
  lutgen_s=$(best_wall 5 "$build"/lutgen/lutgen table --out "$work/t.h5" "${grid[@]}" --quiet)
  grep -E '^(generate_s|step_check|write_s|total_s):' "$work/stdout" | sed 's/^/lutgen_last_run /'
  echo "lutgen_wall_s: $lutgen_s"
  echo
  echo "# numpy reference, bench/numpy_table.py, same grid (whole process: interpreter, imports, inputs, compute; best of 3)"
  numpy_s=$(best_wall 3 "$python" bench/numpy_table.py "${grid[@]}")
  grep -E '^numpy_compute_s:' "$work/stdout"
  numpy_compute_s=$(awk '/^numpy_compute_s:/ {print $2}' "$work/stdout")
  echo "numpy_wall_s: $numpy_s"
  echo
  echo "# agreement: lutgen table with --substrate $substrate (the file numpy_table.py reads) against the reference"
  "$build"/lutgen/lutgen table --out "$work/s.h5" "${grid[@]}" --substrate "$substrate" --quiet >/dev/null
  "$python" bench/numpy_table.py "${grid[@]}" --table "$work/s.h5" | grep -E '^(valid_nodes|max_abs_delta_lab|validity_mismatches):'
  echo
  echo "# ratios (target: lutgen table >= 4x the numpy reference)"
  "$python" -c "print(f'numpy_wall_s / lutgen_wall_s: {$numpy_s / $lutgen_s:.2f}')"
  "$python" -c "print(f'numpy_compute_s / lutgen_wall_s: {$numpy_compute_s / $lutgen_s:.2f}')"
} | tee "$out"
