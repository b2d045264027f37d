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

The recomputations here are deliberately this file's own (valid pixels,
principal axes, skewness, the flood fill of a grain, the histograms): they are
the oracle the report's numbers are checked against. What is shared with the
report is plumbing only: loading a run (``filmcolor_tools.io``), finding a
table's facet length and naming its hypothesis (``filmcolor_tools.hypotheses``),
the global-fit table's keys and shown words (``report_global_fit``), and
running the tools (``filmcolor_tools.runners``).
"""

import html
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.hypotheses import facet_length_nm, hypothesis_name  # noqa: E402
from filmcolor_tools.io import load_invert_output, read_json  # noqa: E402
from filmcolor_tools.report_global_fit import GLOBAL_EDGE_FLAG, INTERVAL_ENDS_SHOWN  # noqa: E402
from filmcolor_tools.runners import ToolError, built_tool, report_command, run_side_by_side, run_tool  # noqa: E402

D65 = np.array([0.3127, 0.3290])  # CIE 15:2004, 2° observer
NUMBER_TOLERANCE = 1e-6  # a recomputed number against the report's (both float64 from the same float32 maps)


class Checks:
    """The failures found in one report folder (``errors``), with the comparisons that add to them."""

    def __init__(self):
        self.errors = []

    def fail(self, message):
        self.errors.append(message)

    def near(self, name, got, want, tol=NUMBER_TOLERANCE):
        """A report number against its recomputation (both printed when they differ)."""
        if got is None or want is None or abs(got - want) > tol:
            self.fail(f"{name}: report {got}, recomputed {want}")


def png_size(path):
    """(width, height) from a PNG's IHDR chunk."""
    with Path(path).open("rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    return struct.unpack(">II", head[16:24])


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


def check_listed_figure(c, d, rep, fname):
    """``report/FNAME`` is in the report's figure list and decodes."""
    rel = f"report/{fname}"
    if rel not in rep["figures"]:
        c.fail(f"{rel} not listed in the report's figures")
        return
    e = png_decodes(d / rel)
    if e:
        c.fail(f"{rel}: does not decode ({e})")


def pca(p):
    """Variance fraction and D65 distance of the principal axis of xy points [n, 2]."""
    mu = p.mean(axis=0)
    w, vec = np.linalg.eigh(np.cov(p.T, bias=True))
    a = vec[:, 1]
    dd = D65 - mu
    return w[1] / w.sum(), abs(dd[0] * a[1] - dd[1] * a[0])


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


def check(d):
    """Every check of one report folder; returns the failures (empty = pass)."""
    d = Path(d)
    c = Checks()
    hp = d / "report.html"
    if not hp.exists():
        return [f"{hp} missing"]
    text = hp.read_text(encoding="utf-8")
    summ = read_json(d / "summary.json")
    rep = summ.get("report")
    if rep is None:
        return ["summary.json has no 'report' block"]
    check_page(c, d, rep, text)
    run = load_invert_output(d)
    check_xy_and_theta(c, rep, run)
    check_regions(c, rep, run)
    check_ambiguity(c, d, rep, summ, run, text)
    check_grains(c, d, rep, summ, run, text)
    check_model_comparison(c, d, rep, text)
    check_global_fit(c, d, rep, summ, text)
    check_frame_checks(c, d, rep, summ, text)
    return c.errors


def check_page(c, d, rep, text):
    """report.html is self-contained and embeds as many PNGs as the block lists, each of a sane size."""
    if re.search(r"(src|href)\s*=\s*['\"]?\s*https?://", text, re.I):
        c.fail("report.html references the network")
    srcs = re.findall(r"src=['\"]([^'\"]*)", text)
    if not srcs or any(not s.startswith("data:image/png;base64,") for s in srcs):
        c.fail("report.html has a figure that is not an embedded PNG data URI")
    if len(srcs) != len(rep["figures"]):
        c.fail(f"report.html embeds {len(srcs)} figures, summary lists {len(rep['figures'])}")
    for fig in rep["figures"]:
        try:
            w, h = png_size(d / fig)
            if not (200 <= w <= 4000 and 200 <= h <= 4000):
                c.fail(f"{fig}: size {w} x {h} outside 200..4000")
        except (OSError, ValueError) as e:
            c.fail(f"{fig}: {e}")


def valid_of(res):
    """mask 0 or 6 with finite θm and xy (the report's definition, recomputed)."""
    xy = res["pixel_xy"]
    return (np.isin(res["mask"], (0, 6)) & np.isfinite(res["theta_m_deg"]) & np.isfinite(xy[..., 0])
            & np.isfinite(xy[..., 1]))


def check_xy_and_theta(c, rep, run):
    """Valid pixels, mean xy, θm mean and skewness, the global principal axis."""
    res = run.result
    valid = valid_of(res)
    xy = res["pixel_xy"].astype(np.float64)
    n = int(valid.sum())
    if rep["xy"]["valid_pixels"] != n or rep["theta_m"]["valid_pixels"] != n:
        c.fail(f"valid pixels: report {rep['xy']['valid_pixels']}, recomputed {n}")
    v = xy[valid]
    c.near("mean x", rep["xy"]["mean_x"], v[:, 0].mean())
    c.near("mean y", rep["xy"]["mean_y"], v[:, 1].mean())
    t = res["theta_m_deg"][valid].astype(np.float64)
    dt = t - t.mean()
    c.near("theta_m mean", rep["theta_m"]["mean_deg"], t.mean())
    c.near("theta_m skewness", rep["theta_m"]["skewness"], np.mean(dt ** 3) / np.mean(dt ** 2) ** 1.5)
    frac, dist = pca(v)
    c.near("global variance fraction", rep["xy"]["variance_fraction"], frac)
    c.near("global white-point distance", rep["xy"]["white_point_distance"], dist)


def check_regions(c, rep, run):
    """Each region's pixels (its box, or its grain flood-filled from the seed), principal axis and D spread."""
    res = run.result
    valid = valid_of(res)
    xy = res["pixel_xy"].astype(np.float64)
    thk = res["thickness_nm"]
    rx, ry = int(run.attrs["region_x"]), int(run.attrs["region_y"])
    if not rep["regions"]:
        c.fail("no regions in the report")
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
            c.fail(f"region {i + 1}: {r['pixels']} px, recomputed {int(m.sum())}")
        else:
            f2, d2 = pca(xy[m])
            c.near(f"region {i + 1} variance fraction", r["variance_fraction"], f2)
            c.near(f"region {i + 1} white-point distance", r["white_point_distance"], d2)
            c.near(f"region {i + 1} thickness std", r["thickness_std_nm"], float(thk[m].astype(np.float64).std()))
        if not (0.5 <= r["variance_fraction"] <= 1.0 + 1e-12):
            c.fail(f"region {i + 1}: variance fraction {r['variance_fraction']} outside [0.5, 1]")


def check_ambiguity(c, d, rep, summ, run, text):
    """With ambiguity maps: mask 6 among mask 0 or 6 (= invert's), pixels with an alternative, median gap."""
    res = run.result
    if "ambiguity_gap_de00" not in res:
        return
    ra = rep.get("ambiguity")
    if ra is None:
        c.fail("result.h5 has ambiguity maps but the report has no 'ambiguity' block")
        return
    check_listed_figure(c, d, rep, "ambiguity.png")
    mask = res["mask"]
    answered = np.isin(mask, (0, 6))
    n_amb, n_ans = int((mask == 6).sum()), int(answered.sum())
    want = n_amb / n_ans if n_ans else None
    if ra["ambiguous_pixels"] != n_amb or ra["answered_pixels"] != n_ans:
        c.fail(f"ambiguous / answered pixels: report {ra['ambiguous_pixels']} / "
               f"{ra['answered_pixels']}, recomputed {n_amb} / {n_ans}")
    c.near("ambiguous fraction", ra["ambiguous_fraction"], want, 1e-12)
    c.near("ambiguous fraction against invert's summary", (summ.get("ambiguity") or {}).get("ambiguous_fraction"),
           want, 1e-9)
    gap = res["ambiguity_gap_de00"].astype(np.float64)
    g = gap[answered & np.isfinite(gap)]
    if ra["pixels_with_alternative"] != int(g.size):
        c.fail(f"pixels with an alternative: report {ra['pixels_with_alternative']}, recomputed {g.size}")
    if g.size:
        c.near("median gap", ra["gap_median_de00"], float(np.median(g)))
    if "Ambiguity" not in text:
        c.fail("report.html has no Ambiguity section")


def check_grains(c, d, rep, summ, run, text):
    """With grain_id: count (= invert's), pixels in grains, thickness mean and SD, the histogram (= invert's)."""
    res = run.result
    if "grain_id" not in res:
        return
    rg = rep.get("grains")
    if rg is None:
        c.fail("result.h5 has grain_id but the report has no 'grains' block")
        return
    check_listed_figure(c, d, rep, "grains.png")
    gid = res["grain_id"]
    gthk = res["grain_thickness_nm"].astype(np.float64)
    inv = summ.get("grains") or {}
    if rg["count"] != len(gthk) or inv.get("count") != len(gthk):
        c.fail(f"grain count: report {rg['count']}, invert {inv.get('count')}, recomputed {len(gthk)}")
    if gid.size and len(gthk) and int(gid.max()) != len(gthk) - 1:
        c.fail(f"grain_id max {int(gid.max())} but {len(gthk)} grain thicknesses")
    if rg["pixels_in_grains"] != int((gid >= 0).sum()):
        c.fail(f"pixels in grains: report {rg['pixels_in_grains']}, recomputed {int((gid >= 0).sum())}")
    if len(gthk):
        c.near("grain thickness mean", rg["thickness_mean_nm"], float(gthk.mean()))
    if len(gthk) > 1:
        c.near("grain thickness sd", rg["thickness_sd_nm"], float(gthk.std(ddof=1)))
    h = rg["thickness_histogram"]
    k = np.floor((gthk - h["first_edge_nm"]) / h["bin_nm"]).astype(np.int64)
    want = [] if k.size == 0 else ([int(n) for n in np.bincount(k)] if k.min() >= 0 else None)
    if want is None or h["grains"] != want:
        c.fail(f"grain thickness histogram: report {h['grains']}, recomputed {want}")
    ih = inv.get("thickness_histogram")
    if ih and (ih.get("bin_nm") == h["bin_nm"] and ih.get("first_edge_nm") == h["first_edge_nm"]
               and ih.get("grains") != want):
        c.fail(f"grain thickness histogram: invert {ih.get('grains')}, recomputed {want}")
    if sum(h["grains"]) != len(gthk):
        c.fail(f"grain histogram sums to {sum(h['grains'])}, {len(gthk)} grains")
    if "Grains" not in text:
        c.fail("report.html has no Grains section")


def check_model_comparison(c, d, rep, text):
    """With --compare: each run's mean ΔE00 and hypothesis, the favoured one, the margin, the caution."""
    mc = rep.get("model_comparison")
    if mc is None:
        return
    check_listed_figure(c, d, rep, "model_comparison.png")
    means, hyps, unrefined = [], [], []
    for i, folder in enumerate((d, Path(mc["compare_dir"]))):
        if not (folder / "result.h5").exists():
            c.fail(f"model comparison: run {folder} has no result.h5")
            return
        run = load_invert_output(folder)
        ok = np.isin(run.result["mask"], (0, 6)) & np.isfinite(run.result["delta_e00"])
        m = float(run.result["delta_e00"].astype(np.float64)[ok].mean())
        L = facet_length_nm(run.attrs, folder)
        means.append(m)
        hyps.append(hypothesis_name(L))
        unrefined.append("refine" not in run.summary)
        c.near(f"model comparison mean ΔE00 of run {i + 1}", mc["mean_delta_e00"][i], m)
        c.near(f"model comparison L of run {i + 1}", mc["runs"][i]["facet_length_nm"], L, 1e-9)
    if mc["hypotheses"] != hyps:
        c.fail(f"model comparison hypotheses: report {mc['hypotheses']}, recomputed {hyps}")
    i = int(np.argmin(means))
    if means[0] != means[1] and (mc["favoured"] != hyps[i] or mc["favoured_run"] != ("this", "compare")[i]):
        c.fail(f"model comparison favours {mc['favoured']} ({mc['favoured_run']}), recomputed {hyps[i]}")
    c.near("model comparison margin", mc["margin_de00"], abs(means[0] - means[1]))
    if bool(mc["caution"]) != any(unrefined):
        c.fail(f"model comparison caution '{mc['caution']}' but runs without --refine: {unrefined}")
    if mc["verdict"] and html.escape(mc["verdict"]) not in text:
        c.fail("report.html lacks the verdict sentence")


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
        return shown == INTERVAL_ENDS_SHOWN.get(tuple(bool(x) for x in want))
    if isinstance(want, int):
        return shown == str(want)
    if isinstance(want, float):
        try:
            return abs(float(shown) - want) <= 6e-6 * abs(want) + 1e-12
        except ValueError:
            return False
    return shown == str(want)


def check_frame_checks(c, d, rep, summ, text):
    """The frame-checks table against summary.json's model_check, field_check, field_fit, frame_flags, facet_length."""
    if "model_check" not in summ:
        if "<h2>Does the frame fit the model?" in text:
            c.fail("summary.json has no model_check but the report has a frame-checks section")
        return
    shown = html_cells(text, "frame_checks")
    if shown is None:
        c.fail("report.html has no table 'frame_checks'")
        return
    fitted_maps = (summ.get("field_fit") or {}).get("fitted", False)
    if fitted_maps != (rep.get("frame_checks_figure") == "report/frame_checks_fields.png"):
        c.fail(f"field_fit fitted {fitted_maps} but the report's field-maps figure is {rep.get('frame_checks_figure')}")
    if fitted_maps:
        check_listed_figure(c, d, rep, "frame_checks_fields.png")
    m, fc, ff = summ["model_check"], summ.get("field_check") or {}, summ.get("field_fit") or {}
    flags, fl = summ.get("frame_flags") or {}, summ.get("facet_length") or {}
    want = {"facet_length_assumed_nm": fl.get("assumed_nm"), "model_check.ran": m.get("ran"),
            "model_check.outlier_pixels": m.get("outlier_pixels"), "model_check.residual_ratio": m.get("residual_ratio"),
            "model_check.residual_ratio_limit": m.get("residual_ratio_limit"), "field_check.ran": fc.get("ran"),
            "field_fit.fitted": ff.get("fitted")}
    want["model_check.grown_outlier_pixels"] = m.get("grown_outlier_pixels")
    for k in ("model_mismatch", "d0_not_constant", "d0_field_not_identifiable", "illumination_not_uniform",
              "illumination_field_not_identifiable", "white_balance_moves_globals", "specimen_tilt_may_bias_d0",
              "facet_length_not_identifiable"):
        want[f"flag.{k}"] = flags.get(k)
    if fl.get("fitted"):
        want.update({"facet_length.used_nm": fl["used_nm"], "facet_length.fit.lo_nm": fl["fit"]["lo_nm"],
                     "facet_length.fit.hi_nm": fl["fit"]["hi_nm"],
                     "facet_length.fit.identifiable": fl["fit"]["identifiable"]})
    elif fl.get("used_nm") is not None and fl.get("used_nm") != fl.get("assumed_nm"):
        want["facet_length.used_nm"] = fl["used_nm"]
    if fl.get("from_height_map"):
        want["facet_length.from_height_map.ratio"] = fl["from_height_map"]["ratio"]
    if summ.get("specimen_tilt"):
        st = summ["specimen_tilt"]
        want.update({"specimen_tilt.tilt_deg": st["tilt_deg"],
                     "specimen_tilt.tilt_quantisation_sd_deg": st["tilt_quantisation_sd_deg"],
                     "specimen_tilt.d0_shift_bound_nm": st["d0_shift_bound_nm"]})
    if fc.get("ran"):
        for g in ("d0", "gain"):
            want[f"field_check.{g}.p_value"] = fc[g]["p_value"]
            want[f"field_check.{g}.slope_x"] = fc[g]["plane"]["slope_x"]
            want[f"field_check.{g}.slope_y"] = fc[g]["plane"]["slope_y"]
    if ff.get("fitted"):
        want.update({"field_fit.d0.model": ff["d0"]["model"], "field_fit.gain.model": ff["gain"]["model"],
                     "field_fit.roughness": ff["roughness"],
                     "field_fit.roughness_standard_error": ff["roughness_standard_error"]})
    if set(shown) != set(want):
        c.fail(f"frame-checks cells {sorted(shown)}, expected {sorted(want)}")
    for k, v in want.items():
        if k in shown and not shown_matches(shown[k], float(v) if isinstance(v, (int, float)) and not isinstance(v, bool)
                                            and k.endswith(("ratio", "limit", "p_value", "slope_x", "slope_y",
                                                            "roughness", "standard_error", "_nm", "_deg")) else v):
            c.fail(f"frame-checks cell {k}: shown '{shown[k]}', summary.json {v}")


def check_global_fit(c, d, rep, summ, text):
    """The Global fit section against invert's summary.json["global_fit"] (see the module doc)."""
    gf = summ.get("global_fit")
    method = gf.get("method") if isinstance(gf, dict) else None
    rg = rep.get("global_fit")
    gfigs = [f for f in rep["figures"] if Path(f).name.startswith("global_fit")]
    if method is None:
        if rg is not None or gfigs or "<h2>Global fit" in text:
            c.fail("summary.json has no global_fit but the report has a Global fit section")
        return
    if rg is None or rg.get("method") != method:
        c.fail(f"global_fit method {method} but the report's block is {rg}")
        return
    if "<h2>Global fit" not in text:
        c.fail("report.html has no Global fit section")
    if method == "sweep":
        if gfigs or rg.get("figures"):
            c.fail(f"global_fit method sweep but the report lists global-fit figures {gfigs}")
        if not re.search(r"<p id='global_fit_sweep'>[^<]*sweep[^<]*</p>", text):
            c.fail("global_fit method sweep but report.html lacks the one-line sweep note")
        return
    if method != "joint":
        c.fail(f"global_fit method '{method}' is neither joint nor sweep")
        return
    check_global_fit_figures(c, d, rep, gf, rg, gfigs)
    check_global_fit_table(c, gf, rg, text)


def check_global_fit_figures(c, d, rep, gf, rg, gfigs):
    """The profile and coarse-grid figures listed, present and decoding; the panels; the coarse best cell."""
    prof = gf.get("profiles") or {}
    coarse = gf.get("coarse") or {}
    n_d0, n_al = len(coarse.get("d0_nm") or []), len(coarse.get("roughness") or [])
    obj = coarse.get("objective") or []
    want_figs = ((["report/global_fit_profiles.png"] if prof else []) +
                 (["report/global_fit_coarse.png"] if n_d0 and n_al and len(obj) == n_d0 * n_al else []))
    if sorted(rg.get("figures", [])) != sorted(want_figs) or sorted(gfigs) != sorted(want_figs):
        c.fail(f"global-fit figures: report block {rg.get('figures')}, figure list {gfigs}, expected {want_figs}")
    for rel in want_figs:
        if not (d / rel).exists():
            c.fail(f"{rel} missing")
        else:
            check_listed_figure(c, d, rep, Path(rel).name)
    if sorted(rg.get("profiled") or []) != sorted(prof):
        c.fail(f"profile panels: report {rg.get('profiled')}, summary.json profiles {sorted(prof)}")
    # the coarse grid's best cell, from summary.json's layout objective[i_d0 * n_roughness + i_roughness]
    if want_figs and want_figs[-1].endswith("coarse.png"):
        cells = [(v, i) for i, v in enumerate(obj) if v is not None]
        want = None
        if cells:
            v, i = min(cells)
            want = {"d0_nm": coarse["d0_nm"][i // n_al], "roughness": coarse["roughness"][i % n_al], "objective": v}
        if rg.get("coarse_best") != want:
            c.fail(f"coarse best cell: report {rg.get('coarse_best')}, recomputed {want}")


def expected_global_cells(gf):
    """{data-key: value} the global-fit tables must show, from summary.json's global_fit alone."""
    prof = gf.get("profiles") or {}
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
                     f"{k}.identifiable": None if p is None else p["identifiable"],
                     f"{k}.standard_error": None if p is None else p.get("standard_error"),
                     f"{k}.resolution": None if p is None else p.get("resolution"),
                     f"{k}.noise_bias": None if p is None else p.get("noise_bias"),
                     f"{k}.simulated_bias": None if p is None else p.get("simulated_bias")})
    want.update({"objective.kind": gf.get("objective"), "objective.trim_fraction": gf.get("trim_fraction"),
                 "objective.value": gf.get("objective_value"), "model_mismatch": flags.get("model_mismatch"),
                 "mismatch_de": gf.get("mismatch_de"), "identifiable": flags.get("identifiable"),
                 "evaluations": gf.get("evaluations"), "sample_colours": gf.get("sample_colours"),
                 "coarse_colours": gf.get("coarse_colours"), "seconds.coarse": sec.get("coarse"),
                 "seconds.local": sec.get("local"), "seconds.profiles": sec.get("profiles")})
    return want


def check_global_fit_table(c, gf, rg, text):
    """Each shown cell of the HTML tables against summary.json (not against the report's own block)."""
    want = expected_global_cells(gf)
    shown = {}
    for tid in ("global_fit_table", "global_fit_numbers"):
        cells = html_cells(text, tid)
        if cells is None:
            c.fail(f"report.html has no table '{tid}'")
        else:
            shown.update(cells)
    if not shown:
        return
    if set(shown) != set(want):
        c.fail(f"global-fit table cells {sorted(set(shown) ^ set(want))} differ between report.html and "
               f"summary.json's global_fit")
    table = rg.get("table") or {}
    for k in sorted(set(shown) & set(want)):
        if not shown_matches(shown[k], want[k]):
            c.fail(f"global-fit table {k}: report.html shows '{shown[k]}', summary.json has {want[k]}")
        if k not in table or table[k] != want[k]:
            c.fail(f"global-fit block {k}: report {table.get(k)}, summary.json {want[k]}")


# ----------------------------------------------------------------------------- --make-scene
# The runs of --make-scene: (name, table, invert options, report options; the reports run in the
# scene's folder, so --compare names a run folder there). Grain mode (L = 0:
# α must be given) also carries the given regions; the whole frame is compared with it. The
# paper-mode runs cover the Global fit section: whole (joint, D0, α and g profiled), flat (joint
# with the gain given: no gain profile) and sweep (--d0-method sweep, the one-line note; no
# height map).
SCENE_RUNS = (("grain_given", "Tgrain.h5", ["--mode", "grain", "--roughness", "30"],
               ["--region", "10,10,20,20", "--region", "60,60,16,16"]),
              ("whole", "T.h5", [], ["--compare", "grain_given"]),
              ("flat", "T.h5", ["--roi", "flat", "--gain", "0.8"], []),
              ("sweep", "T.h5", ["--d0-method", "sweep", "--roi", "32,32,64,64"], []))
# What each run's Global fit section must be: (method, the profiled globals).
EXPECT_GLOBAL = {"grain_given": (None, []), "whole": ("joint", ["d0_nm", "gain", "roughness"]),
                 "flat": ("joint", ["d0_nm", "roughness"]), "sweep": ("sweep", [])}


def make_runs(a, tmp):
    """The 128 × 128 scene, its two tables and the four inversions of SCENE_RUNS in ``tmp``."""
    s = tmp / "S"
    s.mkdir()
    run_tool([a.lutgen, "scene", "--out", s, "--width", "128", "--height", "128", "--seed", "1",
              "--height-step", "0.01"], "lutgen scene")
    run_tool([a.lutgen, "table", "--out", tmp / "T.h5", "--d0", "108:128:0.5", "--theta=-10.5:10.5:0.1",
              "--roughness", "20:40:2", "--quiet"], "lutgen table")
    # L = 0 table for the grain-mode run (the scene's D spans about 88–149 nm); coarse, no --refine:
    # the model comparison's caution line is then exercised too.
    run_tool([a.lutgen, "table", "--out", tmp / "Tgrain.h5", "--d0", "84:154:1", "--theta=-10.5:10.5:0.5",
              "--roughness", "20:40:10", "--facet-length", "0", "--quiet", "--step-check-pairs", "0"],
             "lutgen table (L = 0)")
    for name, table, extra, _ in SCENE_RUNS:
        o = tmp / name
        o.mkdir()
        height = [] if name == "sweep" else ["--height", s / "height.tiff", "--height-unit", "um"]
        run_tool([a.invert, "--image", s / "image.png", "--table", tmp / table, "--out", o, *height, "--quiet",
                  *extra], f"invert ({name})")


def check_reports(a, tmp):
    """The reports of SCENE_RUNS, run in ``tmp`` side by side (single-threaded matplotlib: one per core,
    at least 2), each checked as it finishes; returns the failures."""
    failures = []
    jobs = [(name, report_command(a.report, name, a.lutgen, *rep_extra)) for name, _, _, rep_extra in SCENE_RUNS]
    for name, error in run_side_by_side(jobs, width=max(2, os.cpu_count() or 1), cwd=tmp):
        o = tmp / name
        if error is not None:
            failures.append(f"{name}: {error}")
            continue
        e = check(o)
        rg = (read_json(o / "summary.json").get("report") or {}).get("global_fit") or {}
        got = (rg.get("method"), sorted(rg.get("profiled") or []))
        if got != EXPECT_GLOBAL[name]:
            e.append(f"Global fit section {got} (method, profiled globals), expected {EXPECT_GLOBAL[name]}")
        failures += [f"{name}: {x}" for x in e]
        print(f"{name}: {'ok' if not e else 'FAILED'} ({o})")
    return failures


def check_bad_compare(a, tmp):
    """A missing --compare folder: one line on stderr, non-zero exit, the existing report untouched."""
    o = tmp / "whole"
    outputs = ("report.html", "summary.json")
    if not (o / "report.html").exists():
        return ["bad --compare: not tried (the whole run has no report.html)"]
    before = {f: (o / f).stat().st_mtime_ns for f in outputs}
    p = subprocess.run(report_command(a.report, o, a.lutgen, "--compare", tmp / "missing"),
                       capture_output=True, text=True)
    after = {f: (o / f).stat().st_mtime_ns for f in outputs}
    ok = p.returncode != 0 and len(p.stderr.strip().splitlines()) == 1 and before == after
    print(f"bad --compare: {'ok' if ok else 'FAILED'}")
    if ok:
        return []
    return [f"bad --compare: exit {p.returncode}, stderr {p.stderr.strip()!r}, "
            f"outputs {'untouched' if before == after else 'rewritten'}"]


def make_scene(a):
    """--make-scene: render, tabulate, invert, report and check (see the module doc); returns the failures."""
    t0 = time.time()
    tmp = Path(tempfile.mkdtemp(prefix="report_check."))
    try:
        make_runs(a, tmp)
    except ToolError as e:
        return [f"{e} (in {tmp})"]
    t1 = time.time()
    failures = check_reports(a, tmp)
    t2 = time.time()
    failures += check_bad_compare(a, tmp)
    print(f"times: scene, tables, inverts {t1 - t0:.1f} s; reports and checks {t2 - t1:.1f} s; "
          f"bad --compare {time.time() - t2:.1f} s")
    if not failures:
        shutil.rmtree(tmp)
    return failures


def main():
    here = Path(__file__).resolve().parent
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", help="a folder scripts/report wrote into")
    ap.add_argument("--make-scene", action="store_true", help="render, invert and report a scene, then check")
    ap.add_argument("--lutgen", default=str(built_tool("lutgen")), help="lutgen binary (default: %(default)s)")
    ap.add_argument("--invert", default=str(built_tool("invert")), help="invert binary (default: %(default)s)")
    ap.add_argument("--report", default=str(here / "report"), help="scripts/report (default: %(default)s)")
    a = ap.parse_args()
    # absolute: the reports run in the scene's folder
    a.lutgen, a.invert, a.report = (str(Path(p).resolve()) for p in (a.lutgen, a.invert, a.report))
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
