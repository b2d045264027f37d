"""Running the error-against-run-time study: scenes, tables, inversions and one CSV row per setting.

:class:`Tools` runs ``lutgen scene``, ``lutgen table`` and ``invert --truth``
(tables and runs cached by their arguments; times are minima over repeats).
:class:`Sweep` runs every family of a :class:`runtime_design.SweepPlan` in
the CSV's row order; :func:`make_row` and :func:`joint_row` turn a run's
``summary.json`` into a row. A failing tool raises
:class:`runners.ToolError`; a run whose output lacks what a row needs is a
one-line :func:`io.fail`.
"""

import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .io import fail, read_json, read_node_index, read_truth
from .runners import run_tool
from .runtime_answers import coarsest_per_family
from .runtime_design import (FILM_INDEX_SCALE, FREE_COARSE_THETA_STEP_DEG, JOINT_COLUMNS, JOINT_SCENES, JOINT_TABLE,
                             REPEAT_BUDGET_S, SCENE_BITS, SCENE_D0_NM, SCENE_GAIN, SCENE_NOISE_DN, SCENE_ROUGHNESS,
                             TABLE_FAMILIES, TableSpec, as_float, fmt, misses_reported, target_misses)


def progress(text):
    """A progress line on stderr (stdout carries the study's answers)."""
    print(text, file=sys.stderr)


@dataclass
class TableRun:
    """A tabulated ``lutgen table``: its file, node count, size (bytes) and ``total_s`` (min over repeats)."""

    path: Path
    nodes: int
    file_bytes: int
    lutgen_s: float


@dataclass
class InvertRun:
    """A finished ``invert --truth`` setting; times are each stage's minimum over the repeats (s)."""

    out_dir: Path
    summary: dict
    invert_s: float
    index_build_s: float
    pixels: int
    node_index: np.ndarray = field(repr=False)  # [height, width], -1 where masked
    ambiguity_s: float = None  # the "ambiguity" + "ambiguity_maps" stages (None: not run, --no-ambiguity)
    fit_seconds: dict = None   # summary.json global_fit.seconds, each part's minimum over the repeats (joint fit)


def lutgen_number(stdout, key, what):
    """The number after ``KEY:`` in lutgen's output (``total_s: 1.23``, ``nodes: 95161``)."""
    for line in stdout.splitlines():
        if line.startswith(key + ":"):
            return float(line.split(":", 1)[1].split()[0])
    fail(f"{what} printed no '{key}:' line (expected one in lutgen table's summary)")


class Tools:
    """Runs ``lutgen`` and ``invert``; caches tables and runs by their arguments."""

    def __init__(self, lutgen, invert, work, threads, repeats, seed, repeat_budget_s=REPEAT_BUDGET_S):
        self.lutgen, self.invert, self.work, self.seed = str(lutgen), str(invert), Path(work), seed
        self.threads, self.repeats = threads, repeats
        self.repeat_budget_s = repeat_budget_s
        self.tables, self.runs = {}, {}

    def scene(self, size_px, seed, name="scene", noise_dn=SCENE_NOISE_DN, bits=SCENE_BITS, film_index_scale=None,
              d0_nm=SCENE_D0_NM, roughness=SCENE_ROUGHNESS, gain=SCENE_GAIN, extra=()):
        """Generate the frame (``extra``: more ``lutgen scene`` options); returns the scene folder."""
        out = self.work / name
        out.mkdir(parents=True, exist_ok=True)
        extra = list(extra) + ([] if film_index_scale is None else ["--film-index-scale", fmt(film_index_scale)])
        run_tool([self.lutgen, "scene", "--out", out, "--width", size_px, "--height", size_px,
                  "--d0", fmt(d0_nm), "--roughness", fmt(roughness), "--gain", fmt(gain),
                  "--noise", fmt(noise_dn), "--bits", bits, "--model", "vgroove",
                  "--seed", seed, "--quiet", "--threads", self.threads, *extra], "lutgen scene")
        for f in ("image.png", "truth.h5"):
            if not (out / f).is_file():
                fail(f"lutgen scene wrote no {out / f}")
        return out

    def table(self, spec):
        """Tabulate (once per spec); lutgen_s = min over repeats of its total_s."""
        if spec in self.tables:
            return self.tables[spec]
        path = self.work / "tables" / f"{spec.name()}.h5"
        path.parent.mkdir(parents=True, exist_ok=True)
        d0, theta, alpha = spec.axes()
        material = ["--substrate", spec.substrate] if spec.substrate else []
        times = []
        for _ in range(self.repeats):
            stdout = run_tool([self.lutgen, "table", "--out", path, "--d0", d0, f"--theta={theta}",
                               "--roughness", alpha, "--quiet", "--step-check-pairs", "0",
                               "--threads", self.threads, *material], "lutgen table").stdout
            times.append(lutgen_number(stdout, "total_s", "lutgen table"))
            if sum(times) > self.repeat_budget_s:
                break
        nodes = int(lutgen_number(stdout, "nodes", "lutgen table"))
        t = TableRun(path=path, nodes=nodes, file_bytes=path.stat().st_size, lutgen_s=min(times))
        self.tables[spec] = t
        return t

    def inversion(self, key, image, table, truth, args, pixels):
        """Run invert (cached by key); times are the minimum over repeats.

        The repeats stop early once the runs have taken ``repeat_budget_s`` in
        total (at least one run): slow settings need fewer repeats for a stable
        minimum. Each stage's time is its own minimum over the repeats.
        """
        if key in self.runs:
            return self.runs[key]
        out = self.work / "runs" / key
        out.mkdir(parents=True, exist_ok=True)
        cmd = [self.invert, "--image", image, "--table", table, "--out", out, "--truth", truth,
               "--threads", self.threads, "--quiet", *args]
        totals, builds, ambiguity, fit_seconds = [], [], [], {}
        for _ in range(self.repeats):
            run_tool(cmd, "invert")
            summary = read_json(out / "summary.json")
            stages = summary.get("timings_s", {})
            if "total" not in stages:
                fail(f"{out / 'summary.json'}: timings_s has no 'total' (expected invert's stage times)")
            totals.append(float(stages["total"]))
            builds.append(float(stages.get("build_index", 0.0)))
            if "ambiguity" in stages:  # the search and its maps
                ambiguity.append(float(stages["ambiguity"]) + float(stages.get("ambiguity_maps", 0.0)))
            for part, sec in ((summary.get("global_fit") or {}).get("seconds") or {}).items():
                fit_seconds[part] = min(float(sec), fit_seconds.get(part, math.inf))
            if sum(totals) > self.repeat_budget_s:
                break
        r = InvertRun(out_dir=out, summary=summary, invert_s=min(totals), index_build_s=min(builds),
                      pixels=pixels, node_index=read_node_index(out / "result.h5"),
                      ambiguity_s=min(ambiguity) if ambiguity else None, fit_seconds=fit_seconds or None)
        self.runs[key] = r
        return r


# --------------------------------------------------------------------------
# Rows


def make_row(family, setting, table, run, agreement=None):
    """One CSV row (a dict by column, plus ``fit`` and ``film_index_at_bound`` for the printed answers)."""
    truth = run.summary.get("truth")
    if not truth:
        fail(f"{run.out_dir / 'summary.json'} has no \"truth\" block (expected invert --truth's comparison)")
    amb = run.summary.get("ambiguity") or {}
    film = run.summary.get("film_index") or {}
    row = {c: None for c in JOINT_COLUMNS}
    row.update({
        "family": family, "setting": setting, "table_nodes": table.nodes, "table_file_bytes": table.file_bytes,
        "lutgen_s": table.lutgen_s, "index_build_s": run.index_build_s, "invert_s": run.invert_s,
        "mpx_per_s": run.pixels / run.invert_s / 1e6 if run.invert_s > 0 else None,
        "theta_rms_deg": truth.get("theta_rms_deg"), "theta_p95_deg": truth.get("theta_p95_deg"),
        "d_rms_nm": truth.get("d_rms_nm"), "mean_residual_de00": run.summary.get("mean_delta_e00"),
        "noise_floor_de00": as_float(truth.get("noise_floor_de00")), "agreement_exhaustive": agreement,
        "ambiguity_s": run.ambiguity_s,
        "ambiguous_fraction": amb.get("ambiguous_fraction") if amb.get("enabled", True) else None,
        "fitted_parameter": film.get("parameter"),
        # not CSV columns: the fitted globals, for the stdout table and the summary
        "fit": (run.summary.get("d0_nm"), run.summary.get("roughness"), run.summary.get("gain")),
        "film_index_at_bound": film.get("at_bound"),
    })
    return row


def fitted_globals(run):
    """(D0 nm, α, g) a run used (fitted or given), None where summary.json has none."""
    return tuple(as_float(run.summary.get(k)) for k in ("d0_nm", "roughness", "gain"))


def truth_theta_rms(run):
    return as_float((run.summary.get("truth") or {}).get("theta_rms_deg"))


def flag01(d, key):
    """A summary.json flag as 1 / 0, None when absent."""
    v = d.get(key)
    return None if v is None else int(bool(v))


def joint_row(setting, table, joint, sweep_run, floor_run, truth):
    """The joint_fit row of one scene: run (a) the joint fit, (b) the sweep, (c) the true globals given."""
    gf = joint.summary.get("global_fit")
    if not gf or "profiles" not in gf:
        fail(f"{joint.out_dir / 'summary.json'} has no \"global_fit\" profiles (expected invert --d0-method joint)")
    row = make_row("joint_fit", setting, table, joint)
    prof, flags = gf.get("profiles") or {}, gf.get("flags") or {}

    def interval(name):
        iv = (prof.get(name) or {}).get("interval") or [None, None]
        return as_float(iv[0]), as_float(iv[1])

    # The joint fit's own globals (global_fit), which its intervals are
    # about: where the frame checks fitted a D0 or gain field, the run's
    # top-level globals are the field's instead.
    fitted = tuple(as_float(gf.get(k)) for k in ("d0_nm", "roughness", "gain"))
    swept = fitted_globals(sweep_run)
    th_a, th_b, th_c = truth_theta_rms(joint), truth_theta_rms(sweep_run), truth_theta_rms(floor_run)
    (d0_lo, d0_hi), (a_lo, a_hi), (g_lo, g_hi) = interval("d0_nm"), interval("roughness"), interval("gain")
    secs = joint.fit_seconds or {}
    parts = [secs.get(k) for k in ("coarse", "local", "profiles")]
    row.update({
        "true_d0_nm": truth[0], "true_roughness": truth[1], "true_gain": truth[2],
        "joint_d0_nm": fitted[0], "joint_roughness": fitted[1], "joint_gain": fitted[2],
        "sweep_d0_nm": swept[0], "sweep_roughness": swept[1], "sweep_gain": swept[2],
        "sweep_theta_rms_deg": th_b, "sweep_invert_s": sweep_run.invert_s, "floor_theta_rms_deg": th_c,
        "joint_d0_lo_nm": d0_lo, "joint_d0_hi_nm": d0_hi, "joint_roughness_lo": a_lo, "joint_roughness_hi": a_hi,
        "joint_gain_lo": g_lo, "joint_gain_hi": g_hi,
        "joint_d0_identifiable": flag01(prof.get("d0_nm") or {}, "identifiable"),
        "joint_roughness_identifiable": flag01(prof.get("roughness") or {}, "identifiable"),
        "joint_gain_identifiable": flag01(prof.get("gain") or {}, "identifiable"),
        "joint_identifiable": flag01(flags, "identifiable"),
        "joint_d0_at_edge": flag01(flags, "d0_at_table_edge"),
        "joint_roughness_at_edge": flag01(flags, "roughness_at_table_edge"),
        "joint_gain_at_bound": flag01(flags, "gain_at_search_bound"),
        "joint_model_mismatch": flag01(flags, "model_mismatch"),
        "joint_meets_targets": int(not target_misses(truth, fitted, th_a, th_c)),
        "sweep_meets_targets": int(not target_misses(truth, swept, th_b, th_c)),
        "joint_fit_s": sum(parts) if None not in parts else None,
        "joint_coarse_s": parts[0], "joint_local_s": parts[1], "joint_profiles_s": parts[2],
    })
    row["joint_misses_reported"] = misses_reported(
        {c: as_float(x) for c, x in row.items() if c.startswith(("true_", "joint_")) or c.endswith("theta_rms_deg")})
    return row


def agreement_fraction(node_index, reference):
    """Fraction of pixels with the same node_index (both maps the same shape; masked = -1 compare too)."""
    if node_index.shape != reference.shape:
        raise ValueError(f"node_index {node_index.shape} against exhaustive {reference.shape}")
    return float(np.mean(node_index == reference))


def log_row(row):
    progress(f"  {row['family']:<21} {row['setting']:<22} theta RMS {float(row['theta_rms_deg']):.4f} deg, "
             f"D RMS {float(row['d_rms_nm']):.4f} nm, invert {row['invert_s']:.3f} s")


def run_key(prefix, spec, extra):
    """The run folder's name: the prefix, the table's name and the extra invert options."""
    return f"{prefix}_{spec.name()}" + "".join("_" + e.strip("-").replace("-", "_").replace(" ", "_")
                                               for e in extra)


# --------------------------------------------------------------------------
# The sweep


class Sweep:
    """Every setting of a plan on one scene, appending CSV rows in the CSV's order (:meth:`run`)."""

    def __init__(self, tools, plan, scene_dir, target_theta_deg):
        self.tools, self.plan, self.target_theta_deg = tools, plan, target_theta_deg
        self.image, self.truth = scene_dir / "image.png", scene_dir / "truth.h5"
        attrs, maps = read_truth(self.truth, ("theta_m_deg",))
        self.truth_gain = float(attrs["gain"])
        self.height, self.width = maps["theta_m_deg"].shape
        self.npix = self.width * self.height
        side = min(plan.roi_px, self.width, self.height)
        self.roi = ((self.width - side) // 2, (self.height - side) // 2, side, side)  # x, y, w, h: centred
        self.rows = []

    def add(self, row):
        self.rows.append(row)
        log_row(row)

    def paper(self, family, setting, spec, extra=(), scene=None, tag=None):
        """One paper-mode row; ``scene`` another scene folder; ``tag`` makes a run of its own
        (not shared with another family's)."""
        t = self.tools.table(spec)
        if scene is None:
            img, tru, prefix = self.image, self.truth, "paper"
        else:
            img, tru, prefix = scene / "image.png", scene / "truth.h5", f"paper_{scene.name}"
        if tag:
            prefix += f"_{tag}"
        r = self.tools.inversion(run_key(prefix, spec, extra), img, t.path, tru, ["--mode", "paper", *extra],
                                 self.npix)
        self.add(make_row(family, setting, t, r))

    def run(self):
        """Run every family; returns the rows."""
        self.table_families()
        self.search_families()
        self.free_coarse_families()
        # The ambiguity stage's cost: paper mode on the base table with the default ambiguity
        # search and without it, timed one after the other (a run of its own, not the
        # theta_step row's, so that both see the same machine load).
        for setting, extra in (("on", ()), ("off", ("--no-ambiguity",))):
            self.paper("ambiguity", setting, TableSpec(), extra, tag="ambiguity")
        self.film_index_family()
        self.theta_step_truth_family()
        # The joint global fit's validation matrix: other scenes, their own table.
        for row in joint_fit_rows(self.tools, self.plan):
            self.rows.append(row)
        self.combined_family()
        return self.rows

    def table_families(self):
        """theta_step, theta_step_refined, theta_step_continuous, d0_step, alpha_step (paper mode)."""
        plan = self.plan
        for s in plan.theta_steps_deg:
            self.paper("theta_step", fmt(s), TableSpec(theta_step_deg=s))
        # The same tables with the D0 refinement (invert --d0-refine, not in the
        # paper): the per-pixel objective moves the sweep's biased D0.
        for s in plan.refined_theta_steps_deg:
            self.paper("theta_step_refined", fmt(s), TableSpec(theta_step_deg=s),
                       ("--d0-method", "sweep", "--d0-refine"))
        # Coarse tables plus the continuous θm refinement (invert --refine).
        for s in plan.continuous_theta_steps_deg:
            self.paper("theta_step_continuous", fmt(s), TableSpec(theta_step_deg=s),
                       ("--d0-method", "sweep", "--d0-refine", "--refine"))
        for s in plan.d0_steps_nm:
            self.paper("d0_step", fmt(s), TableSpec(d0_step_nm=s))
        for s in plan.alpha_steps:
            self.paper("alpha_step", fmt(s), TableSpec(alpha_step=s))

    def free_mode(self):
        """invert's free mode with the gain fixed to the truth's."""
        return ["--mode", "free", "--gain", fmt(self.truth_gain)]

    def search_families(self):
        """knn, search (kd-tree against exhaustive on the ROI), colour_cache: free mode, base table."""
        tools, base, free = self.tools, self.tools.table(TableSpec()), self.free_mode()
        x, y, w, h = self.roi
        roi_arg = ",".join(str(v) for v in self.roi)
        exhaustive = tools.inversion("free_exhaustive_roi", self.image, base.path, self.truth,
                                     free + ["--search", "exhaustive", "--roi", roi_arg], w * h)
        reference = exhaustive.node_index

        def agreement(r):  # free mode with a fixed gain solves each pixel alone: the crop is the ROI run
            return agreement_fraction(r.node_index[y:y + h, x:x + w], reference)

        # The approximate kd-tree (--search kdtree) at each k; invert's default is the certified search.
        for k in self.plan.knn:
            r = tools.inversion(f"free_knn{k}", self.image, base.path, self.truth,
                                free + ["--search", "kdtree", "--knn", str(k)], self.npix)
            self.add(make_row("knn", str(k), base, r, agreement(r)))
        kd_roi = tools.inversion("free_kdtree_roi", self.image, base.path, self.truth,
                                 free + ["--search", "kdtree", "--roi", roi_arg], w * h)
        default_knn = (kd_roi.summary.get("search") or {}).get("knn", "?")  # invert's default --knn
        self.add(make_row("search", f"kdtree k={default_knn} roi {w}x{h}", base, kd_roi,
                          agreement_fraction(kd_roi.node_index, reference)))
        certified_roi = tools.inversion("free_certified_roi", self.image, base.path, self.truth,
                                        free + ["--roi", roi_arg], w * h)
        method = (certified_roi.summary.get("search") or {}).get("method", "?")  # invert's default --search
        self.add(make_row("search", f"{method} (default) roi {w}x{h}", base, certified_roi,
                          agreement_fraction(certified_roi.node_index, reference)))
        self.add(make_row("search", f"exhaustive roi {w}x{h}", base, exhaustive, 1.0))
        for setting, extra in (("on", []), ("off", ["--no-colour-cache"])):
            r = tools.inversion(f"free_cache_{setting}", self.image, base.path, self.truth,
                                free + extra, self.npix)
            self.add(make_row("colour_cache", setting, base, r, agreement(r)))

    def free_coarse_families(self):
        """Coarse tables in free mode (gain = truth), without and with --refine: D is what free mode recovers."""
        for s in self.plan.free_d0_steps_nm:
            spec = TableSpec(d0_step_nm=s, theta_step_deg=FREE_COARSE_THETA_STEP_DEG)
            t = self.tools.table(spec)
            for family, extra in (("free_coarse", []), ("free_coarse_refined", ["--refine"])):
                r = self.tools.inversion(run_key("free", spec, extra), self.image, t.path, self.truth,
                                         self.free_mode() + extra, self.npix)
                self.add(make_row(family, fmt(s), t, r))

    def film_index_family(self):
        """A film less dense than the reference data: the same scene rendered with the film index
        scaled, inverted with the base table (reference index): plain, --d0-refine, --fit film-index."""
        film_scene = self.tools.scene(self.width, self.tools.seed, name=f"scene_film_index_{fmt(FILM_INDEX_SCALE)}",
                                      film_index_scale=FILM_INDEX_SCALE)
        settings = [("plain", ())]
        if self.plan.film_index_d0_refine:
            settings.append(("--d0-refine", ("--d0-method", "sweep", "--d0-refine")))
        settings.append(("--fit film-index", ("--fit", "film-index")))
        for setting, extra in settings:
            self.paper("film_index", setting, TableSpec(), extra, scene=film_scene)

    def theta_step_truth_family(self):
        """Table resolution alone: the θm-step tables with D0, α and gain fixed to the truth, so
        that the global fits do not limit the error; the finest is the noise floor in θm."""
        for st in self.plan.theta_steps_deg:
            spec = TableSpec(theta_step_deg=st)
            t = self.tools.table(spec)
            r = self.tools.inversion(f"truth_globals_{spec.name()}", self.image, t.path, self.truth,
                                     ["--mode", "paper", "--d0", fmt(SCENE_D0_NM), "--roughness",
                                      fmt(SCENE_ROUGHNESS), "--gain", fmt(self.truth_gain)], self.npix)
            self.add(make_row("theta_step_truth", fmt(st), t, r))

    def combined_family(self):
        """The combination of the coarsest steps that each reach the target (when every table family has one)."""
        coarsest = coarsest_per_family(self.rows, self.target_theta_deg)
        if all(f in coarsest for f in TABLE_FAMILIES):
            spec = TableSpec(d0_step_nm=float(coarsest["d0_step"]["setting"]),
                             theta_step_deg=float(coarsest["theta_step"]["setting"]),
                             alpha_step=float(coarsest["alpha_step"]["setting"]))
            setting = f"d0 {fmt(spec.d0_step_nm)} theta {fmt(spec.theta_step_deg)} alpha {fmt(spec.alpha_step)}"
            self.paper("combined", setting, spec)


def joint_fit_rows(tools, plan):
    """Family joint_fit: the joint global fit's validation matrix.

    Scenes of several tilt distributions, gains, noise, bit depths, D0, α and
    a second substrate (``plan.joint_fit_scenes``, keys of ``JOINT_SCENES``),
    each inverted on ``JOINT_TABLE`` (made with the scene's substrate) three
    ways: (a) the joint fit (the default, ``--d0-method joint``), (b) the
    paper's sweep (``--d0-method sweep``) and (c) the true globals given (the
    floor). Returns one row per scene.
    """
    rows = []
    for name in plan.joint_fit_scenes:
        js = JOINT_SCENES[name]
        spec = replace(JOINT_TABLE, substrate=js.substrate)
        t = tools.table(spec)
        sc = tools.scene(plan.joint_fit_size_px, tools.seed, name=f"scene_joint_{name}", noise_dn=js.noise_dn,
                         bits=js.bits, d0_nm=js.d0_nm, roughness=js.roughness, gain=js.gain, extra=js.scene_args())
        img, tru = sc / "image.png", sc / "truth.h5"
        attrs, maps = read_truth(tru, ("theta_m_deg", "mask"))
        true = tuple(float(attrs[k]) for k in ("d0_nm", "roughness", "gain"))
        n = int(np.prod(maps["theta_m_deg"].shape))
        saturated = float(np.mean(np.asarray(maps["mask"]) == 2))  # mask code 2: saturated
        prefix = f"joint_{name}_{spec.name()}"
        a = tools.inversion(f"{prefix}_joint", img, t.path, tru, ["--mode", "paper", "--d0-method", "joint"], n)
        b = tools.inversion(f"{prefix}_sweep", img, t.path, tru, ["--mode", "paper", "--d0-method", "sweep"], n)
        c = tools.inversion(f"{prefix}_truth_globals", img, t.path, tru,
                            ["--mode", "paper", "--d0", fmt(true[0]), "--roughness", fmt(true[1]),
                             "--gain", fmt(true[2])], n)
        r = joint_row(name, t, a, b, c, true)
        r["saturated_fraction"] = saturated
        rows.append(r)
        progress(f"  {'joint_fit':<21} {name:<24} truth {fmt(true[0])}/{fmt(true[1])}/{fmt(true[2])}: joint "
                 f"{r['joint_d0_nm']:.2f}/{r['joint_roughness']:.2f}/{r['joint_gain']:.4f} theta RMS "
                 f"{r['theta_rms_deg']:.4f}, sweep {r['sweep_d0_nm']:g}/{r['sweep_roughness']:g}/"
                 f"{r['sweep_gain']:.4f} {r['sweep_theta_rms_deg']:.4f}, floor {r['floor_theta_rms_deg']:.4f} deg; "
                 f"targets {'met' if r['joint_meets_targets'] else 'MISSED'}; fit "
                 f"{r['joint_fit_s'] or float('nan'):.2f} s")
    return rows
