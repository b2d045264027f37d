#!/usr/bin/env python3
"""Many frames of one sample: one batch process against one process per frame.

Makes the joint-fit study's table (``--d0 100:140:0.5 --theta=-10.5:10.5:0.1
--roughness 4:62:2``) and N frames of S x S pixels of one sample (``lutgen
scene``, the same D0 / alpha / gain, a different seed per frame), then times,
whole processes, in one run:

- ``separate``: N ``invert --image F --table T --out DIR`` processes, one after
  another, each with every core (what a user without --images runs);
- ``batch``: one ``invert --images LIST`` (the table read and the index built
  once, frames inverted in parallel, globals per frame);
- ``batch_serial``: the same with ``--frames-at-once 1`` (one frame after
  another, every thread on each), which separates what the process saves
  from what running a frame per core saves;
- ``shared``: the same with ``--shared-globals`` (one joint fit over a sample
  drawn from every frame);
- both batches again with ``--interval-de 0.005`` (untimed): the former
  default's fixed ΔE00 floor, which more data could not narrow.

Checked in the same run: every frame's ``theta_m_deg`` and ``thickness_nm``
of ``batch`` equal the separate run's (bit for bit, NaN where masked), and the
widths of the globals' intervals of ``shared`` against the narrowest of any
single frame, at the defaults (no floor) and with the former floor. Writes a Markdown file (default bench/results/batch.md).

    OMP_WAIT_POLICY=PASSIVE /usr/bin/python3 bench/batch_timing.py [--quick] [--frames N] [--size S]
                     [--build build] [--out FILE]

On a machine whose cores other jobs also use, libgomp's default busy waiting
makes every multi-threaded process several times slower (measured here: one
128 x 128 invert 1.94 s, 0.88 s with PASSIVE); the header records the policy.
"""
import argparse
import datetime
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

TABLE = ["--d0", "100:140:0.5", "--theta=-10.5:10.5:0.1", "--roughness", "4:62:2"]
SCENE = ["--d0", "118", "--roughness", "30", "--gain", "0.8", "--noise", "1"]
GLOBALS = ("d0_nm", "roughness", "gain")


def run(cmd, ok=(0,)):
    """Runs cmd; returns wall seconds; a failure stops the study."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode not in ok:
        sys.exit(f"batch_timing: {' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return wall


def maps(result_h5):
    with h5py.File(result_h5, "r") as f:
        return {k: f[k][...] for k in ("theta_m_deg", "thickness_nm")}


def same(a, b):
    """Bit-equal float maps, NaN equal to NaN."""
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def interval_widths(summary):
    """{global: interval width} of one batch_summary.json frame."""
    return {g: summary["intervals"][g]["interval"][1] - summary["intervals"][g]["interval"][0]
            for g in GLOBALS if g in summary.get("intervals", {})}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 frames of 128 x 128 (a check, not a measurement)")
    ap.add_argument("--frames", type=int, help="number of frames (default 50; quick 6)")
    ap.add_argument("--size", type=int, help="frame side in pixels (default 512; quick 128)")
    ap.add_argument("--build", default="build", help="the CMake build folder")
    ap.add_argument("--out", help="markdown results file (default bench/results/batch[_quick].md)")
    a = ap.parse_args()
    n = a.frames or (6 if a.quick else 50)
    size = a.size or (128 if a.quick else 512)
    if n < 2 or size < 16:
        sys.exit(f"batch_timing: --frames {n} --size {size}: expected at least 2 frames of at least 16 px")
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    for exe in (lutgen, invert):
        if not os.access(exe, os.X_OK):
            sys.exit(f"batch_timing: {exe} is not built (cmake --build {a.build})")
    out_path = a.out or ("bench/results/batch_quick.md" if a.quick else "bench/results/batch.md")
    work = tempfile.mkdtemp(prefix="fc_batch_")
    try:
        table = f"{work}/table.h5"
        run([lutgen, "table", "--out", table, *TABLE, "--quiet"])
        frames = []
        for i in range(n):
            d = f"{work}/frame_{i:03d}"
            os.makedirs(d)
            run([lutgen, "scene", "--out", d, "--width", str(size), "--height", str(size), *SCENE,
                 "--seed", str(i + 1), "--quiet"])
            frames.append(f"{d}/image.png")
        listing = f"{work}/frames.txt"
        with open(listing, "w") as f:
            f.write("".join(p + "\n" for p in frames))

        os.makedirs(f"{work}/separate")
        t_separate = 0.0
        for i, img in enumerate(frames):
            t_separate += run([invert, "--image", img, "--table", table, "--out", f"{work}/separate/{i:03d}"])
        t_batch = run([invert, "--images", listing, "--table", table, "--out", f"{work}/batch"])
        t_serial = run([invert, "--images", listing, "--table", table, "--out", f"{work}/batch_serial",
                        "--frames-at-once", "1"])
        t_shared = run([invert, "--images", listing, "--table", table, "--out", f"{work}/shared", "--shared-globals"])

        # The intervals with the former default's ΔE00 floor (--interval-de
        # 0.005), which caps both and which more data cannot narrow.
        run([invert, "--images", listing, "--table", table, "--out", f"{work}/batch0", "--interval-de", "0.005"])
        run([invert, "--images", listing, "--table", table, "--out", f"{work}/shared0", "--shared-globals",
             "--interval-de", "0.005"])
        batch = json.load(open(f"{work}/batch/batch_summary.json"))["frames"]
        identical = 0
        for i, fr in enumerate(batch):
            if fr["status"] != "ok":
                sys.exit(f"batch_timing: frame {fr['image']} failed in the batch: {fr['error']}")
            mb, ms = maps(f"{work}/batch/{fr['folder']}/result.h5"), maps(f"{work}/separate/{i:03d}/result.h5")
            identical += all(same(mb[k], ms[k]) for k in mb)
        width_rows = []
        for label, per_frame, shared_dir in (("defaults (no floor)", "batch", "shared"),
                                             ("--interval-de 0.005 (former floor)", "batch0", "shared0")):
            frames_w = [interval_widths(fr) for fr in json.load(open(f"{work}/{per_frame}/batch_summary.json"))["frames"]]
            shared_w = interval_widths(json.load(open(f"{work}/{shared_dir}/batch_summary.json"))["shared_globals"])
            for g in GLOBALS:
                ws = sorted(w[g] for w in frames_w if g in w)
                width_rows.append(f"| {label} | {g} | {shared_w.get(g, float('nan')):.4g} | {ws[0]:.4g} | "
                                  f"{ws[len(ws) // 2]:.4g} / {ws[-1]:.4g} | {'yes' if shared_w.get(g, 1e300) < ws[0] else 'no'} |")
        now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        load = " ".join(open("/proc/loadavg").read().split()[:3])
        lines = [
            f"# Batch inversion, {n} frames of {size} x {size} ({'quick' if a.quick else 'full'})",
            "",
            f"{now}, {os.cpu_count()} cores, load average before the run {load}, "
            f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', '(unset)')}; `bench/batch_timing.py`, "
            f"one run each. Table `{' '.join(TABLE)}`; frames `lutgen scene {' '.join(SCENE)} --seed 1..{n}`.",
            "",
            "| job | wall (s) | per frame (s) | vs separate |",
            "|---|---|---|---|",
            f"| {n} separate `invert` processes | {t_separate:.2f} | {t_separate / n:.3f} | 1.00× |",
            f"| one `invert --images --frames-at-once 1` (one frame after another, every thread on it) | "
            f"{t_serial:.2f} | {t_serial / n:.3f} | {t_separate / t_serial:.2f}× |",
            f"| one `invert --images` (globals per frame; a frame per thread, the default) | {t_batch:.2f} | "
            f"{t_batch / n:.3f} | {t_separate / t_batch:.2f}× |",
            f"| one `invert --images --shared-globals` | {t_shared:.2f} | {t_shared / n:.3f} | "
            f"{t_separate / t_shared:.2f}× |",
            "",
            f"Frames whose θm and D maps of the batch equal the separate run's bit for bit: {identical} of {n}.",
            "",
            "Widths of the globals' intervals: one fit over every frame (`--shared-globals`) against each frame's own.",
            "",
            "| interval rule | global | shared | narrowest frame | frames' median / max | shared narrower |",
            "|---|---|---|---|---|---|",
        ] + width_rows
        text = "\n".join(lines) + "\n"
        tmp = out_path + ".tmp"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, out_path)
        print(text)
        if identical != n:
            sys.exit(f"batch_timing: {n - identical} frames differ between the batch and the separate runs")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
