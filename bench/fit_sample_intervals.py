#!/usr/bin/env python3
"""How the joint fit's intervals narrow with its fit sample, and what that costs.

One 1600 x 1200 8-bit frame (``lutgen scene --d0 118 --gain 0.95``, the frame
of bench/end_to_end.py) on the paper-sized table, inverted at the defaults
with ``--fit-sample N`` for N = 4096 (the default) and larger samples: per N
the distinct colours the sample holds, each global's interval half-width and
standard error, whether the interval holds the truth, the joint fit's time
and the whole process's::

    /usr/bin/python3 bench/fit_sample_intervals.py [--build build] [--samples 4096,9600,16384,65536]

Writes bench/results/fit_sample_intervals.md.  Time it on a quiet machine.
"""
import argparse
import datetime
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from process_timing import run, stage_seconds, write_report  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLE = ["--d0=100:180:0.5", "--theta=-12:12:0.05", "--roughness=0:78:2"]
TRUTH = {"d0_nm": 118.0, "roughness": 30.0, "gain": 0.95}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--samples", default="4096,9600,16384,65536")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "fit_sample_intervals.md"))
    a = ap.parse_args()
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    samples = [int(s) for s in a.samples.split(",")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="fit_sample_") as work:
        table, scene = f"{work}/table.h5", f"{work}/scene"
        run([lutgen, "table", "--out", table, "--quiet"] + TABLE, "fit_sample_intervals")
        run([lutgen, "scene", "--out", scene, "--width", "1600", "--height", "1200", "--d0", "118", "--gain", "0.95",
             "--quiet"], "fit_sample_intervals")
        for n in samples:
            out = f"{work}/out_{n}"
            wall, err = run([invert, "--image", f"{scene}/image.png", "--table", table, "--out", out, "--fit-sample",
                             str(n), "--quicklooks", "none"], "fit_sample_intervals")
            gf = json.load(open(f"{out}/summary.json"))["global_fit"]
            profiles = gf["profiles"]
            cells = []
            for g in ("d0_nm", "roughness", "gain"):
                p = profiles[g]
                lo, hi = p["interval"]
                cells.append(f"{(hi - lo) / 2:.4g} / {p['standard_error']:.3g} / "
                             f"{'yes' if lo <= TRUTH[g] <= hi else 'no'}")
            rows.append(f"| {n} | {gf['sample_colours']} | " + " | ".join(cells) +
                        f" | {stage_seconds(err).get('fit_joint', float('nan')):.2f} | {wall:.2f} |")
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = ["# The joint fit's intervals against its fit sample", "",
             f"{now}, {os.cpu_count()} cores; `bench/fit_sample_intervals.py --samples {a.samples}`. Table "
             f"`{' '.join(TABLE)}`, one 1600 x 1200 8-bit frame (`lutgen scene --d0 118 --gain 0.95`, truth D0 118, "
             "alpha 30, g 0.95), `invert` at the defaults with `--fit-sample N`.  Each global: the interval's "
             "half-width / its standard error / whether it holds the truth.", "",
             "| --fit-sample | sample colours | D0 (nm) | alpha | g | fit_joint (s) | whole process (s) |",
             "|---|---|---|---|---|---|---|", *rows]
    write_report(a.out, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
