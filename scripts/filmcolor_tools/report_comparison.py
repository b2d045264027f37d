"""The Model comparison section of ``scripts/report --compare OTHER_DIR``.

Two ``invert`` runs on the same image and region, each under its table's
hypothesis (:mod:`hypotheses`): per run the mean and median ΔE00 over the
answered pixels (mask 0 or 6) recomputed from its ``result.h5``, the truth
numbers from its ``summary.json``, and the verdict — the run with the lower
mean ΔE00 is favoured, with the margin, and a caution when a run lacks
``--refine`` (its answers sit on the table grid).
"""

import html

import numpy as np

from .hypotheses import facet_length_nm, hypothesis_name
from .plots import plt


def run_summary(run, label):
    """One row of the model-comparison table for an :class:`io.InvertOutput` (numbers recomputed
    from result.h5 where possible; ``_de``: the answered pixels' ΔE00, for the plot)."""
    res, attrs, summ = run.result, run.attrs, run.summary
    m = np.isin(res["mask"], (0, 6))
    de = res["delta_e00"].astype(np.float64)
    ok = m & np.isfinite(de)
    L = facet_length_nm(attrs, run.folder)
    tr = summ.get("truth") or {}
    gr = summ.get("grains")
    return {"dir": str(run.folder.resolve()), "label": label, "mode": str(attrs.get("mode", summ.get("mode"))),
            "facet_length_nm": L, "hypothesis": hypothesis_name(L),
            "valid_pixels": int(ok.sum()),
            "mean_delta_e00": float(de[ok].mean()) if ok.any() else None,
            "median_delta_e00": float(np.median(de[ok])) if ok.any() else None,
            "noise_floor_de00": tr.get("noise_floor_de00"), "theta_rms_deg": tr.get("theta_rms_deg"),
            "abs_theta_rms_deg": tr.get("abs_theta_rms_deg"), "d_rms_nm": tr.get("d_rms_nm"),
            "grains": (int(len(res["grain_thickness_nm"])) if "grain_thickness_nm" in res
                       else (gr.get("count") if gr else None)),
            "refine": "refine" in summ, "d0_refine": "d0_refinement" in summ,
            "table": attrs.get("table"), "_de": de[ok]}


def compare_verdict(runs):
    """(favoured hypothesis or None, favoured index or None, margin, verdict sentence, caution or None)."""
    a, b = runs
    if a["mean_delta_e00"] is None or b["mean_delta_e00"] is None:
        return None, None, None, "No verdict: a run has no valid pixels.", None
    margin = abs(a["mean_delta_e00"] - b["mean_delta_e00"])
    i = 0 if a["mean_delta_e00"] < b["mean_delta_e00"] else 1
    win, lose = runs[i], runs[1 - i]
    if margin == 0.0:
        fav, idx = None, None
        text = (f"No verdict: both runs reach the same mean ΔE00 {a['mean_delta_e00']:.4f}.")
    elif win["hypothesis"] == lose["hypothesis"]:
        fav, idx = win["hypothesis"], i
        text = (f"Both runs assume the same hypothesis ({win['hypothesis']}); no model comparison: "
                f"{win['label']} has the lower mean ΔE00 ({win['mean_delta_e00']:.4f} against "
                f"{lose['mean_delta_e00']:.4f}, margin {margin:.4f} ΔE00).")
    else:
        fav, idx = win["hypothesis"], i
        text = (f"The data favour the {win['hypothesis']} hypothesis: mean ΔE00 {win['mean_delta_e00']:.4f} "
                f"({win['mode']} mode, {win['label']}) against {lose['mean_delta_e00']:.4f} for "
                f"{lose['hypothesis']} ({lose['mode']} mode, {lose['label']}), a margin of {margin:.4f} ΔE00.")
    unref = [r["label"] for r in runs if not r["refine"]]
    caution = None
    if unref:
        caution = (f"Caution: {' and '.join(unref)} {'was' if len(unref) == 1 else 'were'} made without --refine; "
                   f"the answers then sit on the table's grid, whose quantisation can outweigh the "
                   f"difference between the models.")
    return fav, idx, margin, text, caution


def compare_table_html(runs, verdict, caution):
    """The section's HTML: one row per run, then the verdict (bold) and the caution (italic)."""
    def cell(v, fmt):
        if isinstance(v, bool):
            return "yes" if v else "no"
        return "—" if v is None else (fmt.format(v) if isinstance(v, (int, float)) else str(v))
    cols = [("run", "label", "{}"), ("hypothesis", "hypothesis", "{}"), ("mode", "mode", "{}"),
            ("table L (nm)", "facet_length_nm", "{:g}"), ("--refine", "refine", "{}"),
            ("mean ΔE00", "mean_delta_e00", "{:.4f}"), ("median ΔE00", "median_delta_e00", "{:.4f}"),
            ("noise floor ΔE00", "noise_floor_de00", "{:.4f}"), ("θm RMS (°)", "theta_rms_deg", "{:.4f}"),
            ("|θm| RMS (°)", "abs_theta_rms_deg", "{:.4f}"), ("D RMS (nm)", "d_rms_nm", "{:.4f}"),
            ("grains", "grains", "{:d}")]
    head = "".join(f"<td><b>{html.escape(c[0])}</b></td>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(cell(r[k], f))}</td>" for _, k, f in cols) + "</tr>"
                   for r in runs)
    out = f"<table><tr>{head}</tr>{body}</table><p><b>{html.escape(verdict)}</b></p>"
    if caution:
        out += f"<p><i>{html.escape(caution)}</i></p>"
    return out


def plot_compare(runs, **kw):
    """Model comparison: mean and median ΔE00 per run with the noise floor; the ΔE00 distributions."""
    fig, axs = plt.subplots(1, 2, figsize=(12, 4.6), **kw)
    x = np.arange(len(runs))
    cols = ["tab:blue", "tab:orange"]
    means = [r["mean_delta_e00"] for r in runs]
    meds = [r["median_delta_e00"] for r in runs]
    axs[0].bar(x - 0.2, means, 0.4, color=cols[:len(runs)], label="mean ΔE00")
    axs[0].bar(x + 0.2, meds, 0.4, color=cols[:len(runs)], alpha=0.45, hatch="//", label="median ΔE00")
    for i, r in enumerate(runs):
        axs[0].text(i - 0.2, means[i], f"{means[i]:.3f}", ha="center", va="bottom", fontsize=8)
        if r.get("noise_floor_de00") is not None:
            axs[0].hlines(r["noise_floor_de00"], i - 0.45, i + 0.45, colors="k", linestyles=":",
                          label="noise floor (truth)" if i == 0 else None)
    axs[0].set_xticks(x)
    axs[0].set_xticklabels([f"{r['label']}\n{r['hypothesis']}\n{r['mode']} mode" for r in runs], fontsize=8)
    axs[0].set_ylabel("ΔE00")
    axs[0].legend(fontsize=8)
    axs[0].set_title("residual colour difference per run", fontsize=9)
    top = max(1e-6, max(float(np.percentile(r["_de"], 99)) for r in runs if r["_de"].size)) if any(
        r["_de"].size for r in runs) else 1.0
    for i, r in enumerate(runs):
        if r["_de"].size:
            axs[1].hist(r["_de"], bins=np.linspace(0, top, 80), histtype="step", lw=1.5, color=cols[i % 2],
                        label=f"{r['hypothesis']} ({r['label']})")
    axs[1].set_xlabel("per-pixel ΔE00 (valid pixels, up to the 99th percentile)")
    axs[1].set_ylabel("pixels per bin")
    axs[1].legend(fontsize=8)
    axs[1].set_title("ΔE00 distributions", fontsize=9)
    fig.tight_layout()
    return fig, axs
