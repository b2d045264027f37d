"""The design of the error-against-run-time study (``scripts/error_vs_runtime``): what is measured.

The CSV's columns, the families of settings, the scene's truth, the table axes
(:class:`TableSpec`), the full and quick plans (:class:`SweepPlan`), the
joint-fit validation matrix (:data:`JOINT_SCENES`) and its targets
(:func:`target_misses`). ``scripts/error_vs_runtime_check.py`` checks a CSV
against the same definitions. Standard library only.

Units: D0 and thickness in nm, θm in degrees, α (the lobe exponent) and the
gain g dimensionless, times in seconds.
"""

import math
from dataclasses import dataclass, field


# Family joint_fit only (empty elsewhere): the scene's true globals and
# saturated share of its pixels (lutgen scene's mask, natural or forced), the fitted
# globals of the joint fit (a) and of the sweep (b), θm RMS and run time of
# (b), θm RMS of the floor (c), the joint fit's intervals and flags (1 = true),
# the targets met by (a) and by (b) (1) or not (0), the joint fit's seconds.
JOINT_COLUMNS = [
    "true_d0_nm", "true_roughness", "true_gain", "saturated_fraction",
    "joint_d0_nm", "joint_roughness", "joint_gain",
    "sweep_d0_nm", "sweep_roughness", "sweep_gain", "sweep_theta_rms_deg", "sweep_invert_s",
    "floor_theta_rms_deg",
    "joint_d0_lo_nm", "joint_d0_hi_nm", "joint_roughness_lo", "joint_roughness_hi", "joint_gain_lo", "joint_gain_hi",
    "joint_d0_identifiable", "joint_roughness_identifiable", "joint_gain_identifiable", "joint_identifiable",
    "joint_d0_at_edge", "joint_roughness_at_edge", "joint_gain_at_bound", "joint_model_mismatch",
    "joint_meets_targets", "sweep_meets_targets", "joint_misses_reported",
    "joint_fit_s", "joint_coarse_s", "joint_local_s", "joint_profiles_s",
]
COLUMNS = [
    "family", "setting", "table_nodes", "table_file_bytes", "lutgen_s", "index_build_s", "invert_s",
    "mpx_per_s", "theta_rms_deg", "theta_p95_deg", "d_rms_nm", "mean_residual_de00", "noise_floor_de00",
    "agreement_exhaustive", "ambiguity_s", "ambiguous_fraction", "fitted_parameter",
] + JOINT_COLUMNS
TABLE_FAMILIES = ("theta_step", "d0_step", "alpha_step")
SEARCH_FAMILIES = ("knn", "search", "colour_cache")
FREE_TABLE_FAMILIES = ("free_coarse", "free_coarse_refined")
# The families every CSV has rows of (error_vs_runtime_check.py's check 2); the study writes
# theta_step_truth, theta_step_refined, theta_step_continuous and, when reached, combined too.
REQUIRED_FAMILIES = TABLE_FAMILIES + SEARCH_FAMILIES + FREE_TABLE_FAMILIES + ("film_index", "ambiguity", "joint_fit")
# Families not on the θm Pareto front: an ROI only, globals from the truth, another scene.
# joint_fit (other scenes, another table) is not drawn; the script prints its own table.
OFF_PARETO_FAMILIES = ("search", "theta_step_truth", "film_index", "joint_fit")

# Scene (truth) parameters; D0 and α must be nodes of every table axis.
SCENE_D0_NM = 118.0
SCENE_ROUGHNESS = 30.0
SCENE_GAIN = 0.8
SCENE_NOISE_DN = 1.0
SCENE_BITS = 8
FACET_LENGTH_NM = 200.0  # L of D = D0 + L tan θm (the tools' default)
# The second scene (family film_index): the same, film index N -> s N.
FILM_INDEX_SCALE = 0.95

# Base table axes.
D0_RANGE_NM = (108.0, 128.0)
THETA_HALF_RANGE_DEG = 10.5
ALPHA_RANGE = (20.0, 40.0)
BASE_D0_STEP_NM = 0.5
BASE_THETA_STEP_DEG = 0.1
BASE_ALPHA_STEP = 2.0
# The θm step of the free_coarse tables.
FREE_COARSE_THETA_STEP_DEG = 0.5
# A setting's timing repeats stop once its runs have taken this long in total (s).
REPEAT_BUDGET_S = 20.0

# Family joint_fit: the joint global fit's validation matrix.
# Facet-tilt distributions (lutgen scene options; the mixture's centre SD and
# the side SD are lutgen's defaults where not given).
JOINT_TILTS = {
    "peaked": ("--tilt-centre-weight", "1", "--tilt-centre-sd", "1"),
    "mixture": (),
    "uniform": ("--tilt-distribution", "uniform", "--tilt-uniform-max", "0"),
    "one-sided": ("--tilt-centre-weight", "0.3", "--tilt-side-mean", "6", "--tilt-side-sd", "2",
                  "--tilt-positive-fraction", "1"),
    "bimodal": ("--tilt-centre-weight", "0", "--tilt-side-mean", "5", "--tilt-side-sd", "1.5"),
}
JOINT_OTHER_SUBSTRATE = "Ti-Rakic1998-BB"
JOINT_SATURATE = 0.05  # --saturate at the high gain: this share of the brightest pixels past full scale
# The targets for the joint fit's globals and θm.
JOINT_D0_TOL_NM = 0.5
JOINT_ALPHA_REL_TOL, JOINT_ALPHA_ABS_TOL = 0.10, 2.0   # |Δα| <= max(10 % of α, 2)
JOINT_GAIN_REL_TOL = 0.01
JOINT_FLOOR_FACTOR, JOINT_FLOOR_ADD_DEG = 1.2, 0.01    # θm RMS <= 1.2 floor + 0.01°


@dataclass(frozen=True)
class JointScene:
    """One scene of family joint_fit; D0 and α are nodes of JOINT_TABLE (the floor run fixes them)."""

    tilt: str                # a key of JOINT_TILTS
    d0_nm: float
    roughness: float
    gain: float
    noise_dn: float = 1.0
    bits: int = 8
    saturate: float = 0.0    # lutgen scene --saturate
    substrate: str = None    # None: the tools' default; else scene and table use it

    def scene_args(self):
        extra = list(JOINT_TILTS[self.tilt])
        if self.saturate:
            extra += ["--saturate", fmt(self.saturate)]
        if self.substrate:
            extra += ["--substrate", self.substrate]
        return extra


# The design (a fractional cross, not the full product): every tilt family
# three times; across the rows gains 0.6-1.2 (--saturate at 1.2; a low gain
# brightens the image, so the g = 0.6 scenes saturate by themselves), noise
# 0-3 DN, 8 and 16 bits, D0 over the table including 3 nm from either end, α
# 6-60 and the other substrate (its own table). The quick plan: the three
# families that defeat the paper's sweep, with 16 bits and 3 DN, 2 DN at
# g = 0.7, and D0 3 nm from the edge with α 6 and g = 1.2 saturated.
JOINT_SCENES = {
    "peaked": JointScene("peaked", 118, 30, 0.8),
    "peaked-16bit-0dn": JointScene("peaked", 125, 40, 1.05, noise_dn=0, bits=16),
    "peaked-d0-137-a12": JointScene("peaked", 137, 12, 1.0, noise_dn=2),
    "mixture": JointScene("mixture", 118, 30, 0.8),
    "mixture-a56-g0.6": JointScene("mixture", 130, 56, 0.6),
    "mixture-BB": JointScene("mixture", 121, 24, 0.85, substrate=JOINT_OTHER_SUBSTRATE),
    "uniform-2dn-g0.7": JointScene("uniform", 112, 20, 0.7, noise_dn=2),
    "uniform-g1.2-sat": JointScene("uniform", 127.5, 8, 1.2, saturate=JOINT_SATURATE),
    "uniform-16bit-3dn-a50": JointScene("uniform", 106.5, 50, 0.9, noise_dn=3, bits=16),
    "one-sided": JointScene("one-sided", 118, 30, 0.9),
    "one-sided-16bit-3dn": JointScene("one-sided", 124, 40, 0.9, noise_dn=3, bits=16),
    "one-sided-d0-103-g0.6": JointScene("one-sided", 103, 16, 0.6, noise_dn=2),
    "bimodal": JointScene("bimodal", 118, 30, 0.8),
    "bimodal-d0-103-g1.2-sat": JointScene("bimodal", 103, 6, 1.2, noise_dn=3, saturate=JOINT_SATURATE),
    "bimodal-BB-16bit-a60": JointScene("bimodal", 133.5, 60, 1.0, noise_dn=0, bits=16,
                                       substrate=JOINT_OTHER_SUBSTRATE),
}
JOINT_QUICK_SCENES = ("one-sided-16bit-3dn", "uniform-2dn-g0.7", "bimodal-d0-103-g1.2-sat")


@dataclass
class SweepPlan:
    """Settings of one run of the study (full or quick)."""

    size_px: int
    theta_steps_deg: list
    d0_steps_nm: list
    alpha_steps: list
    knn: list
    roi_px: int
    repeats: int
    refined_theta_steps_deg: list      # theta_step_refined
    continuous_theta_steps_deg: list   # theta_step_continuous
    free_d0_steps_nm: list             # free_coarse, free_coarse_refined
    film_index_d0_refine: bool = True  # film_index: the --d0-refine row
    joint_fit_size_px: int = 256       # joint_fit: frame side of its scenes
    joint_fit_scenes: list = field(default_factory=list)  # joint_fit: names of JOINT_SCENES


FULL_PLAN = SweepPlan(size_px=512, theta_steps_deg=[1, 0.5, 0.2, 0.1, 0.05, 0.02],
                      d0_steps_nm=[5, 2.5, 1, 0.5, 0.25], alpha_steps=[10, 5, 2, 1],
                      knn=[1, 2, 4, 8, 16, 32, 64, 128], roi_px=24, repeats=5,
                      refined_theta_steps_deg=[1, 0.5, 0.2, 0.1, 0.05, 0.02],
                      continuous_theta_steps_deg=[1, 0.5, 0.2, 0.1], free_d0_steps_nm=[2, 1, 0.5],
                      joint_fit_size_px=256, joint_fit_scenes=list(JOINT_SCENES))
QUICK_PLAN = SweepPlan(size_px=96, theta_steps_deg=[1, 0.5, 0.2, 0.1, 0.05, 0.02],
                       d0_steps_nm=[5, 2.5, 1, 0.5], alpha_steps=[10, 5, 2],
                       knn=[1, 4, 8, 32], roi_px=12, repeats=1,
                       refined_theta_steps_deg=[1, 0.1], continuous_theta_steps_deg=[1, 0.1],
                       free_d0_steps_nm=[2, 1], joint_fit_size_px=128,
                       joint_fit_scenes=list(JOINT_QUICK_SCENES))


def fmt(v):
    """Format an axis number without float noise: 10.4, 0.05, 108."""
    return f"{round(float(v), 9):.10g}"


def as_float(v):
    """A finite float, or None (for None, '', NaN, inf and non-numbers)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


@dataclass(frozen=True)
class TableSpec:
    """Axes of one table: D0 step (nm), θm step (°), α step; D0 and α ranges; substrate (None: default)."""

    d0_step_nm: float = BASE_D0_STEP_NM
    theta_step_deg: float = BASE_THETA_STEP_DEG
    alpha_step: float = BASE_ALPHA_STEP
    d0_range_nm: tuple = D0_RANGE_NM
    alpha_range: tuple = ALPHA_RANGE
    substrate: str = None

    def axes(self):
        """The ``lutgen table`` axis specs ``start:end:step`` of D0, θm and α."""
        half = math.floor(THETA_HALF_RANGE_DEG / self.theta_step_deg + 1e-9) * self.theta_step_deg
        d0 = f"{fmt(self.d0_range_nm[0])}:{fmt(self.d0_range_nm[1])}:{fmt(self.d0_step_nm)}"
        theta = f"{fmt(-half)}:{fmt(half)}:{fmt(self.theta_step_deg)}"
        alpha = f"{fmt(self.alpha_range[0])}:{fmt(self.alpha_range[1])}:{fmt(self.alpha_step)}"
        return d0, theta, alpha

    def name(self):
        """A file-name stem that tells the axes apart: ``d0-0.5_th-0.1_a-2`` (+ ranges, substrate)."""
        n = f"d0-{fmt(self.d0_step_nm)}_th-{fmt(self.theta_step_deg)}_a-{fmt(self.alpha_step)}"
        if tuple(self.d0_range_nm) != D0_RANGE_NM or tuple(self.alpha_range) != ALPHA_RANGE:
            n += (f"_d0r-{fmt(self.d0_range_nm[0])}-{fmt(self.d0_range_nm[1])}"
                  f"_ar-{fmt(self.alpha_range[0])}-{fmt(self.alpha_range[1])}")
        if self.substrate:
            n += f"_sub-{self.substrate}"
        return n


# The joint_fit family's table (its other-material scenes: the same axes with their substrate).
JOINT_TABLE = TableSpec(d0_step_nm=0.5, theta_step_deg=0.1, alpha_step=2.0, d0_range_nm=(100.0, 140.0),
                        alpha_range=(4.0, 62.0))


def global_misses(truth, fitted, theta_rms, floor_rms):
    """The issue-10 targets a fit misses, as (name, text) pairs ([] = all met).

    truth, fitted: (D0 nm, α, g); theta_rms, floor_rms: θm RMS (°) of the fit
    and of the floor (the true globals given). Targets: |ΔD0| <= 0.5 nm,
    |Δα| <= max(10 % of α, 2), |Δg| / g <= 1 %, θm RMS <= 1.2 floor + 0.01°.
    Names: "d0", "roughness", "gain", "theta".
    """
    (d0, a, g), (fd0, fa, fg) = truth, fitted
    eps = 1e-9
    misses = []
    if fd0 is None or not abs(fd0 - d0) <= JOINT_D0_TOL_NM + eps:
        misses.append(("d0", f"D0 {fd0 - d0:+.3g} nm (tol {JOINT_D0_TOL_NM:g})" if fd0 is not None else "D0 missing"))
    tol_a = max(JOINT_ALPHA_REL_TOL * a, JOINT_ALPHA_ABS_TOL)
    if fa is None or not abs(fa - a) <= tol_a + eps:
        misses.append(("roughness", f"alpha {fa - a:+.3g} (tol {tol_a:g})" if fa is not None else "alpha missing"))
    if fg is None or not abs(fg / g - 1) <= JOINT_GAIN_REL_TOL + eps:
        misses.append(("gain", f"gain {100 * (fg / g - 1):+.2f} % (tol {100 * JOINT_GAIN_REL_TOL:g} %)"
                       if fg is not None else "gain missing"))
    limit = JOINT_FLOOR_FACTOR * floor_rms + JOINT_FLOOR_ADD_DEG
    if theta_rms is None or not theta_rms <= limit + eps:
        misses.append(("theta", f"theta_m RMS {theta_rms:.4f} deg > {limit:.4f} ({JOINT_FLOOR_FACTOR:g} x floor "
                                f"{floor_rms:.4f} + {JOINT_FLOOR_ADD_DEG:g})"
                       if theta_rms is not None else "theta_m RMS missing"))
    return misses


def target_misses(truth, fitted, theta_rms, floor_rms):
    """The texts of :func:`global_misses` ([] = all met)."""
    return [text for _, text in global_misses(truth, fitted, theta_rms, floor_rms)]


def misses_reported(v):
    """1 when the joint fit of parsed joint_fit row ``v`` misses a target but reports every miss, else 0.

    Reported: the θm target is met, and each global outside its tolerance
    has the truth inside its interval and is flagged — not identifiable
    (its own profile or the scene's flag), or its interval reaching the
    table's edge (the table, not the data, bounds it there). The issue's
    second "must show": a scene that cannot be pinned down is reported as
    such, with the interval showing it, not as a confident wrong number.
    """
    truth = (v["true_d0_nm"], v["true_roughness"], v["true_gain"])
    fitted = (v["joint_d0_nm"], v["joint_roughness"], v["joint_gain"])
    misses = global_misses(truth, fitted, v["theta_rms_deg"], v["floor_theta_rms_deg"])
    if not misses or any(name == "theta" for name, _ in misses):
        return 0
    edge = {"d0": "joint_d0_at_edge", "roughness": "joint_roughness_at_edge", "gain": "joint_gain_at_bound"}
    interval = {"d0": ("joint_d0_lo_nm", "joint_d0_hi_nm"), "roughness": ("joint_roughness_lo", "joint_roughness_hi"),
                "gain": ("joint_gain_lo", "joint_gain_hi")}
    true = {"d0": truth[0], "roughness": truth[1], "gain": truth[2]}
    for name, _ in misses:
        lo, hi = (v[c] for c in interval[name])
        flagged = v[f"joint_{name}_identifiable"] == 0 or v["joint_identifiable"] == 0 or v[edge[name]] == 1
        if not (flagged and lo <= true[name] <= hi):
            return 0
    return 1


def number_or_empty(v):
    """A CSV number: '' for None / NaN, an integer without a decimal point, else 6 significant digits."""
    if v is None:
        return ""
    v = float(v)
    if not math.isfinite(v):
        return ""
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return f"{v:.6g}"


def csv_cell(column, value):
    """A CSV cell of ``column``: ``family`` and ``setting`` as text, every other column a number."""
    return value if column in ("family", "setting") else number_or_empty(value)
