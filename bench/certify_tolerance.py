#!/usr/bin/env python3
"""What ``invert --certify-tolerance E`` buys free mode, on a coarse and a fine table.

One 1600 x 1200 8-bit frame (``lutgen scene --d0 118 --gain 0.95``, 1 DN, the
frame of bench/end_to_end.py) inverted in free mode (``--mode free --gain
0.95``) on the coarse table ``--d0 100:140:0.5 --theta=-10.5:10.5:0.1
--roughness 10:60:2`` (0.44 M nodes) and the fine table ``--d0 100:140:0.1
--theta=-10.5:10.5:0.02 --roughness 0:75:1`` (32 M nodes), each at E = 0
(exact), 0.005 and 0.01 ΔE00: whole-process wall time, the solve stage, and
against E = 0 the share of pixels whose node differs, the largest and mean
ΔE00 excess, and the RMS change of θm and D::

    /usr/bin/python3 bench/certify_tolerance.py [--build build] [--tolerances 0,0.005,0.01]

Writes bench/results/certify_tolerance.md.  Needs about 5 GB of memory for
the fine table; a few minutes on 2 cores.  Time it on a quiet machine.
"""
import argparse
import datetime
import os
import sys
import tempfile

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from process_timing import run, stage_seconds, write_report  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLES = {"coarse (0.44 M nodes)": ["--d0=100:140:0.5", "--theta=-10.5:10.5:0.1", "--roughness=10:60:2"],
          "fine (32 M nodes)": ["--d0=100:140:0.1", "--theta=-10.5:10.5:0.02", "--roughness=0:75:1"]}


def answers(out):
    with h5py.File(f"{out}/result.h5", "r") as f:
        return {k: f[k][...] for k in ("theta_m_deg", "thickness_nm", "delta_e00", "mask")}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--tolerances", default="0,0.005,0.01")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "certify_tolerance.md"))
    a = ap.parse_args()
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    tolerances = [float(t) for t in a.tolerances.split(",")]
    if tolerances[0] != 0:
        sys.exit("certify_tolerance: the first tolerance must be 0 (the exact reference)")
    rows = []
    with tempfile.TemporaryDirectory(prefix="certify_tolerance_") as work:
        scene = f"{work}/scene"
        run([lutgen, "scene", "--out", scene, "--width", "1600", "--height", "1200", "--d0", "118", "--gain", "0.95",
             "--quiet"], "certify_tolerance")
        for name, axes in TABLES.items():
            table = f"{work}/table.h5"
            run([lutgen, "table", "--out", table, "--quiet"] + axes, "certify_tolerance")
            ref = None
            # A first E = 0 run warms the page cache (its table read and index build are slower); not reported.
            run([invert, "--image", f"{scene}/image.png", "--table", table, "--out", f"{work}/warm", "--mode", "free",
                 "--gain", "0.95", "--quicklooks", "none"], "certify_tolerance")
            for e in tolerances:
                out = f"{work}/out_{e:g}"
                wall, err = run([invert, "--image", f"{scene}/image.png", "--table", table, "--out", out, "--mode",
                                 "free", "--gain", "0.95", "--quicklooks", "none", "--certify-tolerance", f"{e:g}"],
                                "certify_tolerance")
                got = answers(out)
                st = stage_seconds(err)
                if ref is None:
                    ref = got
                valid = (ref["mask"] == 0) & (got["mask"] == 0)
                moved = valid & (got["theta_m_deg"] != ref["theta_m_deg"]) | valid & (
                    got["thickness_nm"] != ref["thickness_nm"])
                # Proved answers: the exact minimum within --certify-max-de (1 ΔE00, the default).
                proved = valid & (ref["delta_e00"] <= 1.0)
                excess = (got["delta_e00"] - ref["delta_e00"])[proved]
                beyond = (got["delta_e00"] - ref["delta_e00"])[valid & ~proved]
                dt = (got["theta_m_deg"] - ref["theta_m_deg"])[valid]
                dd = (got["thickness_nm"] - ref["thickness_nm"])[valid]
                rows.append(f"| {name} | {e:g} | {wall:.2f} | {st.get('build_index', float('nan')):.2f} | "
                            f"{st.get('solve_pixels', float('nan')):.2f} | {100 * moved.sum() / valid.sum():.3f} % | "
                            f"{excess.max():.4f} | {excess.mean():.2e} | "
                            f"{beyond.max() if beyond.size else 0:.4f} ({beyond.size} px) | "
                            f"{np.sqrt((dt ** 2).mean()):.4f} | {np.sqrt((dd ** 2).mean()):.4f} |")
                print(rows[-1], flush=True)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    lines = ["# Free mode with a certify tolerance", "",
             f"{now}, {os.cpu_count()} cores; `bench/certify_tolerance.py --tolerances {a.tolerances}`.  Frame "
             "1600 x 1200 8-bit (`lutgen scene --d0 118 --gain 0.95`, 1 DN), `invert --mode free --gain 0.95 "
             "--quicklooks none --certify-tolerance E`, one whole process each.  Against E = 0 on the same table: "
             "pixels whose node (θm or D) differs; the largest and mean ΔE00 excess of the answer over the proved "
             "pixels (exact minimum within `--certify-max-de`, 1 ΔE00: the excess must be at most E) and the "
             "largest beyond that limit (not proved in either run); the RMS change of θm and D over the valid "
             "pixels.", "",
             "| table | E (ΔE00) | wall (s) | build_index (s) | solve_pixels (s) | pixels moved | max excess | "
             "mean excess | max excess beyond the proof limit | θm RMS change (°) | D RMS change (nm) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    write_report(a.out, lines + rows)
    print("\n".join(lines + rows))


if __name__ == "__main__":
    main()
