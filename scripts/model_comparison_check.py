#!/usr/bin/python3
"""Check a CSV written by ``scripts/model_comparison`` (CI: the ``--quick`` run).

Usage::

    scripts/model_comparison_check.py DIR/model_comparison.csv

Checks, each failure printed with what was found and what was expected:

1. The header is exactly the columns ``scripts/model_comparison`` writes
   (``filmcolor_tools.hypotheses.MODEL_COMPARISON_COLUMNS``, with the
   hypotheses' names).
2. Four rows: each scene model (vgroove, grain) under each hypothesis
   ("V-groove (L > 0)" in paper mode with L > 0, "grain (L = 0)" in grain
   mode with L = 0), once.
3. Numbers parse: mean, median, noise floor, the three recovery errors and
   the seconds are finite and ≥ 0 (seconds > 0); the grain rows have a grain
   count ≥ 1.
4. The verdicts: on the vgroove scene the report favoured "V-groove (L > 0)",
   on the grain scene "grain (L = 0)" (the ``favoured`` column, the same on
   both rows of a scene); the favoured row's mean ΔE00 is below the other
   row's, and ``margin_de00`` is their difference (to 1e-4).

Exit status 0 when every check passes, 1 otherwise (one line per failure).
"""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.hypotheses import EXPECTED, GRAIN, MODEL_COMPARISON_COLUMNS, MODES, VGROOVE  # noqa: E402
from filmcolor_tools.io import read_csv  # noqa: E402

NUMBERS = ("mean_de00", "median_de00", "noise_floor_de00", "theta_rms_deg", "abs_theta_rms_deg", "d_rms_nm",
           "seconds", "margin_de00")
MARGIN_TOLERANCE = 1e-4  # margin_de00 against the difference of the two means (both printed to 6 digits)


def check(header, rows):
    """The failures of a model-comparison CSV (header and rows as read; empty = pass)."""
    fails = []
    if header != MODEL_COMPARISON_COLUMNS:
        return [f"header is {header}, expected exactly {MODEL_COMPARISON_COLUMNS}"]
    by = {}
    for r in rows:
        key = (r["scene_model"], r["hypothesis"])
        if key in by:
            fails.append(f"row {key} appears twice")
        by[key] = r
    for m in EXPECTED:
        for h in (VGROOVE, GRAIN):
            if (m, h) not in by:
                fails.append(f"no row for the {m} scene under {h}")
    if len(rows) != 4:
        fails.append(f"{len(rows)} rows, expected 4")
    if fails:
        return fails
    for (m, h), r in by.items():
        for c in NUMBERS:
            try:
                v = float(r[c])
                if not math.isfinite(v) or v < 0 or (c == "seconds" and v <= 0):
                    raise ValueError
                r[c] = v
            except ValueError:
                fails.append(f"{m}/{h}: {c} = '{r[c]}', expected a finite number >= 0")
        if r["mode"] != MODES[h]:
            fails.append(f"{m}/{h}: mode {r['mode']}, expected {MODES[h]}")
        try:
            L = float(r["facet_length_nm"])
            if (L > 0) != (h == VGROOVE):
                fails.append(f"{m}/{h}: facet length {L} does not match the hypothesis")
        except ValueError:
            fails.append(f"{m}/{h}: facet_length_nm '{r['facet_length_nm']}' is not a number")
        if h == GRAIN:
            try:
                if int(r["grains"]) < 1:
                    raise ValueError
            except ValueError:
                fails.append(f"{m}/{h}: grains '{r['grains']}', expected a count >= 1")
    if fails:
        return fails
    for m, want in EXPECTED.items():
        a, b = by[(m, VGROOVE)], by[(m, GRAIN)]
        if a["favoured"] != b["favoured"]:
            fails.append(f"{m} scene: favoured '{a['favoured']}' / '{b['favoured']}' differ between its rows")
        if a["favoured"] != want:
            fails.append(f"{m} scene: the report favoured '{a['favoured']}', expected '{want}'")
        win, lose = (a, b) if want == VGROOVE else (b, a)
        if not win["mean_de00"] < lose["mean_de00"]:
            fails.append(f"{m} scene: favoured {want} has mean ΔE00 {win['mean_de00']}, not below the other "
                         f"hypothesis's {lose['mean_de00']}")
        if abs(a["margin_de00"] - abs(a["mean_de00"] - b["mean_de00"])) > MARGIN_TOLERANCE:
            fails.append(f"{m} scene: margin {a['margin_de00']}, means differ by {abs(a['mean_de00'] - b['mean_de00'])}")
    return fails


def main():
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", help="a CSV written by scripts/model_comparison")
    path = ap.parse_args().csv
    try:
        header, rows = read_csv(path)
    except OSError as e:
        print(f"model_comparison_check: {path}: cannot read ({e})", file=sys.stderr)
        sys.exit(1)
    fails = check(header, rows)
    for e in fails:
        print(f"model_comparison_check: {e}", file=sys.stderr)
    if not fails:
        print(f"model_comparison_check: ok ({path}: " + "; ".join(
            f"{m} scene → {next(r['favoured'] for r in rows if r['scene_model'] == m)}" for m in EXPECTED) + ")")
    sys.exit(1 if fails else 0)


if __name__ == "__main__":
    main()
