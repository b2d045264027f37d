#!/usr/bin/env python3
"""What the flat-field and dark-frame correction costs paper mode.

Times ``invert`` (paper mode, the defaults) on the paper-sized table (161 x
481 x 40 = 3.1 M nodes) and the 1600 x 1200 8-bit frame of
bench/end_to_end.py (``lutgen scene --d0 118 --gain 0.95``) with a dark level
of 6 codes and its flat and dark frames (``--dark-level 6 --flat-frames``),
and the same frame with per-channel vignetting (15/13/11 % about the centre):
whole processes, interleaved, best of --repeat each, without the correction,
with ``--flat-field`` alone and with ``--flat-field --dark-frame``::

    /usr/bin/python3 bench/flat_field_cost.py [--repeat 3] [--build build]

Writes a Markdown file (default bench/results/flat_field_cost.md) with the
ratio to the uncorrected run and each job's largest stages.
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
FRAMES = {"even light, dark level 6": [],
          "vignetting 15/13/11 %, dark level 6": ["--vignetting-rgb", "0.15,0.13,0.11"]}


def run(cmd):
    return run_timed(cmd, "flat_field_cost")


def stages(stderr):
    """The largest six of invert's stages."""
    top = sorted(stage_seconds(stderr).items(), key=lambda kv: -kv[1])[:6]
    return ", ".join(f"{k} {v:.3f}" for k, v in top)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "flat_field_cost.md"))
    a = ap.parse_args()
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    rows = []
    with tempfile.TemporaryDirectory(prefix="flat_field_cost_") as work:
        table = f"{work}/table.h5"
        run([lutgen, "table", "--out", table, "--quiet"] + TABLE)
        for frame, extra in FRAMES.items():
            scene = f"{work}/scene"
            run([lutgen, "scene", "--out", scene, "--width", "1600", "--height", "1200", "--d0", "118", "--gain",
                 "0.95", "--dark-level", "6", "--flat-frames", "--quiet"] + extra)
            jobs = {"no correction": [],
                    "`--flat-field`": ["--flat-field", f"{scene}/flat.png"],
                    "`--flat-field --dark-frame`": ["--flat-field", f"{scene}/flat.png", "--dark-frame",
                                                    f"{scene}/dark.png"]}
            best = {k: (float("inf"), "") for k in jobs}
            for _ in range(a.repeat):  # interleaved, so that load falls on every job alike
                for k, opts in jobs.items():
                    t, err = run([invert, "--image", f"{scene}/image.png", "--table", table, "--out", f"{work}/out",
                                  *opts])
                    if t < best[k][0]:
                        best[k] = (t, err)
            base = best["no correction"][0]
            for k, (t, err) in best.items():
                rows.append(f"| {frame} | {k} | {t:.3f} | {t / base:.2f} | {stages(err)} |")
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = ["# Paper mode's cost of the flat-field and dark-frame correction", "",
             f"{now}, {os.cpu_count()} cores; `bench/flat_field_cost.py --repeat {a.repeat}` (best of {a.repeat} "
             f"whole processes, interleaved). Table `{' '.join(TABLE)}`, frames 1600 x 1200 8-bit (`lutgen scene "
             "--d0 118 --gain 0.95 --dark-level 6 --flat-frames` and the vignetting). Without the correction the "
             "vignetted frame's gain field is fitted (the field check finds the light uneven).", "",
             "| frame | job | wall (s) | / no correction | largest stages (s) |", "|---|---|---|---|---|", *rows]
    write_report(a.out, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
