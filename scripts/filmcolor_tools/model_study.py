"""The model-comparison study (``scripts/model_comparison``): which hypothesis do the data favour?

:func:`run_study` renders one frame under each hypothesis (``lutgen scene
--model vgroove`` / ``grain``, same seed), tabulates each hypothesis
(:data:`TABLES`), inverts every frame under both (paper mode on the V-groove
table, grain mode on the L = 0 table), lets ``scripts/report --compare`` give
each frame's verdict and returns one CSV row per scene × hypothesis
(:data:`hypotheses.MODEL_COMPARISON_COLUMNS`). :func:`plot_study` draws the
residuals and the recovery errors. A failing tool or report raises
RuntimeError with one line.
"""

import math

from .hypotheses import EXPECTED, GRAIN, VGROOVE
from .io import read_json
from .plots import matplotlib, plt, save_figure
from .runners import report_command, run_side_by_side, run_tool

SCENE_MODELS = ("vgroove", "grain")
SCENE_ROUGHNESS = 30.0  # lutgen scene --roughness: the scenes' α
# lutgen table axes per hypothesis (L = 200 nm, the default, and L = 0). The grain table needs
# the wide D0 axis: a V-groove frame's D spans 88–149 nm, and under L = 0 each is a D0.
TABLES = {
    "vgroove": ["--d0", "100:136:0.5", "--theta=-10.5:10.5:0.25", "--roughness", "0:60:10"],
    "grain": ["--d0", "80:160:0.5", "--theta=-10.5:10.5:0.25", "--roughness", "0:60:10", "--facet-length", "0"],
}


def paper_run(m):
    """The run folder of scene ``m`` inverted under the V-groove hypothesis (paper mode)."""
    return f"{m}_scene_vgroove_fit"


def grain_run(m):
    """The run folder of scene ``m`` inverted under the grain hypothesis (grain mode)."""
    return f"{m}_scene_grain_fit"


def grain_alpha(grain_roughness, paper_alpha):
    """The α given to grain mode: None (``fit``: grain mode fits it), the scene's, the paper fit's, or a number."""
    if grain_roughness == "fit":
        return None
    if grain_roughness == "scene":
        return SCENE_ROUGHNESS
    if grain_roughness == "paper":
        return paper_alpha
    return float(grain_roughness)


def make_scenes_and_tables(options, work, threads):
    """``scene_vgroove``, ``scene_grain`` and the two tables in ``work``."""
    for m in SCENE_MODELS:
        (work / f"scene_{m}").mkdir()
        run_tool([options.lutgen, "scene", "--out", f"scene_{m}", "--width", options.size, "--height", options.size,
                  "--seed", options.seed, "--model", m, "--roughness", f"{SCENE_ROUGHNESS:g}", "--quiet", *threads],
                 f"lutgen scene --model {m}", cwd=work)
        print(f"scene {m}: {options.size} x {options.size}, seed {options.seed}", flush=True)
    for h, spec in TABLES.items():
        s = run_tool([options.lutgen, "table", "--out", f"table_{h}.h5", *spec, "--quiet", *threads],
                     f"lutgen table ({h})", cwd=work).seconds
        print(f"table {h}: {' '.join(spec)} ({s:.1f} s)", flush=True)


def invert_scene(options, work, threads, m):
    """Scene ``m`` under both hypotheses; returns ({run: seconds}, {run: α used})."""
    base = ["--image", f"scene_{m}/image.png", "--truth", f"scene_{m}/truth.h5", "--quiet", *threads]
    o, g = paper_run(m), grain_run(m)
    (work / o).mkdir()
    secs = {o: run_tool([options.invert, *base, "--table", "table_vgroove.h5", "--out", o, "--refine"],
                        f"invert (paper mode, {m} scene)", cwd=work).seconds}
    paper_alpha = float(read_json(work / o / "summary.json")["roughness"])
    alpha = grain_alpha(options.grain_roughness, paper_alpha)
    (work / g).mkdir()
    given = [] if alpha is None else ["--roughness", f"{alpha:g}"]
    secs[g] = run_tool([options.invert, *base, "--table", "table_grain.h5", "--out", g, "--mode", "grain",
                        "--refine", *given], f"invert (grain mode, {m} scene)", cwd=work).seconds
    if alpha is None:
        alpha = float(read_json(work / g / "summary.json")["roughness"])
    print(f"{m} scene: paper mode {secs[o]:.1f} s (α fitted {paper_alpha:g}), grain mode {secs[g]:.1f} s "
          f"(α {'fitted' if options.grain_roughness == 'fit' else 'given'} {alpha:g})", flush=True)
    return secs, {o: paper_alpha, g: alpha}


def compare_reports(options, work):
    """One report per scene, on its V-groove run compared with its grain run, side by side."""
    jobs = [(f"scripts/report ({m} scene)",
             report_command(options.report, paper_run(m), options.lutgen, "--compare", grain_run(m)))
            for m in SCENE_MODELS]
    errors = [str(e) for _, e in run_side_by_side(jobs, width=len(jobs), cwd=work) if e is not None]
    if errors:
        raise RuntimeError("; ".join(errors))


def study_rows(work, secs, rough):
    """The CSV rows (scene × hypothesis) and each scene's verdict block from its report."""
    rows, verdicts = [], {}
    for m in SCENE_MODELS:
        mc = read_json(work / paper_run(m) / "summary.json")["report"]["model_comparison"]
        verdicts[m] = mc
        for r, key in zip(mc["runs"], (paper_run(m), grain_run(m))):
            amb = read_json(work / key / "summary.json").get("ambiguity") or {}
            rows.append({"scene_model": m, "hypothesis": r["hypothesis"], "mode": r["mode"],
                         "facet_length_nm": r["facet_length_nm"], "roughness": rough[key],
                         "mean_de00": r["mean_delta_e00"], "median_de00": r["median_delta_e00"],
                         "noise_floor_de00": r["noise_floor_de00"], "theta_rms_deg": r["theta_rms_deg"],
                         "abs_theta_rms_deg": r["abs_theta_rms_deg"], "d_rms_nm": r["d_rms_nm"],
                         "grains": r["grains"], "ambiguous_fraction": amb.get("ambiguous_fraction"),
                         "seconds": round(secs[key], 3), "favoured": mc["favoured"],
                         "margin_de00": mc["margin_de00"]})
        print(f"{m} scene: {mc['verdict']}" + (f" {mc['caution']}" if mc.get("caution") else ""), flush=True)
    return rows, verdicts


def run_study(options, work):
    """Scenes, tables, inversions, reports in the folder ``work``. Returns (rows, verdicts by scene model)."""
    threads = ["--threads", str(options.threads)]
    make_scenes_and_tables(options, work, threads)
    secs, rough = {}, {}
    for m in SCENE_MODELS:
        s, a = invert_scene(options, work, threads, m)
        secs.update(s)
        rough.update(a)
    compare_reports(options, work)
    return study_rows(work, secs, rough)


def csv_cell(column, v):
    """A CSV cell: '' for None / NaN, 6 significant digits for a float, else the text."""
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    return str(v)


def plot_residuals(ax, rows):
    """Mean ΔE00 per scene × hypothesis (bars; the median a dot), the noise floor, the favoured run starred."""
    cols = {VGROOVE: "tab:blue", GRAIN: "tab:orange"}
    for i, m in enumerate(SCENE_MODELS):
        sub = {r["hypothesis"]: r for r in rows if r["scene_model"] == m}
        for j, h in enumerate((VGROOVE, GRAIN)):
            r = sub.get(h)
            if r is None:
                continue
            x = i + (j - 0.5) * 0.38
            ax.bar(x, r["mean_de00"], 0.36, color=cols[h], label=h if i == 0 else None)
            ax.plot(x, r["median_de00"], "ko", ms=4, label="median" if i == 0 and j == 0 else None)
            star = " ★" if r["favoured"] == h else ""
            ax.text(x, r["mean_de00"], f"{r['mean_de00']:.3f}{star}", ha="center", va="bottom", fontsize=9)
        nf = [r["noise_floor_de00"] for r in sub.values() if r["noise_floor_de00"] is not None]
        if nf:
            ax.hlines(nf[0], i - 0.45, i + 0.45, colors="k", linestyles="--",
                      label="noise floor (truth)" if i == 0 else None)
    ax.set_xticks(range(len(SCENE_MODELS)))
    ax.set_xticklabels([f"{m} scene\n(truth: {EXPECTED[m]})" for m in SCENE_MODELS])
    ax.set_ylabel("mean ΔE00 over the answered pixels")
    ax.set_title("residual per scene × hypothesis (★ favoured)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_ylim(0, 1.18 * max(r["mean_de00"] for r in rows))


def plot_recovery_errors(ax, rows):
    """θm RMS, |θm| RMS (°) and D RMS (nm) per row, log scale."""
    metrics = [("theta_rms_deg", "θm RMS (°)", "tab:green"), ("abs_theta_rms_deg", "|θm| RMS (°)", "tab:olive"),
               ("d_rms_nm", "D RMS (nm)", "tab:purple")]
    labels = []
    for k, r in enumerate(rows):
        labels.append(f"{r['scene_model']} scene\n{r['hypothesis']}")
        for j, (key, name, col) in enumerate(metrics):
            v = r[key]
            if v is None or not v > 0:
                continue
            x = k + (j - 1) * 0.26
            ax.bar(x, v, 0.24, color=col, label=name if k == 0 else None)
            ax.text(x, v, f"{v:.2g}", ha="center", va="bottom", fontsize=7)
    ax.set_yscale("log")
    vals = [r[k] for r in rows for k, _, _ in metrics if r[k] is not None and r[k] > 0]
    if vals:
        ax.set_ylim(10 ** math.floor(math.log10(min(vals))), 10 ** math.ceil(math.log10(2 * max(vals))))
    ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    ax.set_xticks(range(len(rows)))
    ax.set_xticklabels(labels, fontsize=8)
    ax.set_ylabel("recovery error against the truth")
    ax.set_title("recovery errors (±θm are indistinguishable at L = 0: compare |θm|)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")


def plot_study(rows, title, **kwargs):
    """The study's figure: residuals (left) and recovery errors (right). Returns ``(fig, axs)``."""
    fig, axs = plt.subplots(1, 2, figsize=(13, 5.0), **kwargs)
    plot_residuals(axs[0], rows)
    plot_recovery_errors(axs[1], rows)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig, axs


def save_study_plot(rows, title, path):
    """:func:`plot_study` written to ``path`` as PNG at 110 dpi."""
    fig, _ = plot_study(rows, title)
    save_figure(fig, path, format="png", dpi=110)
