#!/usr/bin/env python3
"""What the frame checks and the fitted fields cost paper mode.

Times ``invert`` (paper mode, the defaults) on the paper-sized table (161 x
481 x 40 = 3.1 M nodes) and three 1600 x 1200 8-bit frames — in-model, with a
D0 gradient of 4 nm across it, and with 15 % vignetting — against an
``invert`` built from an earlier commit (``--base-invert``, e.g. the commit
before the outlier mask, the model check, the field check and the field fit),
interleaved, best of --repeat whole processes each, and this build with
``--field-check off``::

    git worktree add /tmp/base ab451ba && cmake -S /tmp/base -B /tmp/base/build -DCMAKE_BUILD_TYPE=Release \\
        && cmake --build /tmp/base/build -j2 --target invert invert-core
    /usr/bin/python3 bench/frame_checks_cost.py --base-invert /tmp/base/build/invert/invert [--repeat 3]

Writes a Markdown file (default bench/results/frame_checks_cost.md) with the
stages of each; the targets it reports against: the checks add at most 15 %
on the in-model frame, a fitted field at most 2x the earlier commit.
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
FRAMES = {"in-model": [], "D0 gradient 4 nm": ["--d0-gradient", "4"], "vignetting 15 %": ["--vignetting", "0.15"]}


def run(cmd):
    return run_timed(cmd, "frame_checks_cost")


def stages(stderr):
    """The largest six of invert's stages."""
    top = sorted(stage_seconds(stderr).items(), key=lambda kv: -kv[1])[:6]
    return ", ".join(f"{k} {v:.3f}" for k, v in top)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base-invert", required=True, help="invert built from the earlier commit")
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "frame_checks_cost.md"))
    a = ap.parse_args()
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    rows = []
    with tempfile.TemporaryDirectory(prefix="frame_checks_cost_") as work:
        table = f"{work}/table.h5"
        run([lutgen, "table", "--out", table] + TABLE)
        for frame, extra in FRAMES.items():
            scene = f"{work}/scene"
            run([lutgen, "scene", "--out", scene, "--width", "1600", "--height", "1200", "--d0", "118", "--gain",
                 "0.95", "--quiet"] + extra)
            jobs = {"earlier commit": [a.base_invert], "this build": [invert],
                    "this build, `--field-check off`": [invert, "--field-check", "off"]}
            best = {k: (float("inf"), "") for k in jobs}
            for _ in range(a.repeat):  # interleaved, so that load falls on every job alike
                for k, cmd in jobs.items():
                    t, err = run(cmd + ["--image", f"{scene}/image.png", "--table", table, "--out", f"{work}/out"])
                    if t < best[k][0]:
                        best[k] = (t, err)
            base = best["earlier commit"][0]
            for k, (t, err) in best.items():
                rows.append(f"| {frame} | {k} | {t:.3f} | {t / base:.2f} | {stages(err)} |")
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = ["# Paper mode's cost of the frame checks and the fitted fields", "",
             f"{now}, {os.cpu_count()} cores; `bench/frame_checks_cost.py --repeat {a.repeat}` (best of {a.repeat} "
             f"whole processes, interleaved). Table `{' '.join(TABLE)}`, frames 1600 x 1200 8-bit (`lutgen scene "
             "--d0 118 --gain 0.95` and the departure). Targets: the checks add at most 15 % on the in-model frame; "
             "a fitted field costs at most 2x the earlier commit.", "",
             "| frame | job | wall (s) | / earlier commit | largest stages (s) |", "|---|---|---|---|---|", *rows]
    write_report(a.out, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
