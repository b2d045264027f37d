"""The two hypotheses of the model comparison, as every script names them.

The paper's V-groove facets (a table with facet length L > 0: D = D0 + L tan θm)
against flat grains (L = 0: one thickness per grain, the tilt varying per
pixel). ``scripts/report --compare`` names each run's hypothesis from its
table's L, ``scripts/model_comparison`` tabulates both and expects each scene's
own hypothesis to win, and ``scripts/model_comparison_check.py`` checks the
CSV against :data:`MODEL_COMPARISON_COLUMNS` and :data:`EXPECTED`.

Standard library only (the checker needs nothing else).
"""

import re

from .io import resolve_stored_path, table_facet_length_nm

VGROOVE = "V-groove (L > 0)"
GRAIN = "grain (L = 0)"
# lutgen scene --model → the hypothesis that scene was rendered under.
EXPECTED = {"vgroove": VGROOVE, "grain": GRAIN}
# invert's mode under each hypothesis in the study.
MODES = {VGROOVE: "paper", GRAIN: "grain"}
# scripts/model_comparison's CSV: one row per scene × hypothesis.
MODEL_COMPARISON_COLUMNS = [
    "scene_model", "hypothesis", "mode", "facet_length_nm", "roughness", "mean_de00", "median_de00",
    "noise_floor_de00", "theta_rms_deg", "abs_theta_rms_deg", "d_rms_nm", "grains", "ambiguous_fraction",
    "seconds", "favoured", "margin_de00"]


def hypothesis_name(facet_length_nm):
    """The hypothesis a table of facet length L (nm; None = unknown) stands for."""
    if facet_length_nm is None:
        return "unknown L"
    return VGROOVE if facet_length_nm > 0 else GRAIN


def facet_length_nm(attrs, run_folder):
    """The facet length L (nm) of a run's table, or None when unknown.

    From result.h5's ``table_facet_length_nm`` attribute, else the table's
    config text stored in result.h5 (``facet-length=...``), else the table
    file's own ``facet_length_nm`` (its stored path resolved as
    :func:`io.resolve_stored_path` does).
    """
    v = attrs.get("table_facet_length_nm")
    if v is not None:
        try:
            return float(v)
        except (TypeError, ValueError):
            pass
    m = re.search(r"^facet-length=\"?([^\"\n]+)\"?\s*$", str(attrs.get("table_config", "")), re.M)
    if m:
        try:
            return float(m.group(1))
        except ValueError:
            pass
    table = resolve_stored_path(attrs.get("table", ""), run_folder)
    return None if table is None else table_facet_length_nm(table)
