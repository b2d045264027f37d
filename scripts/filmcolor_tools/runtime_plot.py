"""The figure of the error-against-run-time study: θm error against run time, and free mode's D and residual.

See :func:`plot_error_vs_runtime`; one marker and colour per family
(:data:`FAMILY_STYLE`).
"""

from .plots import plt
from .runtime_answers import on_pareto_candidates, pareto_front, run_time_s, theta_noise_floor
from .runtime_design import (FILM_INDEX_SCALE, FREE_COARSE_THETA_STEP_DEG, FREE_TABLE_FAMILIES, OFF_PARETO_FAMILIES,
                             TABLE_FAMILIES, as_float)


# Marker and colour per family; the label's "{range}" is filled from the rows.
FAMILY_STYLE = {
    "theta_step": dict(marker="o", color="C0", label="θm step {range} ° (paper mode)"),
    "d0_step": dict(marker="s", color="C1", label="D0 step {range} nm (paper mode)"),
    "alpha_step": dict(marker="^", color="C2", label="α step {range} (paper mode)"),
    "knn": dict(marker="D", color="C3", label="kd-tree (--search kdtree) k = {range} (free mode, gain fixed)"),
    "colour_cache": dict(marker="v", color="C4", label="colour cache on / off (free mode, default search)"),
    "search": dict(marker="P", color="C5", label="kd-tree k = 32 and certified vs exhaustive (free mode, ROI only)",
                   fillstyle="none"),
    "combined": dict(marker="*", color="k", label="coarsest steps combined (paper mode)", markersize=12),
    "theta_step_truth": dict(marker="o", color="C7", label="θm step {range} ° (D0 / α / gain = truth)",
                             fillstyle="none"),
    "theta_step_refined": dict(marker="h", color="C8", label="θm step {range} ° (paper mode + --d0-refine)"),
    "theta_step_continuous": dict(marker="X", color="C9",
                                  label="θm step {range} ° (+ --d0-refine --refine: continuous θm)"),
    "ambiguity": dict(marker="d", color="tab:olive", label="ambiguity search on / off (paper mode, base table)"),
    "film_index": dict(marker="p", color="tab:brown", fillstyle="none",
                       label="film index ×{scale:g} scene: plain / --d0-refine / --fit film-index (base table)"),
    "free_coarse": dict(marker="<", color="tab:pink",
                        label="free mode, D0 step {range} nm, θm step {theta:g}° (gain fixed)"),
    "free_coarse_refined": dict(marker=">", color="navy",
                                label="the same + --refine (D0 and θm continuous)"),
}
# Families drawn on the free-mode panels (D RMS and mean residual against run time).
FREE_PANEL_FAMILIES = ("knn", "colour_cache", "free_coarse", "free_coarse_refined")


def family_label(fam, rows):
    """Legend text of a family with its setting range (coarse → fine)."""
    label = FAMILY_STYLE[fam]["label"].replace("{scale:g}", f"{FILM_INDEX_SCALE:g}").replace(
        "{theta:g}", f"{FREE_COARSE_THETA_STEP_DEG:g}")
    if "{range}" in label:
        vals = [float(r["setting"]) for r in rows if r["family"] == fam]
        if fam in TABLE_FAMILIES + ("theta_step_truth", "theta_step_refined", "theta_step_continuous") \
                + FREE_TABLE_FAMILIES:
            lo, hi = max(vals), min(vals)
        else:
            lo, hi = min(vals), max(vals)
        label = label.replace("{range}", f"{lo:g} → {hi:g}" if lo != hi else f"{lo:g}")
    return label



def draw_family(axis, rows, fam, column, label=True, annotate=True):
    """One family's rows as a line of markers: x = run time (s), y = ``column``; settings as point labels."""
    fr = [r for r in rows if r["family"] == fam and as_float(r[column]) is not None]
    if fam in TABLE_FAMILIES + ("theta_step_truth",):
        fr.sort(key=lambda r: -float(r["setting"]))  # coarse → fine
    pts = [(run_time_s(r), as_float(r[column])) for r in fr]
    style = dict(FAMILY_STYLE[fam])
    style["label"] = family_label(fam, rows) if label else None
    dotted = fam in OFF_PARETO_FAMILIES
    axis.plot([p[0] for p in pts], [p[1] for p in pts], linestyle=":" if dotted else "-", linewidth=1,
              alpha=0.85, **style)
    if annotate:
        for r, p in zip(fr, pts):
            text = r["setting"].split(" roi")[0] if fam != "combined" else ""
            text = {"--d0-refine": "d0-refine", "--fit film-index": "fit"}.get(text, text)
            axis.annotate(text, p, textcoords="offset points", xytext=(4, 3), fontsize=7, color=style["color"])


def draw_theta_panel(ax, rows, target_theta_deg):
    """θm RMS against run time: every family, the Pareto front, the noise floor and the target."""
    for fam in (f for f in FAMILY_STYLE if any(r["family"] == f for r in rows)):
        draw_family(ax, rows, fam, "theta_rms_deg")
    cand = [r for r in rows if on_pareto_candidates(r)]
    pts = [(run_time_s(r), as_float(r["theta_rms_deg"])) for r in cand]
    front = [pts[i] for i in pareto_front(pts)]
    if front:
        fx = [p[0] for p in front] + [max(p[0] for p in pts) * 1.3]
        fy = [p[1] for p in front] + [front[-1][1]]
        ax.step(fx, fy, where="post", color="0.3", linewidth=3, alpha=0.3, label="Pareto front (full-frame rows)")
    floor, step = theta_noise_floor(rows)
    if floor is not None:
        ax.axhline(floor, color="0.35", linestyle="--", linewidth=1,
                   label=f"noise floor {floor:.3g}° (θm step {step:g}°, D0 / α / gain = truth)")
    if target_theta_deg is not None:
        ax.axhline(target_theta_deg, color="tab:red", linestyle=":", linewidth=1,
                   label=f"target θm RMS {target_theta_deg:g}°")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.margins(x=0.12)  # room for the point labels at the right edge
    ax.set_xlabel("Run time: lutgen table + invert (s)")
    ax.set_ylabel("θm RMS error against the truth (°)")
    ax.grid(True, which="both", alpha=0.25)


def draw_free_panels(ax_d, ax_e, rows, free_families):
    """Free mode: D RMS (top) and the mean residual ΔE00 (bottom) against run time."""
    for fam in free_families:
        draw_family(ax_d, rows, fam, "d_rms_nm", annotate=fam in FREE_TABLE_FAMILIES)
        draw_family(ax_e, rows, fam, "mean_residual_de00", label=False, annotate=fam in FREE_TABLE_FAMILIES)
    for axis in (ax_d, ax_e):
        axis.set_xscale("log")
        axis.grid(True, which="both", alpha=0.25)
        axis.margins(x=0.1, y=0.12)
    ax_d.tick_params(labelbottom=False)
    ax_d.set_ylabel("D RMS error (nm)")
    ax_e.set_ylabel("mean residual ΔE00")
    ax_e.set_xlabel("Run time: lutgen table + invert (s)")
    ax_d.set_title("Free mode (gain = truth): D and the residual", fontsize=9)
    ax_d.legend(fontsize=7, loc="upper right")


def plot_error_vs_runtime(rows, title=None, target_theta_deg=None, **kwargs):
    """Plot θm RMS error against run time, one line per family, with the Pareto front,
    and beside it free mode's D RMS and mean residual against run time.

    Parameters
    ----------
    rows : list of dict
        CSV rows (strings or numbers) with the ``COLUMNS`` keys.
    title : str, optional
        Figure title.
    target_theta_deg : float, optional
        Draw the target θm RMS (°) as a dotted line.
    **kwargs
        Passed on to :func:`matplotlib.pyplot.figure` (``figsize``, ``dpi``, ...).

    Returns
    -------
    (matplotlib.figure.Figure, matplotlib.axes.Axes)
        The figure and its θm panel.

    Notes
    -----
    Left panel: x = ``invert_s + lutgen_s`` in seconds, y = ``theta_rms_deg``
    in degrees, both logarithmic. The Pareto front is taken over the
    full-frame realistic rows of the first scene (see
    :func:`on_pareto_candidates`); families ``search`` (an ROI only),
    ``theta_step_truth`` (globals from the truth) and ``film_index`` (the
    second scene) are drawn hollow and dotted. The noise floor (dashed) is the
    finest ``theta_step_truth`` row when it is noise-limited
    (:func:`theta_noise_floor`). Right panels (when free-mode rows exist): the
    same x against ``d_rms_nm`` and ``mean_residual_de00`` for the free-mode
    families ``FREE_PANEL_FAMILIES`` (θm is not identifiable in free mode; D is).
    """
    kwargs.setdefault("figsize", (16, 8.5))
    kwargs.setdefault("dpi", 100)
    fig = plt.figure(**kwargs)
    free_families = [f for f in FREE_PANEL_FAMILIES if any(r["family"] == f for r in rows)]
    if not free_families:
        ax = fig.add_subplot(1, 1, 1)
        draw_theta_panel(ax, rows, target_theta_deg)
        ax.set_title(title or "Error against run time", fontsize=10)
        ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
        fig.tight_layout()
        return fig, ax
    gs = fig.add_gridspec(2, 2, width_ratios=(1.55, 1), hspace=0.08, wspace=0.22)
    ax = fig.add_subplot(gs[:, 0])
    ax_d = fig.add_subplot(gs[0, 1])
    ax_e = fig.add_subplot(gs[1, 1], sharex=ax_d)
    draw_theta_panel(ax, rows, target_theta_deg)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, borderaxespad=0)
    draw_free_panels(ax_d, ax_e, rows, free_families)
    fig.suptitle(title or "Error against run time", fontsize=10)
    fig.subplots_adjust(left=0.05, right=0.985, top=0.91, bottom=0.3)
    return fig, ax
