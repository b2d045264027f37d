#!/usr/bin/env python3
"""Whole processes, as the user waits for them.

Makes the paper-sized table (161 x 481 x 40 = 3.1 M nodes) and a 1600 x 1200
8-bit frame once, then times, best of --repeat runs each, in one run:

- ``lutgen table`` at its defaults (uncompressed), with ``--deflate 1``, and
  with ordinary 4 KiB pages (``FILMCOLOR_HUGE_PAGES=0``, common/cli/huge_pages.h)
  (its stages ``generate_s``, ``write_s`` and ``total_s``, and the file size);
- the numpy reference of the same table (``bench/numpy_table.py``, a process
  of its own: interpreter, imports, inputs, compute, nothing written);
- ``invert --mode free --gain G`` at its defaults (``--search certified``,
  the exact CIEDE2000 minimum), on the deflated table, with ordinary pages,
  with the approximate kd-tree (``--search kdtree`` at its default k = 32 and
  at k = 8), with the certified proof's limit raised to 2 ΔE00
  (``--certify-max-de 2``), and with every output on (``--quicklooks all
  --ambiguity on``);
- free mode on a frame of uniformly random 8-bit colours (nothing like a
  film: the worst case of the certified search, whose work its
  ``--certify-max-de`` limit bounds) at the defaults, with ``--search
  kdtree`` and with ``--certify-max-de 2``;
- ``invert`` in its default paper mode (the joint global fit);
- the straightforward design (``bench_straightforward``: one FLANN query per
  pixel on the raw table, k = 8, CIEDE2000 re-rank, no colour cache; reading
  included, writing not, so its time is a lower bound) and the ratios.

Wall times are the whole process (``time.perf_counter`` around the
subprocess); invert's own stages come from its stderr.  Free mode's answers
are compared with the straightforward design's per pixel: the share of
pixels whose ΔE00 is at most the straightforward one + 0.01; and the
approximate kd-tree runs' with the default's, which is the exact CIEDE2000
minimum by proof: the share of pixels where the kd-tree found that minimum.

    /usr/bin/python3 bench/end_to_end.py [--quick] [--build build] [--repeat 3]
                     [--out bench/results/end_to_end.md]
"""
import argparse
import datetime
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np
import tifffile

# The table's axes, as `--d0=… --theta=… --roughness=…` for lutgen table and bench/numpy_table.py alike.
FULL = {"table": ["--d0=100:180:0.5", "--theta=-12:12:0.05", "--roughness=0:78:2"], "size": (1600, 1200)}
QUICK = {"table": ["--d0=100:140:1", "--theta=-12:12:0.1", "--roughness=0:78:4"], "size": (320, 240)}
# The side of the random-colour frame (full, quick).
NOISE_SIDE = {"full": 128, "quick": 32}
GAIN = "0.95"


def run(cmd, env=None):
    """Runs cmd (with `env` added to the environment); returns (wall seconds, stdout, stderr); a failure stops the study."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"end_to_end: {' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
    return wall, p.stdout, p.stderr


def best_of(cmd, repeat, env=None):
    """The fastest of `repeat` runs: (wall, stdout, stderr)."""
    return min((run(cmd, env) for _ in range(repeat)), key=lambda r: r[0])


def key_values(text):
    """`name: value` lines (lutgen, bench_straightforward) as floats."""
    out = {}
    for m in re.finditer(r"^(\w+): ([-+0-9.eE]+)", text, re.M):
        out[m.group(1)] = float(m.group(2))
    return out


def invert_stages(stderr):
    """invert's `invert: STAGE SECONDS s` lines, in order."""
    return [(m.group(1), float(m.group(2))) for m in re.finditer(r"^invert: (\w+) ([-+0-9.eE]+) s$", stderr, re.M)]


def stage_table(rows):
    """Markdown rows `| job | wall | stages |`."""
    lines = ["| job | wall (s) | stages (s) |", "|---|---|---|"]
    for job, wall, stages in rows:
        lines.append(f"| {job} | {wall:.3f} | " + ", ".join(f"{k} {v:.3f}" for k, v in stages) + " |")
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small table and frame, one run each (CI)")
    ap.add_argument("--build", default="build", help="the CMake build folder")
    ap.add_argument("--repeat", type=int, default=3, help="runs per job; the fastest is reported")
    ap.add_argument("--out", help="markdown results file (default bench/results/end_to_end[_quick].md)")
    a = ap.parse_args()
    spec = QUICK if a.quick else FULL
    repeat = 1 if a.quick else a.repeat
    lutgen, invert = f"{a.build}/lutgen/lutgen", f"{a.build}/invert/invert"
    straight = f"{a.build}/bench/bench_straightforward"
    out_path = a.out or ("bench/results/end_to_end_quick.md" if a.quick else "bench/results/end_to_end.md")
    for exe in (lutgen, invert, straight):
        if not os.access(exe, os.X_OK):
            sys.exit(f"end_to_end: {exe} is not built (cmake --build {a.build})")
    work = tempfile.mkdtemp(prefix="fc_e2e_")
    try:
        table, scene = f"{work}/table.h5", f"{work}/scene"
        os.makedirs(scene)
        w, h = spec["size"]
        run([lutgen, "scene", "--out", scene, "--width", str(w), "--height", str(h), "--d0", "118", "--gain", GAIN,
             "--quiet"])
        image = f"{scene}/image.png"
        side = NOISE_SIDE["quick" if a.quick else "full"]
        noise = f"{work}/random_colours.tiff"
        tifffile.imwrite(noise, np.random.default_rng(1).integers(0, 256, (side, side, 3), dtype=np.uint8),
                         photometric="rgb")
        rows, lines = [], []
        lut = {}
        small_pages = {"FILMCOLOR_HUGE_PAGES": "0"}
        deflated = f"{work}/table_deflate1.h5"
        for label, path, extra, env in (("defaults", table, [], None),
                                        ("--deflate 1", deflated, ["--deflate", "1"], None),
                                        ("defaults, 4 KiB pages", table, [], small_pages)):
            wall, out, _ = best_of([lutgen, "table", "--out", path, *spec["table"], "--quiet", *extra], repeat, env)
            kv = key_values(out)
            lut[label] = (wall, kv, os.path.getsize(path))
            rows.append((f"lutgen table, {label} ({os.path.getsize(path) / 1e6:.1f} MB)", wall,
                         [(k, kv[k]) for k in ("generate_s", "write_s", "total_s") if k in kv]))
        numpy_wall, out, _ = best_of([sys.executable, os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                                   "numpy_table.py"), *spec["table"]], repeat)
        rows.append(("numpy reference of the same table (`bench/numpy_table.py`, writes nothing)", numpy_wall,
                     [(k, v) for k, v in key_values(out).items() if k == "numpy_compute_s"]))
        jobs = {
            "free": (["--mode", "free", "--gain", GAIN], table, None),
            "free_deflated": (["--mode", "free", "--gain", GAIN], deflated, None),
            "free_small_pages": (["--mode", "free", "--gain", GAIN], table, small_pages),
            "free_kdtree": (["--mode", "free", "--gain", GAIN, "--search", "kdtree"], table, None),
            "free_kdtree8": (["--mode", "free", "--gain", GAIN, "--search", "kdtree", "--knn", "8"], table, None),
            "free_limit2": (["--mode", "free", "--gain", GAIN, "--certify-max-de", "2"], table, None),
            "noise": (["--mode", "free", "--gain", "1"], table, None, noise),
            "noise_kdtree": (["--mode", "free", "--gain", "1", "--search", "kdtree"], table, None, noise),
            "noise_limit2": (["--mode", "free", "--gain", "1", "--certify-max-de", "2"], table, None, noise),
            "free_all": (["--mode", "free", "--gain", GAIN, "--quicklooks", "all", "--ambiguity", "on"], table, None),
            "paper": ([], table, None),
            "paper_small_pages": ([], table, small_pages),
        }
        names = {"free": "invert --mode free (defaults: --search certified, exact)",
                 "free_deflated": "invert --mode free, the --deflate 1 table",
                 "free_small_pages": "invert --mode free, 4 KiB pages",
                 "free_kdtree": "invert --mode free --search kdtree (k = 32, approximate)",
                 "free_kdtree8": "invert --mode free --search kdtree --knn 8 (approximate)",
                 "free_limit2": "invert --mode free --certify-max-de 2",
                 "noise": f"invert --mode free, {side}² random colours (defaults)",
                 "noise_kdtree": f"invert --mode free, {side}² random colours, --search kdtree",
                 "noise_limit2": f"invert --mode free, {side}² random colours, --certify-max-de 2",
                 "free_all": "invert --mode free --quicklooks all --ambiguity on",
                 "paper": "invert, paper mode (joint fit)",
                 "paper_small_pages": "invert, paper mode, 4 KiB pages"}
        walls = {}
        proved = {}  # share of the valid pixels whose node is proved exact
        for key, (extra, path, env, *frame) in jobs.items():
            out_dir = f"{work}/out_{key}"
            os.makedirs(out_dir, exist_ok=True)
            wall, _, err = best_of([invert, "--image", frame[0] if frame else image, "--table", path, "--out", out_dir,
                                    *extra], repeat, env)
            walls[key] = wall
            rows.append((names[key], wall, invert_stages(err)))
            with open(f"{out_dir}/summary.json") as f:
                summary = json.load(f)
            proved[key] = summary["search"]["proved_exact_pixels"] / summary["valid_pixels"]
        de_path = f"{work}/straightforward_de00.f32"
        wall, out, _ = best_of([straight, image, table, GAIN, de_path], repeat)
        kv = key_values(out)
        rows.append(("straightforward design (writes nothing)", wall,
                     [(k, kv[k]) for k in ("read_s", "query_s", "total_s") if k in kv]))
        sf_de = np.fromfile(de_path, dtype=np.float32).reshape(h, w)
        def de00(key):
            with h5py.File(f"{work}/out_{key}/result.h5", "r") as f:
                return f["delta_e00"][...]

        def share(de, reference, slack):  # pixels with dE00 <= reference + slack
            both = np.isfinite(de) & np.isfinite(reference)
            return float(np.mean(de[both] <= reference[both] + slack)) if both.any() else float("nan")

        exact_de = de00("free")
        as_good = share(exact_de, sf_de, 0.01)
        exact = {k: share(de00(k), exact_de, 0.0) for k in ("free_kdtree", "free_kdtree8")}
        cpu = ""
        try:
            cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
        except (OSError, StopIteration):
            pass
        now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
        lines += [f"# End to end, whole processes ({'quick' if a.quick else 'full'})", "",
                  f"{now}, {os.cpu_count()} cores ({cpu}); `bench/end_to_end.py{' --quick' if a.quick else ''}`, "
                  f"best of {repeat}, OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY', '(unset)')}. Table `{' '.join(spec['table'])}`, frame {w} x {h} 8-bit "
                  f"(`lutgen scene --d0 118 --gain {GAIN}`).", ""]
        lines += stage_table(rows)
        lines += ["", "| ratio | value |", "|---|---|",
                  f"| straightforward / invert free mode | {wall / walls['free']:.1f} x |",
                  f"| straightforward / invert paper mode | {wall / walls['paper']:.1f} x |",
                  f"| straightforward / invert free mode --search kdtree | {wall / walls['free_kdtree']:.1f} x |",
                  f"| free-mode pixels with dE00 <= straightforward + 0.01 | {100 * as_good:.3f} % |",
                  f"| free-mode pixels where --search kdtree (k = 32 / k = 8) found the exact minimum (the default's dE00) | "
                  f"{100 * exact['free_kdtree']:.2f} % / {100 * exact['free_kdtree8']:.2f} % |",
                  f"| invert free mode, defaults (exact) / --search kdtree, k = 32 / k = 8 (wall) | "
                  f"{walls['free'] / walls['free_kdtree']:.2f} / {walls['free'] / walls['free_kdtree8']:.2f} |",
                  f"| free-mode pixels proved exact: defaults / --certify-max-de 2 | "
                  f"{100 * proved['free']:.3f} % / {100 * proved['free_limit2']:.3f} % |",
                  f"| paper-mode pixels proved exact (one θm column: every pixel) | {100 * proved['paper']:.3f} % |",
                  f"| random colours: defaults / --search kdtree, --certify-max-de 2 / --search kdtree (wall) | "
                  f"{walls['noise'] / walls['noise_kdtree']:.2f}, {walls['noise_limit2'] / walls['noise_kdtree']:.2f} |",
                  f"| random colours: pixels proved exact, defaults / --certify-max-de 2 | "
                  f"{100 * proved['noise']:.2f} % / {100 * proved['noise_limit2']:.2f} % |",
                  f"| numpy reference / lutgen table defaults (wall) | {numpy_wall / lut['defaults'][0]:.1f} x |",
                  f"| lutgen table --deflate 1 / defaults (wall) | {lut['--deflate 1'][0] / lut['defaults'][0]:.2f} |",
                  f"| file size --deflate 1 / defaults | {lut['--deflate 1'][2] / lut['defaults'][2]:.2f} |",
                  f"| 4 KiB pages / huge pages: lutgen table, invert free, invert paper (wall) | "
                  f"{lut['defaults, 4 KiB pages'][0] / lut['defaults'][0]:.2f}, "
                  f"{walls['free_small_pages'] / walls['free']:.2f}, {walls['paper_small_pages'] / walls['paper']:.2f} |"]
        text = "\n".join(lines) + "\n"
        print(text)
        os.makedirs(os.path.dirname(out_path) or ".", exist_ok=True)
        with open(out_path, "w") as f:
            f.write(text)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
