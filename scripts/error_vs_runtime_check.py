#!/usr/bin/python3
"""Check a CSV written by ``scripts/error_vs_runtime`` (CI: the ``--quick`` run).

Usage::

    scripts/error_vs_runtime_check.py bench/results/error_vs_runtime_quick.csv

Checks, each failure printed with what was found and what was expected:

1. The header is exactly ``COLUMNS`` (``filmcolor_tools.runtime_design``, which
   ``scripts/error_vs_runtime`` writes; the families, the film-index scale,
   the quick joint-fit scenes and the joint-fit targets below come from there
   too).
2. At least one row per family: theta_step, d0_step, alpha_step, knn,
   search, colour_cache, free_coarse, free_coarse_refined, film_index,
   ambiguity, joint_fit (other families, e.g. ``combined``, are allowed).
3. Numbers parse: every cell but ``family`` / ``setting`` is a finite number
   or, for ``noise_floor_de00``, ``agreement_exhaustive``, ``ambiguity_s``,
   ``ambiguous_fraction``, ``fitted_parameter`` and the joint_fit columns
   (``JOINT_COLUMNS``, required on joint_fit rows by check 8) only, empty; times, sizes
   and errors are ≥ 0 and ``invert_s`` > 0; agreements and ambiguous
   fractions lie in [0, 1]; agreements are present on every ``knn`` row;
   table-family settings (including the free_coarse families) are numbers
   (the step).
4. The θm-step trend, for family ``theta_step`` and, when present,
   ``theta_step_truth`` (the same tables, globals fixed to the truth). Rows
   sorted from the coarsest step to the finest give θm RMS r_1, r_2, ...;
   with r_min their minimum,
   each finer step may exceed the coarser one by at most
   ``QUANTISATION_TOLERANCE`` (2 %) while the coarser is above
   ``NOISE_FLOOR_FACTOR`` (2) × r_min — quantisation dominates and the error
   must fall — and by at most ``NOISE_TOLERANCE`` (10 %) once at or below it,
   where the noise floor dominates and a finer grid only moves the error by
   the noise's sampling. Steps 1° and 0.1° must both be present and
   quantisation must dominate at 1°: r(1°) > r(0.1°).
5. Free-mode refinement (``free_coarse_refined`` against the
   ``free_coarse`` row of the same D0 step, at least one pair): the refined
   mean residual ΔE00 is lower (``--refine`` is never worse than the node,
   and a continuous answer fits the noisy colour closer); the refined D RMS
   is at most the plain one on the coarsest D0 step (quantisation dominates
   there) and at most ``FREE_D_TOLERANCE`` (5 %) above it on the finer steps,
   where the plain D error is already at the noise floor and the refinement
   only redistributes the noise (measured: +1.5 % at D0 step 1 nm, 96 px).
6. Film index: the ``film_index`` row ``--fit film-index`` has a fitted
   scale within ``FILM_INDEX_TOLERANCE`` (1 %) of ``FILM_INDEX_SCALE``
   (0.95, the scene's; as in ``scripts/error_vs_runtime``) and a lower θm
   RMS than the ``plain`` row.
7. Ambiguity: the ``ambiguity`` row ``off`` (``--no-ambiguity``) has no
   ambiguity stage time (``ambiguity_s`` empty) and the row ``on`` has one
   (> 0).
   Search: the ``search`` rows of invert's default (the certified search,
   setting ``certified (default) ...``) and of ``--search kdtree`` (setting
   ``kdtree ...``) are present, and the default agrees with the exhaustive
   search on at least as many ROI pixels as the kd-tree: it starts from the
   same candidates and keeps the best of them or a better node, so wherever
   the kd-tree found the exact node it did too.
8. Joint fit (family ``joint_fit``): the rows of the quick plan's
   scenes ``JOINT_QUICK_SCENES`` (as in ``scripts/error_vs_runtime``;
   the full plan has them too) are present; every ``joint_fit`` row has all
   of ``JOINT_COLUMNS``, flags of 0 or 1, intervals with lo <= fitted <= hi,
   and ``joint_meets_targets`` / ``sweep_meets_targets`` agreeing with the
   targets recomputed from its numbers; and every quick row's joint fit meets
   the targets: |ΔD0| <= 0.5 nm, |Δα| <= max(10 % of α, 2), |Δg| / g <= 1 %,
   θm RMS <= 1.2 × the floor's (the true globals given) + 0.01°. Other
   ``joint_fit`` rows (the full plan's) that miss them are printed, not failed.

Exit status 0 when every check passes, 1 otherwise (with one line per failure).
"""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.io import read_csv  # noqa: E402
from filmcolor_tools.runtime_design import (COLUMNS, FILM_INDEX_SCALE, FREE_TABLE_FAMILIES,  # noqa: E402
                                            JOINT_COLUMNS, JOINT_QUICK_SCENES, REQUIRED_FAMILIES, misses_reported,
                                            target_misses)

JOINT_FLAG_COLUMNS = ("joint_d0_identifiable", "joint_roughness_identifiable", "joint_gain_identifiable",
                      "joint_identifiable", "joint_d0_at_edge", "joint_roughness_at_edge", "joint_gain_at_bound",
                      "joint_model_mismatch", "joint_meets_targets", "sweep_meets_targets", "joint_misses_reported")
# Families whose setting is a table step (a number).
STEP_FAMILIES = ("theta_step", "d0_step", "alpha_step", "theta_step_truth") + FREE_TABLE_FAMILIES
# Families whose θm RMS must fall with the θm step (theta_step_truth: the same
# tables with D0, α and gain fixed to the truth; checked when present).
TREND_FAMILIES = ("theta_step", "theta_step_truth")
OPTIONAL_COLUMNS = ("noise_floor_de00", "agreement_exhaustive", "ambiguity_s", "ambiguous_fraction",
                    "fitted_parameter") + tuple(JOINT_COLUMNS)  # the joint columns: required on joint_fit rows
FRACTION_COLUMNS = ("agreement_exhaustive", "ambiguous_fraction")

QUANTISATION_TOLERANCE = 0.02  # relative rise allowed while r > NOISE_FLOOR_FACTOR * r_min
NOISE_TOLERANCE = 0.10         # relative rise allowed once r <= NOISE_FLOOR_FACTOR * r_min
NOISE_FLOOR_FACTOR = 2.0
FREE_D_TOLERANCE = 0.05        # refined D RMS may exceed the plain one by this on the finer D0 steps
FILM_INDEX_TOLERANCE = 0.01    # relative, against the scene's FILM_INDEX_SCALE


def check_rows(header, rows):
    """Return the list of failure messages (empty = pass)."""
    fails = []
    if header != COLUMNS:
        fails.append(f"header is {header}, expected exactly {COLUMNS}")
        return fails
    for fam in REQUIRED_FAMILIES:
        if not any(r["family"] == fam for r in rows):
            fails.append(f"no row of family '{fam}' (expected at least one per family {list(REQUIRED_FAMILIES)})")
    values = []
    for n, r in enumerate(rows, start=2):
        v = {}
        where = f"line {n} ({r['family']} {r['setting']})"
        for c in COLUMNS[2:]:
            cell = (r.get(c) or "").strip()
            if cell == "":
                if c not in OPTIONAL_COLUMNS:
                    fails.append(f"{where}: {c} is empty, expected a number")
                v[c] = None
                continue
            try:
                x = float(cell)
            except ValueError:
                fails.append(f"{where}: {c} = '{cell}' is not a number")
                v[c] = None
                continue
            if not math.isfinite(x):
                fails.append(f"{where}: {c} = {cell} is not finite")
            elif x < 0:
                fails.append(f"{where}: {c} = {cell} is negative, expected >= 0")
            v[c] = x
        if v.get("invert_s") == 0:
            fails.append(f"{where}: invert_s = 0, expected > 0")
        for c in FRACTION_COLUMNS:
            a = v.get(c)
            if a is not None and not 0 <= a <= 1:
                fails.append(f"{where}: {c} = {a}, expected in [0, 1]")
        a = v.get("agreement_exhaustive")
        if r["family"] == "knn" and a is None:
            fails.append(f"{where}: agreement_exhaustive is empty, expected a fraction on every knn row")
        if r["family"] in STEP_FAMILIES:
            try:
                v["step"] = float(r["setting"])
            except ValueError:
                fails.append(f"{where}: setting '{r['setting']}' is not a step (a number)")
        values.append((r, v))
    for fam in TREND_FAMILIES:
        if fam == "theta_step" or any(r["family"] == fam for r in rows):
            fails += check_theta_trend([(v["step"], v["theta_rms_deg"]) for r, v in values
                                        if r["family"] == fam and "step" in v and v["theta_rms_deg"] is not None],
                                       fam)
    fails += check_free_refinement(values)
    fails += check_film_index(values)
    fails += check_ambiguity(values)
    fails += check_search(values)
    fails += check_joint_fit(values)
    return fails


def joint_target_misses(v, prefix):
    """The issue-10 targets the fit ``prefix`` ("joint" or "sweep") of a parsed joint_fit row misses ([] = met)."""
    truth = (v["true_d0_nm"], v["true_roughness"], v["true_gain"])
    fitted = (v[f"{prefix}_d0_nm"], v[f"{prefix}_roughness"], v[f"{prefix}_gain"])
    theta = v["theta_rms_deg"] if prefix == "joint" else v["sweep_theta_rms_deg"]
    return target_misses(truth, fitted, theta, v["floor_theta_rms_deg"])


def check_joint_fit(values):
    """Failures of the joint-fit check (the quick rows present and meeting the targets, every row consistent)."""
    rows = {r["setting"]: v for r, v in values if r["family"] == "joint_fit"}
    fails = []
    missing = [s for s in JOINT_QUICK_SCENES if s not in rows]
    if missing:
        fails.append(f"joint_fit: no row for {missing} (expected the quick plan's {list(JOINT_QUICK_SCENES)}, "
                     f"found {sorted(rows)})")
    for setting, v in rows.items():
        where = f"joint_fit {setting}"
        empty = [c for c in JOINT_COLUMNS if v.get(c) is None]
        if empty or v.get("theta_rms_deg") is None:
            fails.append(f"{where}: {empty or ['theta_rms_deg']} empty, expected numbers")
            continue
        bad = [c for c in JOINT_FLAG_COLUMNS if v[c] not in (0, 1)]
        if bad:
            fails.append(f"{where}: {', '.join(f'{c} = {v[c]:g}' for c in bad)}, expected 0 or 1")
        for name, lo, best, hi in (("D0", "joint_d0_lo_nm", "joint_d0_nm", "joint_d0_hi_nm"),
                                   ("alpha", "joint_roughness_lo", "joint_roughness", "joint_roughness_hi"),
                                   ("gain", "joint_gain_lo", "joint_gain", "joint_gain_hi")):
            if not v[lo] <= v[best] <= v[hi]:
                fails.append(f"{where}: {name} interval [{v[lo]:g}, {v[hi]:g}] does not hold the fitted {v[best]:g}")
        for prefix in ("joint", "sweep"):
            met = not joint_target_misses(v, prefix)
            if int(met) != v[f"{prefix}_meets_targets"]:
                fails.append(f"{where}: {prefix}_meets_targets = {v[f'{prefix}_meets_targets']:g}, but the targets "
                             f"recomputed from the row are {'met' if met else 'missed'}")
        if int(misses_reported(v)) != v["joint_misses_reported"]:
            fails.append(f"{where}: joint_misses_reported = {v['joint_misses_reported']:g}, but recomputed from the "
                         f"row it is {misses_reported(v)}")
        misses = joint_target_misses(v, "joint")
        if misses and setting in JOINT_QUICK_SCENES:
            fails.append(f"{where}: the joint fit misses the targets: " + "; ".join(misses))
    return fails


def check_free_refinement(values):
    """Failures of the free-mode refinement check (``values``: (row, parsed) pairs)."""
    fails = []
    plain = {v["step"]: v for r, v in values if r["family"] == "free_coarse" and "step" in v}
    refined = {v["step"]: v for r, v in values if r["family"] == "free_coarse_refined" and "step" in v}
    pairs = sorted(set(plain) & set(refined), reverse=True)  # coarse -> fine
    if not pairs:
        return [f"free_coarse_refined: no D0 step with both a plain and a refined row "
                f"(plain {sorted(plain)}, refined {sorted(refined)})"]
    for i, step in enumerate(pairs):
        p, q = plain[step], refined[step]
        if None in (p["d_rms_nm"], q["d_rms_nm"], p["mean_residual_de00"], q["mean_residual_de00"]):
            fails.append(f"free_coarse(_refined) D0 step {step:g}: D RMS or mean residual missing")
            continue
        if not q["mean_residual_de00"] < p["mean_residual_de00"]:
            fails.append(f"free_coarse_refined D0 step {step:g}: mean residual {q['mean_residual_de00']:.5g} dE00 "
                         f"is not below the plain run's {p['mean_residual_de00']:.5g}")
        tol = 0.0 if i == 0 else FREE_D_TOLERANCE
        if q["d_rms_nm"] > p["d_rms_nm"] * (1 + tol):
            where = "the coarsest step" if i == 0 else "a finer step"
            fails.append(f"free_coarse_refined D0 step {step:g}: D RMS {q['d_rms_nm']:.5g} nm is above the plain "
                         f"run's {p['d_rms_nm']:.5g} nm (+{100 * (q['d_rms_nm'] / p['d_rms_nm'] - 1):.1f} %), "
                         f"expected at most +{100 * tol:g} % on {where}")
    return fails


def check_film_index(values):
    """Failures of the film-index check."""
    rows = {r["setting"]: v for r, v in values if r["family"] == "film_index"}
    fit, plain = rows.get("--fit film-index"), rows.get("plain")
    if fit is None or plain is None:
        return [f"film_index: rows 'plain' and '--fit film-index' are both required, found {sorted(rows)}"]
    fails = []
    scale = fit.get("fitted_parameter")
    if scale is None:
        fails.append("film_index --fit film-index: fitted_parameter is empty, expected the fitted index scale")
    elif abs(scale / FILM_INDEX_SCALE - 1) > FILM_INDEX_TOLERANCE:
        fails.append(f"film_index --fit film-index: fitted scale {scale:.5g}, expected {FILM_INDEX_SCALE:g} within "
                     f"{100 * FILM_INDEX_TOLERANCE:g} %")
    if fit["theta_rms_deg"] is None or plain["theta_rms_deg"] is None:
        fails.append("film_index: theta_rms_deg missing")
    elif not fit["theta_rms_deg"] < plain["theta_rms_deg"]:
        fails.append(f"film_index: theta_m RMS with the index fitted ({fit['theta_rms_deg']:.5g} deg) is not below "
                     f"the plain paper run's ({plain['theta_rms_deg']:.5g} deg)")
    return fails


def check_ambiguity(values):
    """Failures of the ambiguity-stage check."""
    rows = {r["setting"]: v for r, v in values if r["family"] == "ambiguity"}
    on, off = rows.get("on"), rows.get("off")
    if on is None or off is None:
        return [f"ambiguity: rows 'on' and 'off' are both required, found {sorted(rows)}"]
    fails = []
    if off.get("ambiguity_s") is not None:
        fails.append(f"ambiguity off (--no-ambiguity): ambiguity_s = {off['ambiguity_s']:g}, expected empty "
                     f"(no ambiguity stage)")
    if not (on.get("ambiguity_s") or 0) > 0:
        fails.append(f"ambiguity on: ambiguity_s = {on.get('ambiguity_s')}, expected the stage's time (> 0)")
    return fails


def check_search(values):
    """Failures of the search rows' check (the certified default against the kd-tree)."""
    rows = {r["setting"].split(" ", 1)[0]: v for r, v in values if r["family"] == "search"}
    certified, kdtree = rows.get("certified"), rows.get("kdtree")
    if certified is None or kdtree is None:
        return [f"search: rows 'certified (default) ...' and 'kdtree ...' are both required, found {sorted(rows)}"]
    a, b = certified.get("agreement_exhaustive"), kdtree.get("agreement_exhaustive")
    if a is None or b is None:
        return ["search: agreement_exhaustive is required on the certified and kdtree rows"]
    if a < b:
        return [f"search: the certified default agrees with the exhaustive search on {a:.4f} of the ROI, "
                f"expected at least the kd-tree's {b:.4f}"]
    return []


def check_theta_trend(points, family="theta_step"):
    """Failures of the θm-step trend for (step °, θm RMS °) pairs (any order)."""
    fails = []
    if not points:
        return [f"{family}: no usable rows"]
    pts = sorted(points, key=lambda p: -p[0])  # coarse -> fine
    r_min = min(p[1] for p in pts)
    floor = NOISE_FLOOR_FACTOR * r_min
    for (s0, r0), (s1, r1) in zip(pts, pts[1:]):
        tol = QUANTISATION_TOLERANCE if r0 > floor else NOISE_TOLERANCE
        if r1 > r0 * (1 + tol):
            regime = "quantisation" if r0 > floor else "noise-floor"
            fails.append(f"{family}: RMS rises from {r0:.5g} deg at step {s0:g} to {r1:.5g} deg at {s1:g} "
                         f"(+{100 * (r1 / r0 - 1):.1f} %), expected at most +{100 * tol:g} % in the {regime} regime "
                         f"(floor {NOISE_FLOOR_FACTOR:g} x {r_min:.5g} deg)")
    by_step = {round(s, 9): r for s, r in pts}
    r1deg, r01deg = by_step.get(1.0), by_step.get(0.1)
    if r1deg is None or r01deg is None:
        fails.append(f"{family}: steps 1 and 0.1 deg are both required, found {sorted(by_step)}")
    elif not r1deg > r01deg:
        fails.append(f"{family}: RMS at 1 deg ({r1deg:.5g}) is not above RMS at 0.1 deg ({r01deg:.5g}): "
                     f"expected quantisation to dominate at 1 deg")
    return fails


def main(argv):
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", help="a CSV written by scripts/error_vs_runtime")
    path = ap.parse_args(argv[1:]).csv
    try:
        header, rows = read_csv(path)
    except OSError as e:
        print(f"{path}: cannot read: {e}", file=sys.stderr)
        return 1
    fails = check_rows(header, rows)
    for msg in fails:
        print(f"{path}: {msg}", file=sys.stderr)
    if fails:
        print(f"{path}: FAILED ({len(fails)} problems)", file=sys.stderr)
        return 1
    print(f"{path}: OK — {len(rows)} rows")
    for fam in TREND_FAMILIES:
        th = sorted(((float(r["setting"]), float(r["theta_rms_deg"])) for r in rows if r["family"] == fam),
                    reverse=True)
        if th:
            print(f"  {fam}: theta_m RMS by step " + ", ".join(f"{s:g} deg: {v:.4f}" for s, v in th))
    by = {(r["family"], r["setting"]): r for r in rows}
    for r in rows:
        if r["family"] == "free_coarse" and ("free_coarse_refined", r["setting"]) in by:
            q = by[("free_coarse_refined", r["setting"])]
            print(f"  free mode D0 step {r['setting']} nm: D RMS {float(r['d_rms_nm']):.4f} -> "
                  f"{float(q['d_rms_nm']):.4f} nm, dE00 {float(r['mean_residual_de00']):.4f} -> "
                  f"{float(q['mean_residual_de00']):.4f} with --refine")
    fit, plain = by.get(("film_index", "--fit film-index")), by.get(("film_index", "plain"))
    print(f"  film index: fitted scale {float(fit['fitted_parameter']):.4f}, theta_m RMS plain "
          f"{float(plain['theta_rms_deg']):.4f} -> fitted {float(fit['theta_rms_deg']):.4f} deg")
    on = by[("ambiguity", "on")]
    print(f"  ambiguity stage: {float(on['ambiguity_s']):.4f} s of {float(on['invert_s']):.4f} s")
    joint = [(r, {c: float(r[c]) for c in JOINT_COLUMNS + ["theta_rms_deg"]})
             for r in rows if r["family"] == "joint_fit"]
    n_a = sum(1 for _, v in joint if not joint_target_misses(v, "joint"))
    n_r = sum(1 for _, v in joint if misses_reported(v))
    n_b = sum(1 for _, v in joint if not joint_target_misses(v, "sweep"))
    print(f"  joint fit: {n_a} of {len(joint)} rows meet the targets, {n_r} more miss one but report it; "
          f"sweep: {n_b} of {len(joint)}")
    for r, v in joint:
        print(f"    {r['setting']}: D0 / alpha / g truth {v['true_d0_nm']:g} / {v['true_roughness']:g} / "
              f"{v['true_gain']:g}, joint {v['joint_d0_nm']:.2f} / {v['joint_roughness']:.2f} / {v['joint_gain']:.4f}, "
              f"sweep {v['sweep_d0_nm']:g} / {v['sweep_roughness']:g} / {v['sweep_gain']:.4f}; theta_m RMS joint "
              f"{v['theta_rms_deg']:.4f}, sweep {v['sweep_theta_rms_deg']:.4f}, floor {v['floor_theta_rms_deg']:.4f} "
              f"deg; fit {v['joint_fit_s']:.2f} s")
        for m in joint_target_misses(v, "joint"):
            print(f"      joint fit misses: {m}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
