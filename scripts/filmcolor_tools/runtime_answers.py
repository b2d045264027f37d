"""The answers of the error-against-run-time study, from its CSV rows: Pareto front, "how fine", tables.

Rows are the CSV's (strings as read back, or numbers) with the extra keys
``fit`` (D0, α, g) and ``film_index_at_bound`` the sweep adds. Printed text is
plain ASCII-ish for terminals and the bench's text reports.
"""

import math
import sys
from dataclasses import replace

from .runtime_design import (BASE_D0_STEP_NM, BASE_THETA_STEP_DEG, FACET_LENGTH_NM, FILM_INDEX_SCALE,
                             FREE_COARSE_THETA_STEP_DEG, FREE_TABLE_FAMILIES, JOINT_ALPHA_ABS_TOL,
                             JOINT_ALPHA_REL_TOL, JOINT_D0_TOL_NM, JOINT_FLOOR_ADD_DEG, JOINT_FLOOR_FACTOR,
                             JOINT_GAIN_REL_TOL, JOINT_SCENES, JOINT_TABLE, OFF_PARETO_FAMILIES, SCENE_D0_NM,
                             TABLE_FAMILIES, TableSpec, as_float, target_misses)


def run_time_s(row):
    """The plot's x: inversion plus tabulation time (s)."""
    return as_float(row["invert_s"]) + as_float(row["lutgen_s"])


def on_pareto_candidates(row):
    """Rows the Pareto front is taken over: full-frame, realistic settings.

    Not ``search`` (an ROI only), not ``theta_step_truth`` (globals from the
    truth) and not ``film_index`` (another scene).
    """
    return row["family"] not in OFF_PARETO_FAMILIES


def pareto_front(points):
    """Indices of the non-dominated (x, y) points, both minimised, sorted by x.

    A point is dominated when another is no worse in both and better in one.

    >>> pareto_front([(1, 5), (2, 3), (3, 4), (4, 1)])
    [0, 1, 3]
    """
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best_y = [], math.inf
    for i in order:
        if points[i][1] < best_y:
            front.append(i)
            best_y = points[i][1]
    return front


def coarsest_per_family(rows, target_theta_deg):
    """Per table family, the row with the largest step whose θm RMS reaches the target."""
    out = {}
    for fam in TABLE_FAMILIES:
        ok = [r for r in rows if r["family"] == fam and as_float(r["theta_rms_deg"]) is not None
              and as_float(r["theta_rms_deg"]) <= target_theta_deg]
        if ok:
            out[fam] = max(ok, key=lambda r: float(r["setting"]))
    return out


def fitted_d0(row):
    """The D0 (nm) a row's run used, or None (free mode)."""
    fit = row.get("fit")
    return None if not fit or fit[0] is None else float(fit[0])


def how_fine(rows, target_theta_deg):
    """The answer lines for "how fine must the table be" at the target θm RMS (°).

    Two answers: the table's resolution alone (family ``theta_step_truth``,
    globals = truth) and the realistic paper mode (fitted globals), whose
    answer is flagged when it depends on the truth being a node of a coarse
    D0 grid (the fitted D0 of the finest D0 grid differs from the truth).
    """
    lines = [f"How fine must the table be for a theta_m RMS <= {target_theta_deg:g} deg (this scene)?"]
    units = {"theta_step": "deg", "d0_step": "nm", "alpha_step": ""}

    def describe(r):
        d0, theta, alpha = spec_of(r).axes()
        return [f"--d0 {d0} --theta={theta} --roughness {alpha}: {int(float(r['table_nodes']))} nodes, "
                f"{float(r['table_file_bytes']) / 1e6:.2f} MB,",
                f"theta RMS {float(r['theta_rms_deg']):.4f} deg (p95 {float(r['theta_p95_deg']):.4f}), "
                f"D RMS {float(r['d_rms_nm']):.3f} nm, run time {run_time_s(r):.3f} s = lutgen "
                f"{float(r['lutgen_s']):.3f} s + invert {float(r['invert_s']):.3f} s"]

    # 1. The table's resolution alone.
    tt = [r for r in rows if r["family"] == "theta_step_truth"]
    ok = [r for r in tt if float(r["theta_rms_deg"]) <= target_theta_deg]
    if ok:
        r = max(ok, key=lambda r: float(r["setting"]))
        lines.append(f"  Table resolution alone (D0, alpha, gain = truth): theta_m step {r['setting']} deg")
        lines += ["      " + x for x in describe(r)]
    elif tt:
        best = min(tt, key=lambda r: float(r["theta_rms_deg"]))
        lines.append(f"  Table resolution alone: no theta_m step reaches it; the finest ({best['setting']} deg) "
                     f"gives {float(best['theta_rms_deg']):.4f} deg (noise-limited)")

    # 1b. Paper mode with --d0-refine (fitted globals, D0 refined).
    rr = [r for r in rows if r["family"] == "theta_step_refined"]
    ok = [r for r in rr if float(r["theta_rms_deg"]) <= target_theta_deg]
    if ok:
        r = max(ok, key=lambda r: float(r["setting"]))
        lines.append(f"  Paper mode with --d0-refine (globals fitted): theta_m step {r['setting']} deg "
                     f"(fitted D0 {fitted_d0(r)})")
        lines += ["      " + x for x in describe(r)]
    elif rr:
        best = min(rr, key=lambda r: float(r["theta_rms_deg"]))
        lines.append(f"  Paper mode with --d0-refine: no theta_m step reaches it; best {best['setting']} deg at "
                     f"{float(best['theta_rms_deg']):.4f} deg")

    # 2. Realistic: paper mode with the globals fitted.
    lines.append("  Paper mode with D0, alpha and gain fitted (realistic):")
    d0_rows = [r for r in rows if r["family"] == "d0_step" and fitted_d0(r) is not None]
    bias_nm = None
    if d0_rows:
        finest = min(d0_rows, key=lambda r: float(r["setting"]))
        bias_nm = fitted_d0(finest) - SCENE_D0_NM
        if abs(bias_nm) > 1e-6:
            cost = abs(bias_nm) / FACET_LENGTH_NM * 180 / math.pi
            lines.append(f"    note: the D0 fit gives {fitted_d0(finest):g} nm on the finest D0 grid "
                         f"({finest['setting']} nm; truth {SCENE_D0_NM:g} nm); with D = D0 + L tan theta_m that "
                         f"offset alone costs ~{cost:.3f} deg of theta_m")
        else:
            bias_nm = None
    per = coarsest_per_family(rows, target_theta_deg)
    for fam in TABLE_FAMILIES:
        if fam in per:
            r = per[fam]
            lines.append(f"    coarsest {fam:<10} reaching it: {r['setting']} {units[fam]}".rstrip()
                         + f" (theta RMS {float(r['theta_rms_deg']):.4f} deg, fitted D0 {fitted_d0(r)}, "
                         f"other axes at the base)")
        else:
            best = min((r for r in rows if r["family"] == fam), key=lambda r: float(r["theta_rms_deg"]), default=None)
            if best is not None:
                lines.append(f"    no {fam} setting reaches it; best {best['setting']} {units[fam]} at "
                             f"{float(best['theta_rms_deg']):.4f} deg".replace("  at", " at"))
    table_rows = [r for r in rows if r["family"] in TABLE_FAMILIES + ("combined",)]
    ok = [r for r in table_rows if float(r["theta_rms_deg"]) <= target_theta_deg]
    if not ok:
        best = min(table_rows, key=lambda r: float(r["theta_rms_deg"]))
        lines.append(f"    NO measured table reaches it; the best is {best['family']} {best['setting']} at "
                     f"{float(best['theta_rms_deg']):.4f} deg in {run_time_s(best):.2f} s")
        return lines
    combined = [r for r in rows if r["family"] == "combined"]
    if combined and float(combined[0]["theta_rms_deg"]) > target_theta_deg:
        lines.append(f"    the combination ({combined[0]['setting']}) misses it: theta RMS "
                     f"{float(combined[0]['theta_rms_deg']):.4f} deg (the axes' errors add)")
    answer = min(ok, key=lambda r: (int(float(r["table_nodes"])), run_time_s(r)))
    lines.append(f"    ANSWER: {answer['family']} {answer['setting']}")
    lines += ["      " + x for x in describe(answer)]
    if bias_nm is not None and fitted_d0(answer) is not None and abs(fitted_d0(answer) - SCENE_D0_NM) < 1e-6:
        lines.append(f"      CAVEAT: this table reaches it only because the truth D0 = {SCENE_D0_NM:g} nm is one of "
                     f"its coarse D0 nodes, onto which the biased fit snaps; a sample whose D0 lies between nodes "
                     f"would not. Without that luck no paper-mode table here reaches the target.")
    return lines


def spec_of(row):
    """The TableSpec of a table-family row."""
    fam, s = row["family"], row["setting"]
    if fam in ("theta_step", "theta_step_truth", "theta_step_refined", "theta_step_continuous"):
        return TableSpec(theta_step_deg=float(s))
    if fam == "d0_step":
        return TableSpec(d0_step_nm=float(s))
    if fam == "alpha_step":
        return TableSpec(alpha_step=float(s))
    if fam == "combined":
        w = s.split()
        return TableSpec(d0_step_nm=float(w[1]), theta_step_deg=float(w[3]), alpha_step=float(w[5]))
    if fam in FREE_TABLE_FAMILIES:
        return TableSpec(d0_step_nm=float(s), theta_step_deg=FREE_COARSE_THETA_STEP_DEG)
    if fam == "joint_fit":
        return replace(JOINT_TABLE, substrate=JOINT_SCENES[s].substrate if s in JOINT_SCENES else None)
    return TableSpec()  # knn, search, colour_cache, ambiguity, film_index: the base table


def theta_noise_floor(rows):
    """θm RMS (°) of the finest ``theta_step_truth`` row and its step, or (None, step).

    That row inverts with the finest θm table and D0, α, gain fixed to the
    truth: its error is the 8-bit noise's plus the grid's rounding. It counts
    as the noise floor only when the rounding, step / √12 for a uniform error
    over one step, is below half of it (the row is noise-limited).
    """
    nf = [r for r in rows if r["family"] == "theta_step_truth"]
    if not nf:
        return None, None
    finest = min(nf, key=lambda r: float(r["setting"]))
    step, rms = float(finest["setting"]), float(finest["theta_rms_deg"])
    if step / math.sqrt(12) < 0.5 * rms:
        return rms, step
    return None, step


def fit_text(row):
    """The globals invert used ("-" = per pixel in free mode)."""
    d0, alpha, gain = row.get("fit") or (None, None, None)
    parts = [f"{d0:g}" if d0 is not None else "-", f"{alpha:g}" if alpha is not None else "-",
             f"{gain:.4f}" if gain is not None else "-"]
    return " / ".join(parts)


def print_table(rows, out=sys.stdout):
    """Every row as one line of a fixed-width table (the globals invert used at the end)."""
    head = (f"{'family':<21} {'setting':<26} {'nodes':>8} {'MB':>6} {'lutgen_s':>8} {'index_s':>8} {'invert_s':>8} "
            f"{'Mpx/s':>7} {'th_rms':>7} {'th_p95':>7} {'D_rms':>6} {'dE00':>6} {'floor':>6} {'agree':>6} "
            f"{'amb_s':>6} {'amb_fr':>6} {'param':>6}  fitted D0 / alpha / gain")
    print(head, file=out)

    def g(r, c, f):
        v = as_float(r[c])
        return format(v, f) if v is not None else ""

    for r in rows:
        print(f"{r['family']:<21} {r['setting']:<26} {int(float(r['table_nodes'])):>8} "
              f"{float(r['table_file_bytes']) / 1e6:>6.2f} {g(r, 'lutgen_s', '8.3f'):>8} {g(r, 'index_build_s', '8.4f'):>8} "
              f"{g(r, 'invert_s', '8.3f'):>8} {g(r, 'mpx_per_s', '7.3f'):>7} {g(r, 'theta_rms_deg', '7.4f'):>7} "
              f"{g(r, 'theta_p95_deg', '7.4f'):>7} {g(r, 'd_rms_nm', '6.3f'):>6} {g(r, 'mean_residual_de00', '6.3f'):>6} "
              f"{g(r, 'noise_floor_de00', '6.3f'):>6} {g(r, 'agreement_exhaustive', '6.3f'):>6} "
              f"{g(r, 'ambiguity_s', '6.3f'):>6} {g(r, 'ambiguous_fraction', '6.3f'):>6} "
              f"{g(r, 'fitted_parameter', '6.4f'):>6}  {fit_text(r)}", file=out)


def new_family_lines(rows):
    """The printed answers of the families free_coarse(_refined), film_index and ambiguity."""
    lines = []

    def f(r, c):
        return as_float(r[c])

    def rows_of(fam):
        return {r["setting"]: r for r in rows if r["family"] == fam}

    # Free mode: does a coarse table plus --refine reach the finer plain tables?
    plain, refined = rows_of("free_coarse"), rows_of("free_coarse_refined")
    if plain:
        lines.append(f"Free mode (gain = truth, theta_m step {FREE_COARSE_THETA_STEP_DEG:g} deg; D is what free mode "
                     f"recovers, theta_m is not identifiable):")
        for s in sorted(plain, key=lambda v: -float(v)):
            p = plain[s]
            text = (f"  D0 step {s} nm ({int(float(p['table_nodes']))} nodes): D RMS plain {f(p, 'd_rms_nm'):.3f} nm, "
                    f"dE00 {f(p, 'mean_residual_de00'):.3f} at {run_time_s(p):.2f} s")
            q = refined.get(s)
            if q is not None:
                text += (f" vs refined {f(q, 'd_rms_nm'):.3f} nm, dE00 {f(q, 'mean_residual_de00'):.3f} at "
                         f"{run_time_s(q):.2f} s")
            lines.append(text)
        # Free mode on the base table at invert's defaults (the colour cache on, the default --search).
        base = next((r for r in rows if r["family"] == "colour_cache" and r["setting"] == "on"), None)
        if base is not None:
            lines.append(f"  base table (D0 {BASE_D0_STEP_NM:g} nm, theta_m {BASE_THETA_STEP_DEG:g} deg, "
                         f"{int(float(base['table_nodes']))} nodes, default k): D RMS {f(base, 'd_rms_nm'):.3f} nm, "
                         f"dE00 {f(base, 'mean_residual_de00'):.3f} at {run_time_s(base):.2f} s")
        if refined:
            coarsest = max(refined, key=float)
            q = refined[coarsest]
            finer = [r for r in list(plain.values()) + ([base] if base is not None else [])]
            best_plain = min(finer, key=lambda r: f(r, "d_rms_nm"))
            verdict = "reaches" if f(q, "d_rms_nm") <= f(best_plain, "d_rms_nm") else "does not reach"
            lines.append(f"  -> the coarsest table refined (D0 {coarsest} nm) {verdict} the best plain D RMS "
                         f"({best_plain['family']} {best_plain['setting']}: {f(best_plain, 'd_rms_nm'):.3f} nm); its "
                         f"residual {f(q, 'mean_residual_de00'):.3f} vs {f(best_plain, 'mean_residual_de00'):.3f}, "
                         f"time {run_time_s(q):.2f} s vs {run_time_s(best_plain):.2f} s")

    # Film index: the reference-index table on a less dense film.
    film = rows_of("film_index")
    if film:
        p, d, q = film.get("plain"), film.get("--d0-refine"), film.get("--fit film-index")
        head = f"Film index (scene with the film's index x{FILM_INDEX_SCALE:g}, base table at the reference index):"
        lines.append(head)
        if q is not None and f(q, "fitted_parameter") is not None:
            bound = q.get("film_index_at_bound")
            lines.append(f"  fitted scale {f(q, 'fitted_parameter'):.4f} (truth {FILM_INDEX_SCALE:g}"
                         + (", AT THE SEARCH BOUND" if bound else "") + f"), fitted D0 {fitted_d0(q):g} nm")
        parts = []
        for name, r in (("plain", p), ("--d0-refine", d), ("fitted", q)):
            if r is not None:
                parts.append(f"{name} {f(r, 'theta_rms_deg'):.3f} deg (D RMS {f(r, 'd_rms_nm'):.2f} nm, D0 "
                             f"{fitted_d0(r):g} nm, {run_time_s(r):.2f} s)")
        lines.append("  theta_m RMS " + ";\n              ".join(parts))

    # The ambiguity stage.
    amb = rows_of("ambiguity")
    on, off = amb.get("on"), amb.get("off")
    if on is not None:
        a_s, total = f(on, "ambiguity_s"), f(on, "invert_s")
        text = "Ambiguity stage (paper mode, base table): "
        if a_s is not None:
            text += f"{a_s:.3f} s of {total:.3f} s ({100 * a_s / total:.1f} % of the inversion"
            frac = f(on, "ambiguous_fraction")
            text += f", {100 * frac:.1f} % of the pixels ambiguous)" if frac is not None else ")"
        else:
            text += f"no stage time recorded (invert {total:.3f} s)"
        lines.append(text)
        if off is not None:
            stage = "absent" if f(off, "ambiguity_s") is None else f"{f(off, 'ambiguity_s'):.3f} s"
            lines.append(f"  --no-ambiguity: invert {f(off, 'invert_s'):.3f} s (ambiguity stage {stage}), theta_m RMS "
                         f"{f(off, 'theta_rms_deg'):.4f} vs {f(on, 'theta_rms_deg'):.4f} deg; the totals differ by "
                         f"{f(on, 'invert_s') - f(off, 'invert_s'):+.3f} s (the stage plus timing noise)")
    return lines


def joint_fit_lines(rows, size_px=None):
    """The printed table of family joint_fit and its summary line ("joint fit: N of M rows meet the targets")."""
    jr = [r for r in rows if r["family"] == "joint_fit"]
    if not jr:
        return []

    def f(r, c):
        return as_float(r.get(c))

    def g3(r, prefix):
        d0, a, g = (f(r, f"{prefix}_{k}") for k in ("d0_nm", "roughness", "gain"))
        return f"{d0:.2f} / {a:.2f} / {g:.4f}" if None not in (d0, a, g) else "-"

    d0_axis, theta_axis, alpha_axis = JOINT_TABLE.axes()
    size = f"{size_px} x {size_px} px scenes, " if size_px else ""
    lines = [f"Joint global fit ({size}table --d0 {d0_axis} --theta={theta_axis} --roughness {alpha_axis}):",
             f"  {'setting':<24} {'truth D0 / a / g':<20} {'sat':>4} {'joint fit (a)':<24} {'sweep (b)':<24} "
             f"{'theta_m RMS a / b / floor (deg)':<31} {'fit_s':>6}  targets a, b"]
    misses = []
    for r in jr:
        truth = tuple(f(r, f"true_{k}") for k in ("d0_nm", "roughness", "gain"))
        joint = tuple(f(r, f"joint_{k}") for k in ("d0_nm", "roughness", "gain"))
        swept = tuple(f(r, f"sweep_{k}") for k in ("d0_nm", "roughness", "gain"))
        th_a, th_b, th_c = f(r, "theta_rms_deg"), f(r, "sweep_theta_rms_deg"), f(r, "floor_theta_rms_deg")
        ma, mb = target_misses(truth, joint, th_a, th_c), target_misses(truth, swept, th_b, th_c)
        fit_s = f(r, "joint_fit_s")
        sat = f(r, "saturated_fraction")
        lines.append(f"  {r['setting']:<24} {truth[0]:g} / {truth[1]:g} / {truth[2]:g}".ljust(47)
                     + (f" {100 * sat:>3.0f}%" if sat is not None else "    -")
                     + f" {g3(r, 'joint'):<24} {g3(r, 'sweep'):<24} "
                     + f"{th_a:.4f} / {th_b:.4f} / {th_c:.4f}".ljust(31)
                     + f" {fit_s if fit_s is not None else float('nan'):>6.2f}  "
                     + f"{'met' if not ma else ('reported' if f(r, 'joint_misses_reported') == 1 else 'MISSED')}, "
                     + f"{'met' if not mb else 'missed'}")
        ident = "/".join(str(int(f(r, f"joint_{k}_identifiable") or 0)) for k in ("d0", "roughness", "gain"))
        flags = [name for name, c in (("D0 at table edge", "joint_d0_at_edge"),
                                      ("alpha at table edge", "joint_roughness_at_edge"),
                                      ("gain at search bound", "joint_gain_at_bound"),
                                      ("model mismatch", "joint_model_mismatch"),
                                      ("NOT identifiable", None)) if (f(r, c) if c else 1 - (f(r, "joint_identifiable") or 0))]
        lines.append(f"  {'':<24} intervals D0 [{f(r, 'joint_d0_lo_nm'):.2f}, {f(r, 'joint_d0_hi_nm'):.2f}] nm, alpha "
                     f"[{f(r, 'joint_roughness_lo'):.2f}, {f(r, 'joint_roughness_hi'):.2f}], gain "
                     f"[{f(r, 'joint_gain_lo'):.4f}, {f(r, 'joint_gain_hi'):.4f}]; identifiable D0/alpha/gain {ident}"
                     + (f"; flags: {', '.join(flags)}" if flags else ""))
        if ma:
            reported = " (reported: the truth inside each missed global's interval, the global flagged)" \
                if f(r, "joint_misses_reported") == 1 else ""
            misses.append(f"  {r['setting']} misses: " + "; ".join(ma) + reported)
    n_a = sum(1 for r in jr if f(r, "joint_meets_targets") == 1)
    n_r = sum(1 for r in jr if f(r, "joint_misses_reported") == 1)
    n_b = sum(1 for r in jr if f(r, "sweep_meets_targets") == 1)
    lines.append(f"joint fit: {n_a} of {len(jr)} rows meet the targets, {n_r} more miss one but report it "
                 f"(flagged, truth inside the interval), {len(jr) - n_a - n_r} missed unreported; "
                 f"sweep: {n_b} of {len(jr)}")
    lines.append(f"  (targets: |dD0| <= {JOINT_D0_TOL_NM:g} nm, |dalpha| <= max({100 * JOINT_ALPHA_REL_TOL:g} %, "
                 f"{JOINT_ALPHA_ABS_TOL:g}), |dg|/g <= {100 * JOINT_GAIN_REL_TOL:g} %, theta_m RMS <= "
                 f"{JOINT_FLOOR_FACTOR:g} x floor + {JOINT_FLOOR_ADD_DEG:g} deg)")
    return lines + misses
