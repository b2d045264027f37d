#!/usr/bin/python3
"""Check the output of ``scripts/report DIR``.

``scripts/report_check.py DIR`` checks that ``DIR/report.html`` exists and is
self-contained (no http:// or https:// src/href; every figure a data URI),
that every figure listed in ``summary.json``'s ``"report"`` block exists and
is a PNG of 200–4000 px per side (read from the IHDR header), and that the
numbers in that block match those recomputed from ``DIR/result.h5`` (valid
pixels, mean x, y, θm mean and skewness to 1e-6, each region's variance
fraction and white-point distance from its pixels).

``scripts/report_check.py --make-scene --lutgen L --invert I [--report R]``
renders a 128 × 128 ``lutgen scene``, tabulates a small table, inverts it with
the height map (whole frame and ``--roi flat``), runs the report on both and
checks each (the CTest ``report_on_scene``). Exits non-zero with one line per
failure.
"""

import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile

import numpy as np
import h5py

D65 = np.array([0.3127, 0.3290])


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    return struct.unpack(">II", head[16:24])


def check(d):
    errs = []
    hp = os.path.join(d, "report.html")
    if not os.path.exists(hp):
        return [f"{hp} missing"]
    text = open(hp, encoding="utf-8").read()
    if re.search(r"(src|href)\s*=\s*['\"]?\s*https?://", text, re.I):
        errs.append("report.html references the network")
    srcs = re.findall(r"src=['\"]([^'\"]*)", text)
    if not srcs or any(not s.startswith("data:image/png;base64,") for s in srcs):
        errs.append("report.html has a figure that is not an embedded PNG data URI")
    rep = json.load(open(os.path.join(d, "summary.json"))).get("report")
    if rep is None:
        return errs + ["summary.json has no 'report' block"]
    if len(srcs) != len(rep["figures"]):
        errs.append(f"report.html embeds {len(srcs)} figures, summary lists {len(rep['figures'])}")
    for fig in rep["figures"]:
        p = os.path.join(d, fig)
        try:
            w, h = png_size(p)
            if not (200 <= w <= 4000 and 200 <= h <= 4000):
                errs.append(f"{fig}: size {w} x {h} outside 200..4000")
        except (OSError, ValueError) as e:
            errs.append(f"{fig}: {e}")
    with h5py.File(os.path.join(d, "result.h5"), "r") as f:
        th = f["theta_m_deg"][...]
        xy = f["pixel_xy"][...].astype(np.float64)
        mask = f["mask"][...]
        thk = f["thickness_nm"][...]
        rx, ry = int(f.attrs["region_x"]), int(f.attrs["region_y"])
    valid = np.isin(mask, (0, 6)) & np.isfinite(th) & np.isfinite(xy[..., 0]) & np.isfinite(xy[..., 1])

    def near(name, got, want, tol=1e-6):
        if got is None or abs(got - want) > tol:
            errs.append(f"{name}: report {got}, recomputed {want}")

    n = int(valid.sum())
    if rep["xy"]["valid_pixels"] != n or rep["theta_m"]["valid_pixels"] != n:
        errs.append(f"valid pixels: report {rep['xy']['valid_pixels']}, recomputed {n}")
    v = xy[valid]
    near("mean x", rep["xy"]["mean_x"], v[:, 0].mean())
    near("mean y", rep["xy"]["mean_y"], v[:, 1].mean())
    t = th[valid].astype(np.float64)
    dt = t - t.mean()
    near("theta_m mean", rep["theta_m"]["mean_deg"], t.mean())
    near("theta_m skewness", rep["theta_m"]["skewness"], np.mean(dt ** 3) / np.mean(dt ** 2) ** 1.5)

    def pca(p):
        mu = p.mean(axis=0)
        w, vec = np.linalg.eigh(np.cov(p.T, bias=True))
        a = vec[:, 1]
        dd = D65 - mu
        return w[1] / w.sum(), abs(dd[0] * a[1] - dd[1] * a[0])

    frac, dist = pca(v)
    near("global variance fraction", rep["xy"]["variance_fraction"], frac)
    near("global white-point distance", rep["xy"]["white_point_distance"], dist)
    if not rep["regions"]:
        errs.append("no regions in the report")
    for i, r in enumerate(rep["regions"]):
        # recompute on the region's bounding box restricted to its thickness bin (auto) or its box (given)
        x0, y0 = r["x"] - rx, r["y"] - ry
        box = np.zeros_like(valid)
        box[y0:y0 + r["h"], x0:x0 + r["w"]] = True
        m = box & valid
        if "seed_xy" in r:  # auto grain: flood-fill the same thickness bin from the seed pixel
            lab = np.where(valid, np.floor(np.nan_to_num(thk) / r["bin_nm"]), -1)
            m = flood(lab == r["bin"], r["seed_xy"][1] - ry, r["seed_xy"][0] - rx)
        if int(m.sum()) != r["pixels"]:
            errs.append(f"region {i + 1}: {r['pixels']} px, recomputed {int(m.sum())}")
        else:
            f2, d2 = pca(xy[m])
            near(f"region {i + 1} variance fraction", r["variance_fraction"], f2)
            near(f"region {i + 1} white-point distance", r["white_point_distance"], d2)
            near(f"region {i + 1} thickness std", r["thickness_std_nm"], float(thk[m].astype(np.float64).std()))
        if not (0.5 <= r["variance_fraction"] <= 1.0 + 1e-12):
            errs.append(f"region {i + 1}: variance fraction {r['variance_fraction']} outside [0.5, 1]")
    return errs


def make_scene(a):
    tmp = tempfile.mkdtemp(prefix="report_check.")
    run = lambda *c: subprocess.run(list(c), check=True, stdout=subprocess.DEVNULL)
    s, t = os.path.join(tmp, "S"), os.path.join(tmp, "T.h5")
    os.makedirs(s)
    run(a.lutgen, "scene", "--out", s, "--width", "128", "--height", "128", "--seed", "1", "--height-step", "0.01")
    run(a.lutgen, "table", "--out", t, "--d0", "108:128:0.5", "--theta=-10.5:10.5:0.1", "--roughness",
        "20:40:2", "--quiet")
    failures = []
    for name, extra, rep_extra in (("whole", [], []), ("flat", ["--roi", "flat"], []),
                                   ("given", [], ["--region", "10,10,20,20", "--region", "60,60,16,16"])):
        o = os.path.join(tmp, name)
        os.makedirs(o)
        run(a.invert, "--image", os.path.join(s, "image.png"), "--table", t, "--out", o,
            "--height", os.path.join(s, "height.tiff"), "--height-unit", "um", "--quiet", *extra)
        run("/usr/bin/python3", a.report, o, "--lutgen", a.lutgen, *rep_extra)
        e = check(o)
        failures += [f"{name}: {x}" for x in e]
        print(f"{name}: {'ok' if not e else 'FAILED'} ({o})")
    if not failures:
        shutil.rmtree(tmp)
    return failures


def flood(ok, y0, x0):
    """4-connected component of ``ok`` containing (y0, x0)."""
    out = np.zeros_like(ok)
    if not ok[y0, x0]:
        return out
    stack = [(y0, x0)]
    out[y0, x0] = True
    h, w = ok.shape
    while stack:
        y, x = stack.pop()
        for yy, xx in ((y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)):
            if 0 <= yy < h and 0 <= xx < w and ok[yy, xx] and not out[yy, xx]:
                out[yy, xx] = True
                stack.append((yy, xx))
    return out


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?")
    ap.add_argument("--make-scene", action="store_true")
    ap.add_argument("--lutgen", default=os.path.join(here, "..", "build", "lutgen", "lutgen"))
    ap.add_argument("--invert", default=os.path.join(here, "..", "build", "invert", "invert"))
    ap.add_argument("--report", default=os.path.join(here, "report"))
    a = ap.parse_args()
    if a.make_scene:
        errs = make_scene(a)
    elif a.dir:
        errs = check(a.dir)
    else:
        ap.error("give DIR or --make-scene")
    for e in errs:
        print(f"report_check: {e}", file=sys.stderr)
    if not errs:
        print("report_check: ok")
    sys.exit(1 if errs else 0)


if __name__ == "__main__":
    main()
