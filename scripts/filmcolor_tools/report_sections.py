"""The sections of ``scripts/report``, in the report's order, and the two files it writes.

:func:`write_report` runs the report's steps:

1. Read and check the inputs (:func:`report_inputs.load_report_inputs`).
2. One function per section, each drawing its figure into ``DIR/report/``
   and adding the figure, its numbers and the summary block's entry to a
   :class:`ReportBuilder`: Fig. 2.2 image and height map; Fig. 2.3 tilt
   histogram and Fig. 2.4 flat region (with a height map); Fig. 2.5 and 4.1
   (``lutgen chart``); the D0 sweep; the global fit; Fig. 4.2 θm histogram;
   invert's maps; the interactive section (``report_interactive``); Fig. 4.3
   xy diagram; Fig. 4.4 local regions; ambiguity; grains; model comparison
   (``--compare``).
3. ``DIR/report.html`` (figures embedded as data URIs) and ``summary.json``
   with the ``"report"`` block, each written atomically.

The numbers follow the definitions in ``scripts/report``'s docstring.
"""

import base64
import html
import json
import math
import time
from pathlib import Path

import numpy as np

from .io import fail, resolve_stored_path, warn, write_text_atomically
from .plots import plt, save_figure
from .report_comparison import compare_table_html, compare_verdict, plot_compare, run_summary
from .run_folder import amend_manifest
from .report_figures import (REPORT_STYLE, plot_ambiguity, plot_d0_sweep, plot_flat, plot_grains,
                             plot_image_height, plot_regions, plot_theta_hist, plot_tilt_hist, plot_xy)
from .report_global_fit import (GLOBAL_SWEEP_LINE, check_global_fit, coarse_grid, frame_check_cells,
                                frame_check_table_html, global_cell, global_fit_table, global_fit_table_html,
                                global_label, objective_label, plot_global_coarse, plot_global_profiles)
from .report_inputs import load_report_inputs
from .report_interactive import add_interactive
from .report_numbers import (D65_XY, MASK_NAMES, components, grain_histogram, largest_square, pca_xy, side_peaks,
                             skewness, spectral_locus, valid_pixels)
from .runners import ToolError, run_tool

# The HTML page around the sections (no network: figures are data URIs).
PAGE_HEAD = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>filmcolor report</title>",
             "<style>body{font-family:sans-serif;max-width:1400px;margin:auto}section{display:flex;gap:1em;"
             "border-top:1px solid #ccc;padding:.5em 0}img{max-width:900px;height:auto}"
             "table{border-collapse:collapse;font-size:90%}td{border:1px solid #ddd;padding:2px 6px}</style>",
             "</head><body>")


class ReportBuilder:
    """The report being assembled.

    ``sections``: (title, figure path or None, numbers {label: value}, extra
    HTML) in page order; ``block``: ``summary.json["report"]``, whose
    ``figures`` lists every figure relative to the run folder.
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self.figure_dir = self.folder / "report"
        self.figure_dir.mkdir(exist_ok=True)
        self.sections = []
        self.block = {"generator": "scripts/report", "figures": []}

    def add(self, title, fname, numbers, extra=""):
        """A section whose figure ``DIR/report/FNAME`` is already written."""
        self.block["figures"].append(f"report/{fname}")
        self.sections.append((title, self.figure_dir / fname, numbers, extra))

    def add_figure(self, title, fname, fig, numbers, extra=""):
        """Save ``fig`` as ``DIR/report/FNAME`` and add its section."""
        save_figure(fig, self.figure_dir / fname)
        self.add(title, fname, numbers, extra)

    def add_text(self, title, extra):
        """A section without a figure."""
        self.sections.append((title, None, {}, extra))

    def add_invert_map(self, title, fname, numbers):
        """A section showing a map invert wrote beside result.h5 (``DIR/FNAME``)."""
        self.block["figures"].append(fname)
        self.sections.append((title, self.folder / fname, numbers, ""))


def or_dash(v, fmt="{:.4f}"):
    """A number for the tables, "—" when absent."""
    return "—" if v is None else fmt.format(v)


# ----------------------------------------------------------------------------- Fig. 2.2–2.5, 4.1
def add_image_height(b, inp):
    """Fig. 2.2: the image and the height map on the same µm axes, the inverted region dashed."""
    rx, ry, rw, rh = inp.region
    fig, _ = plot_image_height(inp.image, inp.height_nm, inp.region, inp.pixel_um)
    b.add_figure("Fig. 2.2 — image and height map (registered)", "fig2_2_image_height.png", fig,
                 {"image": inp.image_path, "image size (px)": f"{inp.image.shape[1]} × {inp.image.shape[0]}",
                  "pixel size (nm)": inp.pixel_nm, "inverted region (x, y, w, h)": f"{rx}, {ry}, {rw}, {rh} (dashed)",
                  "height map": inp.run.attrs.get("height_map") or "none"})


def add_tilt_histogram(b, inp):
    """Fig. 2.3: the height map's tilt histogram with invert's two-Gaussian fit."""
    fit = inp.run.summary.get("tilt_fit")
    fig, _ = plot_tilt_hist(inp.tilt_deg, fit)
    nums = {"pixels with a tilt": int(np.isfinite(inp.tilt_deg).sum())}
    if fit:
        for i in range(2):
            nums[f"Gaussian {i + 1}: mean, σ, weight"] = (
                f"{fit['mean_deg'][i]:.3f}°, {fit['sigma_deg'][i]:.3f}°, {fit['weight'][i]:.4f}")
        nums["converged, samples"] = f"{fit.get('converged')}, {fit.get('samples')}"
    b.block["tilt_fit"] = fit
    b.add_figure("Fig. 2.3 — tilt histogram with the two-Gaussian fit", "fig2_3_tilt_histogram.png", fig, nums)


def add_flat_region(b, inp):
    """Fig. 2.4: the flat square (invert's ``--roi flat``, else the largest tilt ≤ 3° square without shadow)."""
    rx, ry, rw, rh = inp.region
    tilt, px_um = inp.tilt_deg, inp.pixel_um
    fr = inp.run.summary.get("flat_region")
    if fr:
        flat = (int(fr["x"]), int(fr["y"]), int(fr["side_px"]))
        src = "invert --roi flat"
    else:
        okf = np.isfinite(tilt) & (tilt <= 3.0)
        shadow = np.zeros_like(okf)
        shadow[ry:ry + rh, rx:rx + rw] = inp.run.result["mask"] == 1
        flat = largest_square(okf & ~shadow)
        src = "computed by the report (tilt ≤ 3°, no shadow)"
    x, y, s = flat
    zero = np.isfinite(tilt) & (tilt == 0.0)
    hsub = inp.height_nm[y:y + s, x:x + s]
    b.block["flat_region"] = {"x": x, "y": y, "side_px": s, "side_um": s * px_um, "source": src,
                              "height_range_nm": float(np.nanmax(hsub) - np.nanmin(hsub)) if s else None,
                              "zero_tilt_pixels": int(zero[y:y + s, x:x + s].sum())}
    fig, _ = plot_flat(inp.image, flat, zero, px_um)
    b.add_figure("Fig. 2.4 — flat region (a) and its pixels of tilt exactly 0° (b)", "fig2_4_flat_region.png", fig,
                 {"flat square (x, y, side px)": f"{x}, {y}, {s}", "side (µm)": f"{s * px_um:.2f}",
                  "height range (nm)": f"{b.block['flat_region']['height_range_nm']:.1f}" if s else "—",
                  "pixels of tilt 0° in the square": b.block["flat_region"]["zero_tilt_pixels"], "source": src})


def add_lutgen_charts(b, inp, lutgen, table_override):
    """Fig. 2.5 (principle model) and Fig. 4.1 (the run's table, θm × D0 at its α), drawn by ``lutgen chart``."""
    attrs = inp.run.attrs
    tab = resolve_stored_path(attrs.get("table", ""), inp.run.folder, table_override)
    charts = [("Fig. 2.5 — principle model (parallel film, incidence angle × thickness)", "fig2_5_principle.png",
               ["--principle"])]
    if tab is None:
        warn(f"table '{attrs.get('table')}' not found; Fig. 4.1 left out")
    else:
        charts.append((f"Fig. 4.1 — microfacet model θm × D0, α = {float(attrs['roughness']):g}",
                       "fig4_1_microfacet.png", ["--table", str(tab), "--roughness", str(float(attrs["roughness"]))]))
    for title, fname, args in charts:
        try:
            run_tool([lutgen, "chart", *args, "--out", b.figure_dir / fname], "lutgen chart")
        except ToolError as e:
            fail(e)
        b.add(title, fname, {"command": "lutgen chart " + " ".join(args), **({"table": tab} if tab else {})})


# ----------------------------------------------------------------------------- D0 and the global fit
def add_d0_sweep(b, inp):
    """The D0 sweep: mean ΔE00 at θm = 0 against D0, the threshold band and the chosen D0."""
    res, attrs, summ = inp.run.result, inp.run.attrs, inp.run.summary
    if "d0_sweep" not in res or not len(res["d0_sweep"]):
        return
    thr = float(summ.get("d0_sweep", {}).get("threshold", 15.0))
    sweep = np.asarray(res["d0_sweep"], dtype=np.float64)  # [n, 2]: D0 (nm), mean ΔE00
    fig, _ = plot_d0_sweep(sweep, thr, float(attrs["d0_nm"]))
    i = int(np.nanargmin(sweep[:, 1]))
    below = sweep[sweep[:, 1] < thr, 0]
    joint = (summ.get("global_fit") or {}).get("method") == "joint"
    b.add_figure("D0 sweep — mean ΔE00 against D0", "d0_sweep.png", fig,
                 {"minimum": f"D0 = {sweep[i, 0]:g} nm, mean ΔE00 = {sweep[i, 1]:.3f}",
                  f"ΔE00 < {thr:g}": f"{below.min():g}–{below.max():g} nm" if below.size else "none",
                  "chosen D0 (nm)": float(attrs["d0_nm"]), "roughness α": float(attrs["roughness"]),
                  "gain g": f"{float(attrs['gain']):.5f}",
                  "mean ΔE00 after the fit": f"{float(attrs['mean_delta_e00']):.4f}",
                  **({"D0 chosen by": "the joint global fit (the sweep on a small sample, for comparison)"}
                     if joint else {})})


def add_global_fit(b, inp):
    """Global fit: with ``--d0-method joint`` the profiles, the coarse grid and the table; with sweep one line."""
    gf = inp.run.summary.get("global_fit") or {}
    if gf.get("method") == "sweep":
        b.add_text("Global fit", f"<p id='global_fit_sweep'>{html.escape(GLOBAL_SWEEP_LINE)}</p>")
        b.block["global_fit"] = {"method": "sweep", "figures": []}
        return
    if gf.get("method") != "joint":
        return
    check_global_fit(gf, inp.run.folder / "summary.json")
    t, names, profiled = global_fit_table(gf)
    figs = []
    flags = gf.get("flags") or {}
    nums = {"method": "joint (invert --d0-method joint)", "objective": objective_label(gf),
            "objective value (ΔE00)": global_cell(gf.get("objective_value")),
            "identifiable": global_cell(flags.get("identifiable")),
            "model mismatch": global_cell(flags.get("model_mismatch"))}
    for k in names:
        nums[f"{global_label(k, gf)[0]}"] = (
            f"{global_cell(t[k + '.value'])} [{global_cell(t[k + '.lo'])}, {global_cell(t[k + '.hi'])}]"
            if t[k + ".fitted"] else f"{global_cell(t[k + '.value'])} (given, no profile)")
    table_html = global_fit_table_html(gf, t, names)
    if profiled:
        fig, _ = plot_global_profiles(gf, profiled)
        b.add_figure("Global fit — profiles and intervals of the joint fit", "global_fit_profiles.png", fig, nums,
                     table_html)
        figs.append("report/global_fit_profiles.png")
    else:
        b.add_text("Global fit — joint fit (every global given: no profiles)", table_html)
    drawn, coarse_best = add_global_coarse(b, gf)
    if drawn:
        figs.append("report/global_fit_coarse.png")
    b.block["global_fit"] = {"method": "joint", "figures": figs, "profiled": profiled, "globals": names,
                             "table": t, "coarse_best": coarse_best}


def add_frame_checks(b, inp):
    """Does the frame fit the model: the outlier mask, the residual ratio, the field check and fit, the facet length.

    With a fitted D0 or gain field, its maps (result.h5 ``d0_nm``, ``exposure_gain``) are drawn beside the table.
    """
    summ = inp.run.summary
    if "model_check" not in summ:
        return
    b.block["frame_checks"] = frame_check_cells(summ)
    res = inp.run.result
    if not (summ.get("field_fit") or {}).get("fitted") or "d0_nm" not in res or "exposure_gain" not in res:
        b.add_text("Does the frame fit the model?", frame_check_table_html(summ))
        return
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8))
    nums = {}
    for ax, key, label in ((axes[0], "d0_nm", "D0 of the fitted field (nm)"),
                           (axes[1], "exposure_gain", "exposure gain g of the fitted field")):
        v = np.asarray(res[key], dtype=np.float64)
        im = ax.imshow(v, cmap="viridis", interpolation="nearest")
        ax.set_title(label, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        finite = v[np.isfinite(v)]
        nums[f"{key} range"] = f"{finite.min():.5g}–{finite.max():.5g}" if finite.size else "—"
    b.block["frame_checks_figure"] = "report/frame_checks_fields.png"
    b.add_figure("Does the frame fit the model? — the fitted fields", "frame_checks_fields.png", fig, nums,
                 frame_check_table_html(summ))


def add_global_coarse(b, gf):
    """The coarse (D0, α) grid's heat map. Returns (drawn, best cell or None).

    Without a usable grid in summary.json the figure is left out (a warning);
    the best cell is None when no cell was evaluated.
    """
    grid = coarse_grid(gf)
    if grid is None:
        warn("summary.json global_fit has no usable coarse grid; its heat map left out")
        return False, None
    d0c, alc, objc = grid
    coarse_best = None
    if np.isfinite(objc).any():
        i, k = np.unravel_index(int(np.nanargmin(objc)), objc.shape)
        coarse_best = {"d0_nm": float(d0c[i]), "roughness": float(alc[k]), "objective": float(objc[i, k])}
    fig, _ = plot_global_coarse(gf, grid)
    b.add_figure("Global fit — coarse grid over (D0, α)", "global_fit_coarse.png", fig,
                 {"grid": f"{d0c.size} D0 ({d0c.min():g}–{d0c.max():g} nm) × {alc.size} α ({alc.min():g}–{alc.max():g})",
                  "cells evaluated": f"{int(np.isfinite(objc).sum())} of {objc.size}",
                  "best cell": ("—" if coarse_best is None else
                                f"D0 {coarse_best['d0_nm']:g} nm, α {coarse_best['roughness']:g}, "
                                f"objective {coarse_best['objective']:.4f}"),
                  "joint fit": f"D0 {global_cell(gf.get('d0_nm'))} nm, α {global_cell(gf.get('roughness'))}",
                  "coarse-sample colours": global_cell(gf.get("coarse_colours"))})
    return True, coarse_best


# ----------------------------------------------------------------------------- Fig. 4.2, maps, Fig. 4.3
def add_theta_histogram(b, inp, valid):
    """Fig. 4.2: the recovered θm histogram, its mean, skewness and side peaks."""
    th = inp.run.result["theta_m_deg"][valid].astype(np.float64)
    neg, pos, c, s = side_peaks(th)
    ts = {"valid_pixels": int(valid.sum()), "mean_deg": float(th.mean()), "std_deg": float(th.std()),
          "skewness": skewness(th), "median_deg": float(np.median(th)),
          "side_peak_neg_deg": None if neg is None else round(neg, 4),
          "side_peak_pos_deg": None if pos is None else round(pos, 4)}
    band, sd_numbers = None, {}
    if "theta_m_sd_deg" in inp.run.result:
        # The histogram's spread from each pixel's own noise: 20 replicates of
        # θm + σθm·N(0, 1) (seeded), ±2 SD of each bin's count.
        sd = inp.run.result["theta_m_sd_deg"][valid].astype(np.float64)
        ok = np.isfinite(sd)
        edges = np.arange(c[0] - 0.05, c[-1] + 0.1, 0.1)
        rng = np.random.default_rng(1)
        reps = np.array([np.histogram(th[ok] + sd[ok] * rng.standard_normal(int(ok.sum())), bins=edges)[0]
                         for _ in range(20)], dtype=np.float64)
        mean, spread = reps.mean(axis=0), reps.std(axis=0)
        band = (edges, mean - 2 * spread, mean + 2 * spread)
        ts["theta_m_sd_median_deg"] = float(np.median(sd[ok])) if ok.any() else None
        sd_numbers = {"median σθm from noise (°)": (f"{ts['theta_m_sd_median_deg']:.4f}"
                                                   if ts["theta_m_sd_median_deg"] is not None else "—")}
    b.block["theta_m"] = ts
    fig, _ = plot_theta_hist(th, ts, c, s, band=band)
    b.add_figure("Fig. 4.2 — recovered θm histogram and its symmetry", "fig4_2_theta_histogram.png", fig,
                 {**sd_numbers, "valid pixels": ts["valid_pixels"], "mean θm (°)": f"{ts['mean_deg']:.4f}",
                  "median θm (°)": f"{ts['median_deg']:.4f}", "std (°)": f"{ts['std_deg']:.4f}",
                  "skewness": f"{ts['skewness']:.4f}",
                  "side peaks (°)": f"{ts['side_peak_neg_deg']} / {ts['side_peak_pos_deg']}",
                  "peak asymmetry |neg + pos| (°)": (f"{abs(neg + pos):.2f}" if neg is not None and pos is not None
                                                     else "—")})


def add_invert_maps(b, inp, valid):
    """The maps invert wrote beside result.h5 (θm, D, ΔE00, mask), each with its numbers."""
    res = inp.run.result
    for fname, title in (("theta_m.png", "θm map"), ("thickness.png", "film thickness D map"),
                         ("delta_e00.png", "ΔE00 map"), ("mask.png", "mask")):
        if not (inp.run.folder / fname).exists():
            continue
        if fname == "mask.png":
            nums = {MASK_NAMES[k]: int((res["mask"] == k).sum()) for k in range(len(MASK_NAMES))}
        elif fname == "thickness.png":
            v = res["thickness_nm"][valid]
            nums = {"mean D (nm)": f"{v.mean():.2f}", "range (nm)": f"{v.min():.2f}–{v.max():.2f}"}
        elif fname == "delta_e00.png":
            v = res["delta_e00"][valid]
            nums = {"mean ΔE00": f"{v.mean():.4f}", "95th percentile": f"{np.percentile(v, 95):.4f}"}
        else:
            th = res["theta_m_deg"][valid].astype(np.float64)
            nums = {"range (°)": f"{th.min():.2f}–{th.max():.2f}"}
        b.add_invert_map(f"Map — {title} (written by invert)", fname, nums)


def add_xy(b, inp, valid):
    """Fig. 4.3: every valid pixel's CIE 1931 xy with the global principal axis and the white point."""
    xy = inp.run.result["pixel_xy"][valid].astype(np.float64)
    mu, axis, frac, dist = pca_xy(xy)
    b.block["xy"] = {"valid_pixels": int(valid.sum()), "mean_x": float(mu[0]), "mean_y": float(mu[1]),
                     "std_x": float(xy[:, 0].std()), "std_y": float(xy[:, 1].std()),
                     "axis": [float(axis[0]), float(axis[1])], "variance_fraction": frac,
                     "white_point_distance": dist, "white_point": list(D65_XY)}
    fig, _ = plot_xy(xy, spectral_locus())
    b.add_figure("Fig. 4.3 — CIE 1931 xy chromaticity of every valid pixel", "fig4_3_xy.png", fig,
                 {"valid pixels": int(valid.sum()), "mean x, y": f"{mu[0]:.6f}, {mu[1]:.6f}",
                  "std x, y": f"{xy[:, 0].std():.5f}, {xy[:, 1].std():.5f}",
                  "global principal axis variance fraction": f"{frac:.4f}",
                  "white point distance from the global axis": f"{dist:.5f}"})


# ----------------------------------------------------------------------------- Fig. 4.4 local regions
def given_region_masks(inp, valid):
    """The ``--region`` boxes clipped to the inverted region, as masks [h, w] of its valid pixels."""
    rx, ry, rw, rh = inp.region
    regions = []
    for (x, y, w, h) in inp.given_regions:
        x0, y0 = max(x - rx, 0), max(y - ry, 0)
        x1, y1 = min(x + w - rx, rw), min(y + h - ry, rh)
        if x1 <= x0 or y1 <= y0:
            fail(f"--region {x},{y},{w},{h} lies outside the inverted region {rx},{ry},{rw},{rh}")
        m = np.zeros_like(valid)
        m[y0:y1, x0:x1] = True
        regions.append({"source": "given", "_m": m & valid})
    return regions


def auto_grain_regions(inp, valid, options):
    """The largest grains: 4-connected components of one D bin, of distinct bins, large enough."""
    rx, ry, rw, _ = inp.region
    bin_nm = options.grain_bin_nm
    lab = np.where(valid, np.floor(np.nan_to_num(inp.run.result["thickness_nm"]) / bin_nm), -1).astype(np.int64)
    regions, used = [], set()
    for lb, pix in sorted(components(lab, valid), key=lambda t: -len(t[1])):
        if len(regions) >= options.auto_regions or len(pix) < options.min_region_px:
            break
        if lb in used:
            continue
        used.add(lb)
        m = np.zeros(valid.size, dtype=bool)
        m[pix] = True
        regions.append({"source": f"auto: grain, D bin {lb * bin_nm:g}–{(lb + 1) * bin_nm:g} nm",
                        "_m": m.reshape(valid.shape), "bin": int(lb), "bin_nm": bin_nm,
                        "seed_xy": [int(pix[0] % rw + rx), int(pix[0] // rw + ry)]})
    return regions


def describe_region(r, inp):
    """A region's bounding box (image pixels), its xy principal axis and its spread of D and θm."""
    res = inp.run.result
    rx, ry = inp.region[:2]
    m = r["_m"]
    ys, xs = np.nonzero(m)
    r["_pix"] = (ys, xs)
    r["pixels"] = int(m.sum())
    r["x"], r["y"] = int(xs.min() + rx) if len(xs) else 0, int(ys.min() + ry) if len(ys) else 0
    r["w"] = int(xs.max() - xs.min() + 1) if len(xs) else 0
    r["h"] = int(ys.max() - ys.min() + 1) if len(ys) else 0
    if r["pixels"] < 3:
        fail(f"region {r['x']},{r['y']},{r['w']},{r['h']} has fewer than 3 valid pixels")
    r["_xy"] = res["pixel_xy"][m].astype(np.float64)
    rmu, rax, rfrac, rdist = pca_xy(r["_xy"])
    dv = res["thickness_nm"][m].astype(np.float64)
    tv = res["theta_m_deg"][m].astype(np.float64)
    r.update({"mean_xy": [float(rmu[0]), float(rmu[1])], "axis": [float(rax[0]), float(rax[1])],
              "variance_fraction": rfrac, "white_point_distance": rdist,
              "thickness_mean_nm": float(dv.mean()), "thickness_std_nm": float(dv.std()),
              "thickness_range_nm": float(dv.max() - dv.min()),
              "theta_m_std_deg": float(tv.std())})


def add_regions(b, inp, valid, options):
    """Fig. 4.4: the given regions, else the largest grains; returns how many."""
    regions = given_region_masks(inp, valid) if inp.given_regions else auto_grain_regions(inp, valid, options)
    for r in regions:
        describe_region(r, inp)
    if regions:
        fig, _ = plot_regions(inp.image, regions, inp.region, inp.pixel_um)
        nums = {}
        for i, r in enumerate(regions):
            nums[f"R{i + 1} ({r['source']})"] = (
                f"bbox {r['x']},{r['y']},{r['w']},{r['h']}; {r['pixels']} px; variance fraction "
                f"{r['variance_fraction']:.4f}; white-point distance {r['white_point_distance']:.5f}; "
                f"D = {r['thickness_mean_nm']:.2f} ± {r['thickness_std_nm']:.2f} nm "
                f"(range {r['thickness_range_nm']:.2f}); σθm {r['theta_m_std_deg']:.2f}°")
        b.add_figure("Fig. 4.4 — local regions: one grain, one thickness?", "fig4_4_regions.png", fig, nums)
    b.block["regions"] = [{k: v for k, v in r.items() if not k.startswith("_")} for r in regions]
    b.block["region_rule"] = (
        "given (--region, image coordinates, clipped)" if inp.given_regions else
        f"auto: largest 4-connected components of equal floor(D / {options.grain_bin_nm:g} nm), "
        f"distinct bins, >= {options.min_region_px} px, at most {options.auto_regions}")
    return len(regions)


# ----------------------------------------------------------------------------- ambiguity, grains, comparison
def ambiguity_numbers(res, summ):
    """The ambiguity block: mask 6 among the answered pixels, the gap statistics, the other-flank share."""
    amb_info = summ.get("ambiguity") or {}
    answered = np.isin(res["mask"], (0, 6))
    amb = res["mask"] == 6
    n_ans, n_amb = int(answered.sum()), int(amb.sum())
    gap = res["ambiguity_gap_de00"].astype(np.float64)
    alt = res["alternative_theta_m_deg"].astype(np.float64)
    thv = res["theta_m_deg"].astype(np.float64)
    g = gap[answered & np.isfinite(gap)]
    thr_amb = float(amb_info.get("delta_e00", 1.0))
    okalt = answered & np.isfinite(alt) & np.isfinite(thv) & (np.abs(thv) > 1e-9)
    # "other flank": the alternative lies nearer −θm than θm
    flank = int((np.abs(alt[okalt] + thv[okalt]) < np.abs(alt[okalt] - thv[okalt])).sum())
    tr = summ.get("truth") or {}
    ra = {"ambiguous_pixels": n_amb, "answered_pixels": n_ans,
          "ambiguous_fraction": (n_amb / n_ans) if n_ans else None,
          "threshold_de00": thr_amb,
          "neighbourhood_theta_m_deg": amb_info.get("neighbourhood_theta_m_deg"),
          "neighbourhood_thickness_nm": amb_info.get("neighbourhood_thickness_nm"),
          "exact": amb_info.get("exact"),
          "pixels_with_alternative": int(g.size),
          "gap_median_de00": float(np.median(g)) if g.size else None,
          "gap_below_threshold": int((g < thr_amb).sum()),
          "other_flank_fraction": (flank / int(okalt.sum())) if okalt.any() else None,
          "invert_ambiguous_fraction": amb_info.get("ambiguous_fraction")}
    for k in ("theta_rms_deg", "theta_rms_unambiguous_deg", "d_rms_nm", "d_rms_unambiguous_nm",
              "abs_theta_rms_deg", "unambiguous_pixels"):
        if k in tr:
            ra["truth_" + k] = tr[k]
    return ra, answered, amb


def add_ambiguity(b, inp):
    """Ambiguity (invert's ambiguity search: mask 6 and the gap maps), when result.h5 has them."""
    res, summ = inp.run.result, inp.run.summary
    if "ambiguity_gap_de00" not in res or "alternative_theta_m_deg" not in res:
        return
    ra, answered, amb = ambiguity_numbers(res, summ)
    b.block["ambiguity"] = ra
    fig, _ = plot_ambiguity(res, answered, amb, ra["threshold_de00"])
    tr = summ.get("truth") or {}
    nums = {"ambiguous fraction": f"{or_dash(ra['ambiguous_fraction'])} ({ra['ambiguous_pixels']} of "
                                  f"{ra['answered_pixels']} answered pixels)",
            "threshold --ambiguity-de (ΔE00)": f"{ra['threshold_de00']:g}",
            "neighbourhood (θm ±°, D ±nm)": f"{or_dash(ra['neighbourhood_theta_m_deg'], '{:g}')}, "
                                            f"{or_dash(ra['neighbourhood_thickness_nm'], '{:.2f}')}",
            "exact search": ra["exact"],
            "pixels with an alternative": ra["pixels_with_alternative"],
            "median gap (ΔE00)": or_dash(ra["gap_median_de00"]),
            "alternatives on the other flank (nearer −θm)": or_dash(ra["other_flank_fraction"], "{:.3f}")}
    if "theta_rms_deg" in tr:
        nums["θm RMS all / unambiguous (°)"] = (f"{or_dash(tr.get('theta_rms_deg'))} / "
                                                f"{or_dash(tr.get('theta_rms_unambiguous_deg'))} "
                                                f"({tr.get('unambiguous_pixels', '—')} unambiguous px)")
        nums["|θm| RMS (°)"] = or_dash(tr.get("abs_theta_rms_deg"))
        nums["D RMS all / unambiguous (nm)"] = f"{or_dash(tr.get('d_rms_nm'))} / {or_dash(tr.get('d_rms_unambiguous_nm'))}"
    b.add_figure("Ambiguity — is another answer as good?", "ambiguity.png", fig, nums)


def grain_numbers(res, summ):
    """The grains block: count, pixels in grains, thickness mean and SD (ddof 1), histogram on invert's bins."""
    gid = res["grain_id"].astype(np.int64)
    gthk = res["grain_thickness_nm"].astype(np.float64)
    gs = summ.get("grains") or {}
    hs = gs.get("thickness_histogram") or {}
    bin_nm = float(hs.get("bin_nm", 1.0))
    first = float(hs["first_edge_nm"]) if "first_edge_nm" in hs else (
        math.floor(float(gthk.min()) / bin_nm) * bin_nm if gthk.size else 0.0)
    hist = grain_histogram(gthk, bin_nm, first)
    if hist is None:  # the stored first edge lies above a grain: start at the lowest grain
        first = math.floor(float(gthk.min()) / bin_nm) * bin_nm
        hist = grain_histogram(gthk, bin_nm, first)
    n_in = int((gid >= 0).sum())
    n_ans = int(np.isin(res["mask"], (0, 6)).sum())
    rg = {"count": int(gthk.size), "pixels_in_grains": n_in,
          "pixels_in_grains_fraction": (n_in / n_ans) if n_ans else None,
          "thickness_mean_nm": float(gthk.mean()) if gthk.size else None,
          "thickness_sd_nm": float(gthk.std(ddof=1)) if gthk.size > 1 else None,
          "thickness_histogram": {"bin_nm": bin_nm, "first_edge_nm": first, "grains": hist},
          "tolerance_nm": gs.get("tolerance_nm"), "min_pixels": gs.get("min_pixels"),
          "eight_connected": gs.get("eight_connected"), "window_nm": gs.get("window_nm"),
          "refined_grains": gs.get("refined_grains")}
    if "grain_pixel_count" in res and gthk.size:
        pc = res["grain_pixel_count"].astype(np.float64)
        rg["pixels_per_grain_mean"] = float(pc.mean())
        rg["pixels_per_grain_max"] = int(pc.max())
    return rg, gid, gthk, n_ans


def add_grains(b, inp):
    """Grains (invert --mode grain): the grain-id map, each grain's thickness, the thickness histogram."""
    res = inp.run.result
    if "grain_id" not in res or "grain_thickness_nm" not in res:
        return
    rg, gid, gthk, n_ans = grain_numbers(res, inp.run.summary)
    b.block["grains"] = rg
    hs = rg["thickness_histogram"]
    bin_nm, first = hs["bin_nm"], hs["first_edge_nm"]
    fig, _ = plot_grains(gid, gthk, hs["grains"], bin_nm, first)
    nums = {"grains": rg["count"],
            "pixels in grains": (f"{rg['pixels_in_grains']} of {n_ans} answered "
                                 f"({or_dash(rg['pixels_in_grains_fraction'], '{:.4f}')})"),
            "thickness mean ± sd (nm)": (f"{or_dash(rg['thickness_mean_nm'], '{:.3f}')} ± "
                                         f"{or_dash(rg['thickness_sd_nm'], '{:.3f}')}"),
            "thickness range (nm)": (f"{gthk.min():.2f}–{gthk.max():.2f}" if gthk.size else "—"),
            "tolerance (nm)": rg["tolerance_nm"], "min pixels per grain": rg["min_pixels"],
            "8-connected": rg["eight_connected"], "window (nm)": rg["window_nm"],
            "refined grains": rg["refined_grains"],
            "pixels per grain (mean, max)": (f"{rg['pixels_per_grain_mean']:.1f}, {rg['pixels_per_grain_max']}"
                                             if "pixels_per_grain_mean" in rg else "—"),
            "histogram bins": f"{bin_nm:g} nm from {first:g} nm"}
    b.add_figure("Grains — one thickness per grain (grain mode)", "grains.png", fig, nums)


def add_model_comparison(b, inp):
    """Model comparison (--compare): both runs' ΔE00, their table and the verdict."""
    if inp.compare is None:
        return
    here, other = inp.run.folder.resolve(), inp.compare.folder.resolve()
    name_a, name_b = (here.name, other.name) if here.name != other.name else (str(here), str(other))
    runs = [run_summary(inp.run, f"this run ({name_a})"), run_summary(inp.compare, f"compared run ({name_b})")]
    fav, idx, margin, verdict, caution = compare_verdict(runs)
    fig, _ = plot_compare(runs)
    b.block["model_comparison"] = {
        "compare_dir": str(other),
        "runs": [{k: v for k, v in r.items() if not k.startswith("_")} for r in runs],
        "hypotheses": [r["hypothesis"] for r in runs],
        "mean_delta_e00": [r["mean_delta_e00"] for r in runs],
        "favoured": fav, "favoured_run": (None if idx is None else ("this", "compare")[idx]),
        "margin_de00": margin, "verdict": verdict, "caution": caution}
    nums = {"verdict": verdict}
    if caution:
        nums["caution"] = caution
    for r in runs:
        nums[r["label"]] = (f"{r['hypothesis']}, {r['mode']} mode, L = "
                            f"{'—' if r['facet_length_nm'] is None else format(r['facet_length_nm'], 'g')} nm, "
                            f"mean ΔE00 {'—' if r['mean_delta_e00'] is None else format(r['mean_delta_e00'], '.4f')}"
                            f"; {r['dir']}")
    b.add_figure("Model comparison — which hypothesis do the data favour?", "model_comparison.png", fig, nums,
                 compare_table_html(runs, verdict, caution))


# ----------------------------------------------------------------------------- output
def report_html(b, inp):
    """The self-contained page: the run's globals, then each section (figure as a data URI, its numbers)."""
    attrs, summ = inp.run.attrs, inp.run.summary
    grain_mode = str(attrs.get("mode", summ.get("mode"))) == "grain"
    parts = [*PAGE_HEAD, f"<h1>filmcolor report: {html.escape(str(inp.run.folder.resolve()))}</h1>",
             f"<p>mode {html.escape(str(summ.get('mode')))}, D0 "
             f"{'per grain' if grain_mode else format(attrs['d0_nm'], 'g') + ' nm'}, "
             f"α {attrs['roughness']:g}, "
             f"g {attrs['gain']:.5f}, mean ΔE00 {attrs['mean_delta_e00']:.4f}, table "
             f"{html.escape(str(attrs.get('table')))}</p>"]
    for title, path, nums, extra in b.sections:
        if path is None:
            parts.append(f"<section><div><h2>{html.escape(title)}</h2>{extra}</div></section>")
            continue
        b64 = base64.b64encode(Path(path).read_bytes()).decode()
        rows = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>"
                       for k, v in nums.items())
        parts.append(f"<section><div><h2>{html.escape(title)}</h2><img alt='{html.escape(Path(path).name)}' "
                     f"src='data:image/png;base64,{b64}'>{extra}</div><div><h3>numbers</h3><table>{rows}</table>"
                     f"</div></section>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_outputs(b, inp, t0):
    """summary.json with the "report" block (and its new size and CRC-32 in run.json), then report.html, each
    renamed into place."""
    b.block["seconds"] = round(time.time() - t0, 3)
    summ = inp.run.summary
    summ["report"] = b.block
    page = report_html(b, inp)
    js = json.dumps(summ, indent=2, sort_keys=True,
                    default=lambda o: o.item() if hasattr(o, "item") else str(o)) + "\n"
    write_text_atomically(inp.run.folder / "summary.json", js)
    amend_manifest(inp.run.folder, ["summary.json"], write_text_atomically)  # the folder stays its run's
    write_text_atomically(inp.run.folder / "report.html", page)


def write_report(options):
    """The whole report of ``options.dir`` (the parsed command line of ``scripts/report``)."""
    t0 = time.time()
    inp = load_report_inputs(options)
    with plt.rc_context(REPORT_STYLE):
        b = ReportBuilder(inp.run.folder)
        add_image_height(b, inp)
        if inp.tilt_deg is not None:
            add_tilt_histogram(b, inp)
            add_flat_region(b, inp)
        add_lutgen_charts(b, inp, options.lutgen, options.table)
        add_d0_sweep(b, inp)
        add_global_fit(b, inp)
        add_frame_checks(b, inp)
        valid = valid_pixels(inp.run.result)
        add_theta_histogram(b, inp, valid)
        add_invert_maps(b, inp, valid)
        add_interactive(b, inp)
        add_xy(b, inp, valid)
        n_regions = add_regions(b, inp, valid, options)
        add_ambiguity(b, inp)
        add_grains(b, inp)
        add_model_comparison(b, inp)
    write_outputs(b, inp, t0)
    print(f"report: {inp.run.folder / 'report.html'} ({len(b.block['figures'])} figures, {n_regions} regions, "
          f"{time.time() - t0:.1f} s)")
