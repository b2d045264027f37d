#!/usr/bin/env python3
"""What the intervals, the noise model and the per-pixel SDs cost paper mode.

Times ``invert`` (paper mode, the defaults) on the paper-sized table (161 x
481 x 40 = 3.1 M nodes) and a 1600 x 1200 8-bit frame, interleaved, best of
--repeat whole processes each, against an ``invert`` built from an earlier
commit (``--base-invert``; e.g. the commit before the intervals were given
a stated level and the noise model was added):

    git worktree add /tmp/base 20b679c && cmake -S /tmp/base -B /tmp/base/build -DCMAKE_BUILD_TYPE=Release \\
        && cmake --build /tmp/base/build -j2 --target invert invert-core
    /usr/bin/python3 bench/interval_cost.py --base-invert /tmp/base/build/invert/invert [--repeat 5]

and against this build with ``--simulated-bias off`` (SIMEX's widening alone)
and with ``--noise-bias off`` (neither bias in the intervals).  Writes a Markdown file
(default bench/results/interval_cost.md) with the stages of each.
"""
import argparse
import datetime
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from process_timing import run as run_timed, stage_seconds, write_report  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLE = ["--d0=100:180:0.5", "--theta=-12:12:0.05", "--roughness=0:78:2"]


def run(cmd):
    return run_timed(cmd, "interval_cost")


def stages(stderr):
    """invert's stages, in order."""
    return ", ".join(f"{k} {v:.3f}" for k, v in stage_seconds(stderr).items())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base-invert", required=True, help="invert built from the earlier commit")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "interval_cost.md"))
    a = ap.parse_args()
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    with tempfile.TemporaryDirectory(prefix="interval_cost_") as work:
        table, scene = f"{work}/table.h5", f"{work}/scene"
        run([lutgen, "table", "--out", table] + TABLE)
        run([lutgen, "scene", "--out", scene, "--width", "1600", "--height", "1200", "--d0", "118", "--gain", "0.95",
             "--quiet"])
        jobs = {
            "earlier commit (`--base-invert`)": [a.base_invert],
            "this build, defaults": [invert],
            "this build, `--simulated-bias off`": [invert, "--simulated-bias", "off"],
            "this build, `--noise-bias off`": [invert, "--noise-bias", "off"],
        }
        best = {k: (float("inf"), "") for k in jobs}
        for _ in range(a.repeat):  # interleaved, so that load falls on every job alike
            for k, cmd in jobs.items():
                t, err = run(cmd + ["--image", f"{scene}/image.png", "--table", table, "--out", f"{work}/out"])
                if t < best[k][0]:
                    best[k] = (t, err)
    base = best["earlier commit (`--base-invert`)"][0]
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = [f"# Paper mode's cost of the intervals, the noise model and the per-pixel SDs", "",
             f"{now}, {os.cpu_count()} cores; `bench/interval_cost.py --repeat {a.repeat}` (best of {a.repeat} whole "
             f"processes, interleaved). Table `{' '.join(TABLE)}`, frame 1600 x 1200 8-bit (`lutgen scene --d0 118 "
             "--gain 0.95`).", "", "| job | wall (s) | / earlier commit | stages (s) |", "|---|---|---|---|"]
    for k, (t, err) in best.items():
        lines.append(f"| {k} | {t:.3f} | {t / base:.3f} | {stages(err)} |")
    write_report(a.out, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
