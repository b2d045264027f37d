"""The Global fit section of ``scripts/report``: invert's joint fit of D0, α, g (and the film index).

``summary.json["global_fit"]`` as invert wrote it (``invert --d0-method
joint``, the default): the fitted globals, their profiles (the objective
against one global's value with the others re-optimised) with intervals and
identifiability, the coarse (D0, α) grid and the fit's own numbers. This
module checks that block, turns it into the section's table (cells keyed by
``data-key``, which ``scripts/report_check.py`` reads back) and draws the
profile panels and the coarse grid's heat map. With ``--d0-method sweep`` the
section is the one line :data:`GLOBAL_SWEEP_LINE`.
"""

import html

import numpy as np

from .io import fail
from .plots import colormap_with_bad, plt

GLOBAL_SWEEP_LINE = ("The paper's θm = 0 sweep chose D0, then α and g (invert --d0-method sweep): "
                     "no joint fit, no profiles or intervals.")

# The globals in the table's row order, and the summary.json flag that says each sits at its bound.
GLOBAL_ORDER = ("d0_nm", "roughness", "gain", "film_index")
GLOBAL_EDGE_FLAG = {"d0_nm": "d0_at_table_edge", "roughness": "roughness_at_table_edge",
                    "gain": "gain_at_search_bound", "film_index": "film_index_at_bound"}
# How a profile's interval_open [low end, high end] is shown in the table.
INTERVAL_ENDS_SHOWN = {(False, False): "closed", (True, False): "open low", (False, True): "open high",
                       (True, True): "open both"}


def global_label(name, gf):
    """(short name, axis label with unit) of one global of the joint fit."""
    if name == "d0_nm":
        return "D0", "macro film thickness D0 (nm)"
    if name == "roughness":
        return "α", "roughness α (lobe exponent, dimensionless)"
    if name == "gain":
        return "g", "camera gain g (dimensionless)"
    if name in ("white_balance_r", "white_balance_b"):  # --fit white-balance (w_G = 1 holds the scale)
        channel = name[-1].upper()
        return f"w_{channel}", f"white-balance gain of {channel} (× G's, dimensionless)"
    model = (gf.get("film_index") or {}).get("model")
    if model == "void_fraction":
        return "film void fraction", "Bruggeman void fraction of the film (dimensionless)"
    return "film index scale", "film index scale (× the table's n, dimensionless)"


def objective_label(gf):
    """The joint fit's objective in words, for axis labels."""
    if gf.get("objective") == "trimmed":
        keep = 100.0 * (1.0 - float(gf.get("trim_fraction", 0.0)))
        return f"trimmed mean ΔE00 (best {keep:g} % of the fit sample)"
    return "mean ΔE00 over the fit sample"


def floats(v):
    """A JSON list (null = not evaluated) as a float array with NaN."""
    return np.array([np.nan if x is None else float(x) for x in (v or [])], dtype=np.float64)


def global_value(name, gf):
    """The fitted (or given) value of one global: the block's own number, else its profile's best."""
    if name == "film_index":
        v = (gf.get("film_index") or {}).get("parameter")
    else:
        v = gf.get(name)
    if v is None:
        v = ((gf.get("profiles") or {}).get(name) or {}).get("best")
    return None if v is None else float(v)


def check_global_fit(gf, where):
    """Refuse (one line) a joint global_fit block whose profiles lack what the section draws."""
    prof = gf.get("profiles")
    if not isinstance(prof, dict):
        fail(f"{where}: global_fit (method joint) has no 'profiles' object")
    for k, p in prof.items():
        miss = [f for f in ("value", "objective", "best", "interval", "interval_open", "identifiable")
                if not isinstance(p, dict) or f not in p]
        if miss:
            fail(f"{where}: global_fit profile '{k}' lacks {', '.join(miss)}")
        if len(p["value"]) != len(p["objective"]) or len(p["interval"]) != 2 or len(p["interval_open"]) != 2:
            fail(f"{where}: global_fit profile '{k}': value/objective lengths differ or the interval is not [lo, hi]")


def global_fit_table(gf):
    """The global-fit table as {data-key: value} (values as in summary.json; None = not applicable),
    the rows' globals in order, and which of them have a profile."""
    prof = gf.get("profiles") or {}
    flags = gf.get("flags") or {}
    names = [k for k in GLOBAL_ORDER if k in prof or (k != "film_index" and gf.get(k) is not None)
             or (k == "film_index" and gf.get("film_index"))]
    names += [k for k in prof if k not in names]  # a profile of a global this report does not know
    t = {}
    for k in names:
        p = prof.get(k)
        t[f"{k}.fitted"] = p is not None
        t[f"{k}.value"] = global_value(k, gf)
        t[f"{k}.lo"] = None if p is None else p["interval"][0]
        t[f"{k}.hi"] = None if p is None else p["interval"][1]
        t[f"{k}.open"] = None if p is None else [bool(x) for x in p["interval_open"]]
        t[f"{k}.at_edge"] = flags.get(GLOBAL_EDGE_FLAG.get(k, ""))
        t[f"{k}.identifiable"] = None if p is None else bool(p["identifiable"])
        t[f"{k}.standard_error"] = None if p is None else p.get("standard_error")
        t[f"{k}.resolution"] = None if p is None else p.get("resolution")
        t[f"{k}.noise_bias"] = None if p is None else p.get("noise_bias")
        t[f"{k}.simulated_bias"] = None if p is None else p.get("simulated_bias")
    sec = gf.get("seconds") or {}
    t.update({"objective.kind": gf.get("objective"), "objective.trim_fraction": gf.get("trim_fraction"),
              "objective.value": gf.get("objective_value"), "model_mismatch": flags.get("model_mismatch"),
              "mismatch_de": gf.get("mismatch_de"), "identifiable": flags.get("identifiable"),
              "evaluations": gf.get("evaluations"), "sample_colours": gf.get("sample_colours"),
              "coarse_colours": gf.get("coarse_colours"),
              "seconds.coarse": sec.get("coarse"), "seconds.local": sec.get("local"),
              "seconds.profiles": sec.get("profiles")})
    return t, names, [k for k in names if k in prof]


def global_cell(v):
    """How a global-fit table value is shown (scripts/report_check.py parses these back)."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, list):  # interval_open [low, high]
        return INTERVAL_ENDS_SHOWN[tuple(v)]
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def global_fit_table_html(gf, t, names):
    """Short HTML table of the joint fit: one row per global, then the fit's own numbers."""
    def td(key):
        return f"<td data-key='{html.escape(key)}'>{html.escape(global_cell(t.get(key)))}</td>"
    head = "".join(f"<td><b>{html.escape(c)}</b></td>" for c in (
        "global", "fitted", "value", "interval low", "interval high", "interval ends",
        "at table edge / search bound", "identifiable", "standard error", "resolution (systematic)",
        "noise bias (SIMEX)", "simulated bias"))
    rows = "".join(
        f"<tr><td>{html.escape(global_label(k, gf)[1])}</td>" + "".join(
            td(f"{k}.{c}") for c in ("fitted", "value", "lo", "hi", "open", "at_edge", "identifiable",
                                     "standard_error", "resolution", "noise_bias", "simulated_bias")) + "</tr>"
        for k in names)
    fit_rows = (("objective", "objective.kind"), ("trimmed share", "objective.trim_fraction"),
                ("objective value (ΔE00)", "objective.value"), ("model mismatch", "model_mismatch"),
                ("mismatch threshold (ΔE00)", "mismatch_de"), ("all fitted globals identifiable", "identifiable"),
                ("objective evaluations", "evaluations"), ("fit-sample colours", "sample_colours"),
                ("coarse-sample colours", "coarse_colours"), ("seconds: coarse grid", "seconds.coarse"),
                ("seconds: local fit", "seconds.local"), ("seconds: profiles", "seconds.profiles"))
    fit = "".join(f"<tr><td>{html.escape(label)}</td>{td(key)}</tr>" for label, key in fit_rows)
    iv = gf.get("interval") or {}
    level = iv.get("level")
    rule = (f"<p><i>interval: {html.escape(str(iv.get('method', '—')))}, "
            f"{'' if level is None else html.escape(global_cell(100 * float(level))) + ' %, '}z = "
            f"{html.escape(global_cell(iv.get('z')))}: {html.escape(str(iv.get('rule', '')))}; the resolution is "
            "the systematic error of the fit (the θm column's chords and the convergence), to be added on both "
            "sides, not a part of the interval</i></p>")
    return (f"<h3>joint global fit</h3><table id='global_fit_table'><tr>{head}</tr>{rows}</table>"
            f"<table id='global_fit_numbers'>{fit}</table>{rule}")


def plot_global_profiles(gf, names, **kw):
    """Global fit: one panel per profiled global, the objective against the value (the other globals
    re-optimised), the optimum, the interval shaded (hatched beyond an open end)."""
    prof = gf["profiles"]
    n = len(names)
    fig, axs = plt.subplots(1, n, figsize=(4.4 * n + 0.6, 4.4), squeeze=False, **kw)
    axs = axs[0]
    iv = gf.get("interval") or {}
    z = float(iv.get("z", 2.0))
    # The rule's threshold: (z/2)·SE for the sandwich rule, z·SE for the former one.
    k_se = z / 2 if "sandwich" in str(iv.get("method", "")) else z
    best_obj = gf.get("objective_value")
    # The profiles are relative to the objective's own minimum (before the noise-bias correction).
    min_obj = gf.get("objective_value_uncorrected") if gf.get("objective_value_uncorrected") is not None else best_obj
    for a, k in zip(axs, names):
        p = prof[k]
        v, o = floats(p["value"]), floats(p["objective"])
        se = floats(p.get("delta_se")) if len(p.get("delta_se") or []) == len(v) else np.zeros_like(v)
        lo, hi = float(p["interval"][0]), float(p["interval"][1])
        lo_open, hi_open = (bool(x) for x in p["interval_open"])
        short, label = global_label(k, gf)
        xs = np.r_[v[np.isfinite(v)], lo, hi, float(p["best"])]
        span = float(xs.max() - xs.min()) or max(abs(float(xs.max())), 1.0) * 1e-3
        # an open end gets room for its hatched band (the interval continues beyond the profile)
        x0 = float(xs.min()) - (0.2 if lo_open else 0.06) * span
        x1 = float(xs.max()) + (0.2 if hi_open else 0.06) * span
        a.axvspan(lo, hi, color="tab:green", alpha=0.18, lw=0, label=f"interval {lo:.5g} – {hi:.5g}")
        res = p.get("resolution")
        if res is not None and res > 0:  # the systematic resolution, beyond the interval on both sides
            a.axvspan(lo - res, lo, color="tab:orange", alpha=0.18, lw=0, label=f"± resolution {res:.2g}")
            a.axvspan(hi, hi + res, color="tab:orange", alpha=0.18, lw=0)
        for side, bound, edge, opn in (("low", lo, x0, lo_open), ("high", hi, x1, hi_open)):
            if opn:  # the profile ended inside the interval: the true interval is wider on this side
                a.axvspan(min(bound, edge), max(bound, edge), facecolor="none", edgecolor="tab:green",
                          hatch="///", lw=0, label=f"open at the {side} end (wider)")
                a.annotate("open", xy=(0.5 * (bound + edge), 0.5), xycoords=("data", "axes fraction"), rotation=90,
                           ha="center", va="center", fontsize=8, color="tab:green",
                           weight="bold", bbox=dict(fc="w", ec="none", alpha=0.8, pad=1))
            else:
                a.axvline(bound, color="tab:green", lw=1.2)
        ok = np.isfinite(v) & np.isfinite(o)
        a.errorbar(v[ok], o[ok], yerr=[k_se * np.nan_to_num(se[ok]), np.zeros(int(ok.sum()))], fmt="o-", ms=4,
                   color="tab:blue", ecolor="0.45", capsize=2, lw=1.2,
                   label=f"profile (others re-optimised), − {k_se:.3g}·SE paired")
        if min_obj is not None:
            a.axhline(float(min_obj), color="r", lw=0.7, ls=":")
        if best_obj is not None:
            a.plot(float(p["best"]), float(best_obj), "r*", ms=14,
                   label=f"answer {float(p['best']):.5g}" + (" (noise bias corrected)" if p.get("noise_bias_corrected")
                                                             else ""))
        a.set_xlim(x0, x1)
        ident = bool(p["identifiable"])
        a.set_title(f"{short}: {'identifiable' if ident else 'NOT identifiable'}", fontsize=10,
                    color="k" if ident else "r", weight="normal" if ident else "bold")
        a.set_xlabel(label)
        a.set_ylabel(objective_label(gf))
        a.legend(fontsize=7)
    fig.tight_layout()
    return fig, axs


def cell_edges(c):
    """Cell edges around grid centres (midpoints; ±0.5 for a single value)."""
    c = np.asarray(c, dtype=np.float64)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.r_[c[0] - (mid[0] - c[0]), mid, c[-1] + (c[-1] - mid[-1])]


def coarse_grid(gf):
    """The coarse grid (D0 values, α values, objective [i_d0, i_α] with NaN) or None when absent or malformed."""
    c = gf.get("coarse") or {}
    d0, al, obj = floats(c.get("d0_nm")), floats(c.get("roughness")), floats(c.get("objective"))
    if d0.size == 0 or al.size == 0 or obj.size != d0.size * al.size:
        return None
    return d0, al, obj.reshape(d0.size, al.size)  # layout objective[i_d0 * n_roughness + i_roughness]


def plot_global_coarse(gf, grid, **kw):
    """Global fit: the coarse grid's objective over (D0, α) (gain profiled out), the best cell and the fit."""
    d0, al, obj = grid
    fig, ax = plt.subplots(figsize=(6.2, 4.4), **kw)
    cmap = colormap_with_bad("viridis", "0.8")  # not evaluated: grey
    im = ax.pcolormesh(cell_edges(d0), cell_edges(al), np.ma.masked_invalid(obj.T), cmap=cmap, shading="flat")
    kind = "trimmed mean" if gf.get("objective") == "trimmed" else "mean"
    fig.colorbar(im, ax=ax, label=f"coarse objective: {kind} ΔE00")
    if np.isfinite(obj).any():
        i, k = np.unravel_index(int(np.nanargmin(obj)), obj.shape)
        ax.plot(d0[i], al[k], "o", ms=11, mfc="none", mec="w", mew=2,
                label=f"best cell: D0 {d0[i]:g} nm, α {al[k]:g} ({obj[i, k]:.3f})")
    if gf.get("d0_nm") is not None and gf.get("roughness") is not None:
        ax.plot(float(gf["d0_nm"]), float(gf["roughness"]), "r*", ms=15,
                label=f"joint fit: D0 {float(gf['d0_nm']):.5g} nm, α {float(gf['roughness']):.4g}")
    ax.set_xlabel("macro film thickness D0 (nm)")
    ax.set_ylabel("roughness α (dimensionless)")
    ax.set_title(f"coarse grid {d0.size} D0 × {al.size} α on the coarse sample, g profiled out\n"
                 f"({objective_label(gf).replace('fit sample', 'coarse sample')}; grey: not evaluated)", fontsize=8)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig, ax


def frame_check_cells(summ):
    """{data-key: value} of the frame-checks table, from summary.json alone (scripts/report_check.py recomputes it)."""
    m = summ.get("model_check") or {}
    fc = summ.get("field_check") or {}
    ff = summ.get("field_fit") or {}
    flags = summ.get("frame_flags") or {}
    fl = summ.get("facet_length") or {}
    cells = {"facet_length_assumed_nm": fl.get("assumed_nm"), "model_check.ran": m.get("ran"),
             "model_check.outlier_pixels": m.get("outlier_pixels"), "model_check.residual_ratio": m.get("residual_ratio"),
             "model_check.residual_ratio_limit": m.get("residual_ratio_limit"),
             "field_check.ran": fc.get("ran"), "field_fit.fitted": ff.get("fitted")}
    cells["model_check.grown_outlier_pixels"] = m.get("grown_outlier_pixels")
    for k in FRAME_FLAGS:
        cells[f"flag.{k}"] = flags.get(k)
    if fl.get("fitted"):
        fit = fl.get("fit") or {}
        cells.update({"facet_length.used_nm": fl.get("used_nm"), "facet_length.fit.lo_nm": fit.get("lo_nm"),
                      "facet_length.fit.hi_nm": fit.get("hi_nm"), "facet_length.fit.identifiable": fit.get("identifiable")})
    elif fl.get("used_nm") is not None and fl.get("used_nm") != fl.get("assumed_nm"):
        cells["facet_length.used_nm"] = fl.get("used_nm")  # given (--facet-length) or from the height map
    if fl.get("from_height_map"):
        cells["facet_length.from_height_map.ratio"] = fl["from_height_map"].get("ratio")
    st = summ.get("specimen_tilt")
    if st:
        cells.update({"specimen_tilt.tilt_deg": st.get("tilt_deg"),
                      "specimen_tilt.tilt_quantisation_sd_deg": st.get("tilt_quantisation_sd_deg"),
                      "specimen_tilt.d0_shift_bound_nm": st.get("d0_shift_bound_nm")})
    if fc.get("ran"):
        for g in ("d0", "gain"):
            t = fc.get(g) or {}
            cells[f"field_check.{g}.p_value"] = t.get("p_value")
            cells[f"field_check.{g}.slope_x"] = (t.get("plane") or {}).get("slope_x")
            cells[f"field_check.{g}.slope_y"] = (t.get("plane") or {}).get("slope_y")
    if ff.get("fitted"):
        cells["field_fit.d0.model"] = (ff.get("d0") or {}).get("model")
        cells["field_fit.gain.model"] = (ff.get("gain") or {}).get("model")
        cells["field_fit.roughness"] = ff.get("roughness")
        cells["field_fit.roughness_standard_error"] = ff.get("roughness_standard_error")
    return cells


# The frame flags the table shows (summary.json frame_flags; `outliers` is a count, shown as outlier pixels).
FRAME_FLAGS = ("model_mismatch", "d0_not_constant", "d0_field_not_identifiable", "illumination_not_uniform",
               "illumination_field_not_identifiable", "white_balance_moves_globals", "specimen_tilt_may_bias_d0",
               "facet_length_not_identifiable")

FRAME_CHECK_LABELS = {
    "facet_length_assumed_nm": "facet length L assumed by the table (nm; α and the θm scale hold for it)",
    "model_check.ran": "model check ran (paper mode with a noise estimate)",
    "model_check.outlier_pixels": "outlier pixels (mask 7: beyond k × their predicted residual)",
    "model_check.residual_ratio": "residual RMS / predicted RMS (1 on an in-model frame)",
    "model_check.residual_ratio_limit": "… above which the frame is flagged",
    "field_check.ran": "field check ran (tiles of D0 and gain)",
    "field_fit.fitted": "a D0 or gain field fitted",
    "flag.model_mismatch": "flag model_mismatch", "flag.d0_not_constant": "flag d0_not_constant",
    "flag.d0_field_not_identifiable": "flag d0_field_not_identifiable",
    "flag.illumination_not_uniform": "flag illumination_not_uniform",
    "flag.illumination_field_not_identifiable": "flag illumination_field_not_identifiable",
    "flag.white_balance_moves_globals": "flag white_balance_moves_globals",
    "flag.specimen_tilt_may_bias_d0": "flag specimen_tilt_may_bias_d0 (height map: the specimen may be turned)",
    "flag.facet_length_not_identifiable": "flag facet_length_not_identifiable (--fit facet-length)",
    "model_check.grown_outlier_pixels": "… of them grown along mixed pixels (--outlier-grow-k)",
    "facet_length.used_nm": "facet length L the solve used (nm)",
    "facet_length.from_height_map.ratio": "colour's |θm| RMS over the height map's tilt RMS at the table's L "
                                          "(--tilt-scale-from-height: L = the table's L × this)",
    "facet_length.fit.lo_nm": "L interval from (nm)", "facet_length.fit.hi_nm": "… to (nm)",
    "facet_length.fit.identifiable": "L identifiable (else the table's L is kept)",
    "specimen_tilt.tilt_deg": "height map's plane: tilt (deg)",
    "specimen_tilt.tilt_quantisation_sd_deg": "… its SD from the map's height steps (deg)",
    "specimen_tilt.d0_shift_bound_nm": "… the D0 shift a turn that large could make (nm)",
    "field_check.d0.p_value": "D0 constant over the tiles: p-value",
    "field_check.d0.slope_x": "D0 change across the region, x (nm)", "field_check.d0.slope_y": "… y (nm)",
    "field_check.gain.p_value": "gain constant over the tiles: p-value",
    "field_check.gain.slope_x": "gain change across the region, x", "field_check.gain.slope_y": "… y",
    "field_fit.d0.model": "fitted D0 field", "field_fit.gain.model": "fitted gain field (log g)",
    "field_fit.roughness": "α of the tiled fit", "field_fit.roughness_standard_error": "… its standard error",
}


def frame_check_table_html(summ):
    rows = "".join(f"<tr><td>{html.escape(FRAME_CHECK_LABELS[k])}</td>"
                   f"<td data-key='{html.escape(k)}'>{html.escape(global_cell(v))}</td></tr>"
                   for k, v in frame_check_cells(summ).items())
    return f"<table id='frame_checks'>{rows}</table>"
