#!/usr/bin/python3
"""Check the output of ``scripts/report DIR``.

``scripts/report_check.py DIR`` checks that ``DIR/report.html`` exists and is
self-contained (no http:// or https:// src/href; every figure a data URI),
that every figure listed in ``summary.json``'s ``"report"`` block exists and
is a PNG of 200–4000 px per side (read from the IHDR header), and that the
numbers in that block match those recomputed from ``DIR/result.h5`` (valid
pixels, mean x, y, θm mean and skewness to 1e-6, each region's variance
fraction and white-point distance from its pixels).

The newer sections are checked when their data exist: **ambiguity** (when
``result.h5`` has ``ambiguity_gap_de00``): ambiguous fraction = count(mask 6)
/ count(mask 0 or 6), equal to the report's and to invert's
``summary.json["ambiguity"]``, the pixels with an alternative and the median
gap; **grains** (when it has ``grain_id``): count = length of
``grain_thickness_nm`` (= invert's ``grains.count``), pixels in grains =
count(grain_id >= 0), thickness mean and sample SD, and the thickness
histogram (bins ``[first + k·bin, first + (k+1)·bin)``) recomputed from
``grain_thickness_nm`` and equal to invert's; **model comparison** (when the
block has ``model_comparison``): each run's mean ΔE00 over mask 0 or 6 from
its own ``result.h5``, its table's facet length L and so its hypothesis, the
favoured one (lower mean) and the margin, and the ``--refine`` caution;
**global fit** (when ``summary.json`` has ``global_fit``): method joint — the
section is in the HTML, ``report/global_fit_profiles.png`` (when any global
has a profile) and ``report/global_fit_coarse.png`` (when the coarse grid is
whole) are listed in the report's figures and its ``global_fit`` block, exist
and decode, the panels are the globals with a profile, the coarse best cell is
the smallest non-null objective, and every cell of the HTML tables
(``data-key``) shows summary.json's value (numbers to the 6 digits shown) as
does the block's ``table``; method sweep — the one-line note and no global-fit
figures; no ``global_fit`` — no section. Each section's PNG must be listed,
embedded and decodable (PIL, when installed).

``scripts/report_check.py --make-scene --lutgen L --invert I [--report R]``
renders a 128 × 128 ``lutgen scene``, tabulates a small table, inverts it with
the height map (whole frame, joint global fit; ``--roi flat`` with ``--gain``
given, so no gain profile), once without it by the paper's sweep on a 64 × 64
``--roi`` (``--d0-method sweep``) and once more in grain mode on
a small L = 0 table, runs the report on each (the grain run with given
regions, the whole frame with ``--compare`` the grain run) and checks each,
and that each run's Global fit section is the expected one (method, profiled
globals); ``--compare`` with a
missing folder must fail with one line and leave the report untouched (the
CTest ``report_on_scene``). Exits non-zero with one line per failure.
"""

import argparse
import html
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time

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
    summ = json.load(open(os.path.join(d, "summary.json")))
    check_new_sections(d, rep, summ, text, errs)
    check_global_fit(d, rep, summ, text, errs)
    return errs


def png_decodes(path):
    """Full decode of a PNG (PIL, when installed); None = fine or PIL absent, else the error."""
    try:
        from PIL import Image
    except ImportError:
        return None
    try:
        with Image.open(path) as im:
            im.load()
            if im.format != "PNG":
                return f"not a PNG ({im.format})"
    except Exception as e:  # truncated or corrupt
        return str(e)
    return None


def facet_length(attrs, d):
    """L of a run's table, as scripts/report finds it: result.h5 table_facet_length_nm, the stored
    table config, or the table file's facet_length_nm."""
    if "table_facet_length_nm" in attrs:
        return float(attrs["table_facet_length_nm"])
    cfg = attrs.get("table_config", "")
    cfg = cfg.decode() if isinstance(cfg, bytes) else str(cfg)
    m = re.search(r"^facet-length=\"?([^\"\n]+)\"?\s*$", cfg, re.M)
    if m:
        return float(m.group(1))
    t = attrs.get("table", "")
    t = t.decode() if isinstance(t, bytes) else str(t)
    for c in ([t] if os.path.isabs(t) else [t, os.path.join(d, "..", t), os.path.join(d, t)]):
        if t and os.path.exists(c):
            with h5py.File(c, "r") as f:
                return float(f.attrs["facet_length_nm"])
    return None


def mean_de(d):
    with h5py.File(os.path.join(d, "result.h5"), "r") as f:
        m = np.isin(f["mask"][...], (0, 6))
        de = f["delta_e00"][...].astype(np.float64)
        attrs = dict(f.attrs)
    ok = m & np.isfinite(de)
    return float(de[ok].mean()), attrs


def check_new_sections(d, rep, summ, text, errs):
    """Ambiguity, grains and model comparison: recomputed from result.h5 (see the module doc)."""
    def near(name, got, want, tol=1e-6):
        if got is None or want is None or abs(got - want) > tol:
            errs.append(f"{name}: report {got}, recomputed {want}")

    def figure(fname):
        rel = os.path.join("report", fname)
        if rel not in rep["figures"]:
            errs.append(f"{rel} not listed in the report's figures")
            return
        e = png_decodes(os.path.join(d, rel))
        if e:
            errs.append(f"{rel}: does not decode ({e})")

    with h5py.File(os.path.join(d, "result.h5"), "r") as f:
        mask = f["mask"][...]
        gap = f["ambiguity_gap_de00"][...].astype(np.float64) if "ambiguity_gap_de00" in f else None
        gid = f["grain_id"][...] if "grain_id" in f else None
        gthk = f["grain_thickness_nm"][...].astype(np.float64) if "grain_thickness_nm" in f else None
    answered = np.isin(mask, (0, 6))
    if gap is not None:
        ra = rep.get("ambiguity")
        if ra is None:
            errs.append("result.h5 has ambiguity maps but the report has no 'ambiguity' block")
        else:
            figure("ambiguity.png")
            n_amb, n_ans = int((mask == 6).sum()), int(answered.sum())
            want = n_amb / n_ans if n_ans else None
            if ra["ambiguous_pixels"] != n_amb or ra["answered_pixels"] != n_ans:
                errs.append(f"ambiguous / answered pixels: report {ra['ambiguous_pixels']} / "
                            f"{ra['answered_pixels']}, recomputed {n_amb} / {n_ans}")
            near("ambiguous fraction", ra["ambiguous_fraction"], want, 1e-12)
            inv = (summ.get("ambiguity") or {}).get("ambiguous_fraction")
            near("ambiguous fraction against invert's summary", inv, want, 1e-9)
            g = gap[answered & np.isfinite(gap)]
            if ra["pixels_with_alternative"] != int(g.size):
                errs.append(f"pixels with an alternative: report {ra['pixels_with_alternative']}, recomputed {g.size}")
            if g.size:
                near("median gap", ra["gap_median_de00"], float(np.median(g)))
            if "Ambiguity" not in text:
                errs.append("report.html has no Ambiguity section")
    if gid is not None:
        rg = rep.get("grains")
        if rg is None:
            errs.append("result.h5 has grain_id but the report has no 'grains' block")
        else:
            figure("grains.png")
            inv = summ.get("grains") or {}
            if rg["count"] != len(gthk) or inv.get("count") != len(gthk):
                errs.append(f"grain count: report {rg['count']}, invert {inv.get('count')}, recomputed {len(gthk)}")
            if gid.size and len(gthk) and int(gid.max()) != len(gthk) - 1:
                errs.append(f"grain_id max {int(gid.max())} but {len(gthk)} grain thicknesses")
            if rg["pixels_in_grains"] != int((gid >= 0).sum()):
                errs.append(f"pixels in grains: report {rg['pixels_in_grains']}, recomputed {int((gid >= 0).sum())}")
            if len(gthk):
                near("grain thickness mean", rg["thickness_mean_nm"], float(gthk.mean()))
            if len(gthk) > 1:
                near("grain thickness sd", rg["thickness_sd_nm"], float(gthk.std(ddof=1)))
            h = rg["thickness_histogram"]
            k = np.floor((gthk - h["first_edge_nm"]) / h["bin_nm"]).astype(np.int64)
            want = [] if k.size == 0 else ([int(c) for c in np.bincount(k)] if k.min() >= 0 else None)
            if want is None or h["grains"] != want:
                errs.append(f"grain thickness histogram: report {h['grains']}, recomputed {want}")
            ih = inv.get("thickness_histogram")
            if ih and (ih.get("bin_nm") == h["bin_nm"] and ih.get("first_edge_nm") == h["first_edge_nm"]
                       and ih.get("grains") != want):
                errs.append(f"grain thickness histogram: invert {ih.get('grains')}, recomputed {want}")
            if sum(h["grains"]) != len(gthk):
                errs.append(f"grain histogram sums to {sum(h['grains'])}, {len(gthk)} grains")
            if "Grains" not in text:
                errs.append("report.html has no Grains section")
    mc = rep.get("model_comparison")
    if mc is not None:
        figure("model_comparison.png")
        dirs = [d, mc["compare_dir"]]
        means, hyps, unrefined = [], [], []
        for i, dd in enumerate(dirs):
            try:
                m, attrs = mean_de(dd)
                s2 = json.load(open(os.path.join(dd, "summary.json")))
            except (OSError, ValueError, KeyError) as e:
                errs.append(f"model comparison: run {dd}: {e}")
                return
            L = facet_length(attrs, dd)
            hyp = "unknown L" if L is None else ("V-groove (L > 0)" if L > 0 else "grain (L = 0)")
            means.append(m)
            hyps.append(hyp)
            unrefined.append("refine" not in s2)
            near(f"model comparison mean ΔE00 of run {i + 1}", mc["mean_delta_e00"][i], m)
            near(f"model comparison L of run {i + 1}", mc["runs"][i]["facet_length_nm"], L, 1e-9)
        if mc["hypotheses"] != hyps:
            errs.append(f"model comparison hypotheses: report {mc['hypotheses']}, recomputed {hyps}")
        i = int(np.argmin(means))
        if means[0] != means[1] and (mc["favoured"] != hyps[i] or mc["favoured_run"] != ("this", "compare")[i]):
            errs.append(f"model comparison favours {mc['favoured']} ({mc['favoured_run']}), recomputed {hyps[i]}")
        near("model comparison margin", mc["margin_de00"], abs(means[0] - means[1]))
        if bool(mc["caution"]) != any(unrefined):
            errs.append(f"model comparison caution '{mc['caution']}' but runs without --refine: {unrefined}")
        if mc["verdict"] and html.escape(mc["verdict"]) not in text:
            errs.append("report.html lacks the verdict sentence")


GLOBAL_EDGE_FLAG = {"d0_nm": "d0_at_table_edge", "roughness": "roughness_at_table_edge",
                    "gain": "gain_at_search_bound", "film_index": "film_index_at_bound"}
OPEN_WORDS = {(False, False): "closed", (True, False): "open low", (False, True): "open high",
              (True, True): "open both"}


def html_cells(text, table_id):
    """{data-key: shown text} of the cells of report.html's table with this id (None: no such table)."""
    m = re.search(rf"<table id='{re.escape(table_id)}'>(.*?)</table>", text, re.S)
    if m is None:
        return None
    return {k: html.unescape(v).strip() for k, v in re.findall(r"<td data-key='([^']+)'>(.*?)</td>", m.group(1), re.S)}


def shown_matches(shown, want):
    """Whether a global-fit table cell shows summary.json's value (numbers to the 6 digits shown)."""
    if want is None:
        return shown == "—"
    if isinstance(want, bool):
        return shown == ("yes" if want else "no")
    if isinstance(want, list):
        return shown == OPEN_WORDS.get(tuple(bool(x) for x in want))
    if isinstance(want, int):
        return shown == str(want)
    if isinstance(want, float):
        try:
            return abs(float(shown) - want) <= 6e-6 * abs(want) + 1e-12
        except ValueError:
            return False
    return shown == str(want)


def check_global_fit(d, rep, summ, text, errs):
    """The Global fit section against invert's summary.json["global_fit"] (see the module doc)."""
    gf = summ.get("global_fit")
    method = gf.get("method") if isinstance(gf, dict) else None
    rg = rep.get("global_fit")
    gfigs = [f for f in rep["figures"] if os.path.basename(f).startswith("global_fit")]
    if method is None:
        if rg is not None or gfigs or "<h2>Global fit" in text:
            errs.append("summary.json has no global_fit but the report has a Global fit section")
        return
    if rg is None or rg.get("method") != method:
        errs.append(f"global_fit method {method} but the report's block is {rg}")
        return
    if "<h2>Global fit" not in text:
        errs.append("report.html has no Global fit section")
    if method == "sweep":
        if gfigs or rg.get("figures"):
            errs.append(f"global_fit method sweep but the report lists global-fit figures {gfigs}")
        if not re.search(r"<p id='global_fit_sweep'>[^<]*sweep[^<]*</p>", text):
            errs.append("global_fit method sweep but report.html lacks the one-line sweep note")
        return
    if method != "joint":
        errs.append(f"global_fit method '{method}' is neither joint nor sweep")
        return
    prof = gf.get("profiles") or {}
    coarse = gf.get("coarse") or {}
    n_d0, n_al = len(coarse.get("d0_nm") or []), len(coarse.get("roughness") or [])
    obj = coarse.get("objective") or []
    want_figs = ((["report/global_fit_profiles.png"] if prof else []) +
                 (["report/global_fit_coarse.png"] if n_d0 and n_al and len(obj) == n_d0 * n_al else []))
    if sorted(rg.get("figures", [])) != sorted(want_figs) or sorted(gfigs) != sorted(want_figs):
        errs.append(f"global-fit figures: report block {rg.get('figures')}, figure list {gfigs}, expected {want_figs}")
    for rel in want_figs:
        if rel not in rep["figures"]:
            errs.append(f"{rel} not listed in the report's figures")
            continue
        if not os.path.exists(os.path.join(d, rel)):
            errs.append(f"{rel} missing")
            continue
        e = png_decodes(os.path.join(d, rel))
        if e:
            errs.append(f"{rel}: does not decode ({e})")
    if sorted(rg.get("profiled") or []) != sorted(prof):
        errs.append(f"profile panels: report {rg.get('profiled')}, summary.json profiles {sorted(prof)}")
    # the coarse grid's best cell, from summary.json's layout objective[i_d0 * n_roughness + i_roughness]
    if want_figs and want_figs[-1].endswith("coarse.png"):
        cells = [(v, i) for i, v in enumerate(obj) if v is not None]
        want = None
        if cells:
            v, i = min(cells)
            want = {"d0_nm": coarse["d0_nm"][i // n_al], "roughness": coarse["roughness"][i % n_al], "objective": v}
        if rg.get("coarse_best") != want:
            errs.append(f"coarse best cell: report {rg.get('coarse_best')}, recomputed {want}")
    # the table: each shown cell against summary.json (not against the report's own block)
    flags = gf.get("flags") or {}
    sec = gf.get("seconds") or {}
    want = {}
    names = [k for k in ("d0_nm", "roughness", "gain") if gf.get(k) is not None or k in prof]
    names += [k for k in prof if k not in names]
    if gf.get("film_index") and "film_index" not in names:
        names.append("film_index")
    for k in names:
        p = prof.get(k)
        v = (gf.get("film_index") or {}).get("parameter") if k == "film_index" else gf.get(k)
        if v is None and p is not None:
            v = p.get("best")
        want.update({f"{k}.fitted": p is not None, f"{k}.value": None if v is None else float(v),
                     f"{k}.lo": None if p is None else float(p["interval"][0]),
                     f"{k}.hi": None if p is None else float(p["interval"][1]),
                     f"{k}.open": None if p is None else list(p["interval_open"]),
                     f"{k}.at_edge": flags.get(GLOBAL_EDGE_FLAG.get(k, "")),
                     f"{k}.identifiable": None if p is None else p["identifiable"]})
    want.update({"objective.kind": gf.get("objective"), "objective.trim_fraction": gf.get("trim_fraction"),
                 "objective.value": gf.get("objective_value"), "model_mismatch": flags.get("model_mismatch"),
                 "mismatch_de": gf.get("mismatch_de"), "identifiable": flags.get("identifiable"),
                 "evaluations": gf.get("evaluations"), "sample_colours": gf.get("sample_colours"),
                 "coarse_colours": gf.get("coarse_colours"), "seconds.coarse": sec.get("coarse"),
                 "seconds.local": sec.get("local"), "seconds.profiles": sec.get("profiles")})
    shown = {}
    for tid in ("global_fit_table", "global_fit_numbers"):
        cells = html_cells(text, tid)
        if cells is None:
            errs.append(f"report.html has no table '{tid}'")
        else:
            shown.update(cells)
    if not shown:
        return
    if set(shown) != set(want):
        errs.append(f"global-fit table cells {sorted(set(shown) ^ set(want))} differ between report.html and "
                    f"summary.json's global_fit")
    table = rg.get("table") or {}
    for k in sorted(set(shown) & set(want)):
        if not shown_matches(shown[k], want[k]):
            errs.append(f"global-fit table {k}: report.html shows '{shown[k]}', summary.json has {want[k]}")
        if k not in table or table[k] != want[k]:
            errs.append(f"global-fit block {k}: report {table.get(k)}, summary.json {want[k]}")


def make_scene(a):
    t0 = time.time()
    tmp = tempfile.mkdtemp(prefix="report_check.")
    run = lambda *c: subprocess.run(list(c), check=True, stdout=subprocess.DEVNULL)
    s, t, tg = os.path.join(tmp, "S"), os.path.join(tmp, "T.h5"), os.path.join(tmp, "Tgrain.h5")
    os.makedirs(s)
    run(a.lutgen, "scene", "--out", s, "--width", "128", "--height", "128", "--seed", "1", "--height-step", "0.01")
    run(a.lutgen, "table", "--out", t, "--d0", "108:128:0.5", "--theta=-10.5:10.5:0.1", "--roughness",
        "20:40:2", "--quiet")
    # L = 0 table for the grain-mode run (the scene's D spans about 88–149 nm); coarse, no --refine:
    # the model comparison's caution line is then exercised too.
    run(a.lutgen, "table", "--out", tg, "--d0", "84:154:1", "--theta=-10.5:10.5:0.5", "--roughness",
        "20:40:10", "--facet-length", "0", "--quiet", "--step-check-pairs", "0")
    failures = []
    # grain mode (L = 0: α must be given) also carries the given regions; the whole frame is compared with it.
    # The paper-mode runs cover the Global fit section: whole (joint, D0, α and g profiled), flat (joint with
    # the gain given: no gain profile) and sweep (--d0-method sweep, the one-line note; no height map).
    cases = (("grain_given", tg, ["--mode", "grain", "--roughness", "30"],
              ["--region", "10,10,20,20", "--region", "60,60,16,16"]),
             ("whole", t, [], ["--compare", os.path.join(tmp, "grain_given")]),
             ("flat", t, ["--roi", "flat", "--gain", "0.8"], []),
             ("sweep", t, ["--d0-method", "sweep", "--roi", "32,32,64,64"], []))
    # what each run's Global fit section must be: (method, the profiled globals)
    expect_global = {"grain_given": (None, []), "whole": ("joint", ["d0_nm", "gain", "roughness"]),
                     "flat": ("joint", ["d0_nm", "roughness"]), "sweep": ("sweep", [])}
    for name, table, extra, _ in cases:
        o = os.path.join(tmp, name)
        os.makedirs(o)
        height = [] if name == "sweep" else ["--height", os.path.join(s, "height.tiff"), "--height-unit", "um"]
        run(a.invert, "--image", os.path.join(s, "image.png"), "--table", table, "--out", o, *height, "--quiet",
            *extra)
    t1 = time.time()
    # the reports are single-threaded (matplotlib): run them side by side, one per core (at least 2)
    pending, running = list(cases), []
    width = max(2, os.cpu_count() or 1)
    while pending or running:
        while pending and len(running) < width:
            name, _, _, rep_extra = pending.pop(0)
            o = os.path.join(tmp, name)
            running.append((name, o, subprocess.Popen(["/usr/bin/python3", a.report, o, "--lutgen", a.lutgen,
                                                       *rep_extra], stdout=subprocess.DEVNULL)))
        name, o, p = running.pop(0)
        if p.wait() != 0:
            failures.append(f"{name}: scripts/report exited {p.returncode}")
            continue
        e = check(o)
        rg = (json.load(open(os.path.join(o, "summary.json"))).get("report") or {}).get("global_fit") or {}
        got = (rg.get("method"), sorted(rg.get("profiled") or []))
        if got != expect_global[name]:
            e.append(f"Global fit section {got} (method, profiled globals), expected {expect_global[name]}")
        failures += [f"{name}: {x}" for x in e]
        print(f"{name}: {'ok' if not e else 'FAILED'} ({o})")
    t2 = time.time()
    # a bad --compare folder: one line on stderr, non-zero exit, the existing report untouched
    o = os.path.join(tmp, "whole")
    before = {f: os.stat(os.path.join(o, f)).st_mtime_ns for f in ("report.html", "summary.json")}
    p = subprocess.run(["/usr/bin/python3", a.report, o, "--lutgen", a.lutgen, "--compare",
                        os.path.join(tmp, "missing")], capture_output=True, text=True)
    after = {f: os.stat(os.path.join(o, f)).st_mtime_ns for f in ("report.html", "summary.json")}
    if p.returncode == 0 or len(p.stderr.strip().splitlines()) != 1 or before != after:
        failures.append(f"bad --compare: exit {p.returncode}, stderr {p.stderr.strip()!r}, "
                        f"outputs {'untouched' if before == after else 'rewritten'}")
    print(f"bad --compare: {'ok' if p.returncode != 0 and before == after else 'FAILED'}")
    print(f"times: scene, tables, inverts {t1 - t0:.1f} s; reports and checks {t2 - t1:.1f} s; "
          f"bad --compare {time.time() - t2:.1f} s")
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
