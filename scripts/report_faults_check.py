#!/usr/bin/python3
"""``scripts/report`` on corrupted copies of a real ``invert`` output: one line each, non-zero exit.

Renders a 24 x 24 scene (``lutgen scene``), tabulates it coarsely and inverts it
into a temporary folder, then copies that output and damages each copy in one
way: ``result.h5`` of another format, of a newer ``format_version``, a map of
another shape than the mask, an all-NaN answer map; ``summary.json`` edited
after the run (its size no longer the one ``run.json`` lists) or given another
run id (the folder mixes two runs); ``run.json`` removed (a commit cut short);
a batch summary with a string gain. Each copy must make ``scripts/report`` exit non-zero with exactly
one stderr line naming the file and the problem, and no traceback.
"""

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.io import _h5py, read_json  # noqa: E402
from filmcolor_tools.runners import PYTHON, ToolError, built_tool, run_tool  # noqa: E402


def make_run(a, tmp):
    """A real invert output in ``tmp/run`` (and its scene and table)."""
    run_tool([a.lutgen, "scene", "--out", tmp / "scene", "--width", "24", "--height", "24", "--d0", "118",
              "--roughness", "30", "--quiet"], "lutgen scene")
    run_tool([a.lutgen, "table", "--out", tmp / "t.h5", "--d0", "112:124:2", "--theta=-6:6:0.5", "--roughness",
              "20:40:10", "--quiet", "--step-check-pairs", "0"], "lutgen table")
    run_tool([a.invert, "--image", tmp / "scene/image.png", "--table", tmp / "t.h5", "--out", tmp / "run",
              "--quicklooks", "none", "--quiet"], "invert")


def damaged_copy(tmp, name, damage):
    """``tmp/NAME``: a copy of ``tmp/run`` with ``damage(h5py file)`` applied to its result.h5."""
    out = tmp / name
    shutil.copytree(tmp / "run", out)
    with _h5py().File(out / "result.h5", "r+") as f:
        damage(f)
    return out


def edited_copy(tmp, name, file, edit):
    """``tmp/NAME``: a copy of ``tmp/run`` whose ``file`` is edited as text (removed when ``edit`` is None)."""
    out = tmp / name
    shutil.copytree(tmp / "run", out)
    if edit is None:
        (out / file).unlink()
    else:
        (out / file).write_text(edit((out / file).read_text()))
    return out


def replace(f, name, data):
    del f[name]
    f[name] = data


def batch_copy(tmp):
    """A batch folder whose one frame's gain is a string."""
    out = tmp / "batch"
    out.mkdir()
    summary = {"format": "filmcolor-batch-summary", "format_version": 2, "complete": True,
               "frames": [{"frame": 1, "folder": "run", "image": "image.png", "status": "ok", "gain": "high",
                           "d0_nm": 118.0, "roughness": 30.0}]}
    import json
    (out / "batch_summary.json").write_text(json.dumps(summary))
    return out


def cases(tmp):
    """(what, report options, needles of the one line)."""
    r = "result.h5"
    mask_shape = read_mask_shape(tmp / "run" / r)
    yield ("another format", [damaged_copy(tmp, "format", lambda f: f.attrs.modify("format", "other-result"))],
           [str(tmp / "format" / r), "format 'other-result'", "filmcolor-result"])
    yield ("a newer version", [damaged_copy(tmp, "v99", lambda f: f.attrs.modify("format_version", 99.0))],
           [str(tmp / "v99" / r), "format_version 99", "up to 2"])
    yield ("a map of another shape",
           [damaged_copy(tmp, "shape", lambda f: replace(f, "thickness_nm", np.zeros((3, 5), np.float32)))],
           [str(tmp / "shape" / r), "'thickness_nm' has shape (3, 5)", f"mask's {mask_shape}"])
    yield ("all-NaN answers",
           [damaged_copy(tmp, "nan", lambda f: replace(f, "theta_m_deg", np.full(mask_shape, np.nan, np.float32)))],
           [str(tmp / "nan" / r), "'theta_m_deg' holds no finite value"])
    yield ("a file changed after its run", [edited_copy(tmp, "edited", "summary.json", lambda t: t.replace(
        '"mode"', '"mode" ', 1))], [str(tmp / "edited" / "summary.json"), "bytes, run.json says"])
    yield ("a file of another run", [edited_copy(tmp, "mixed", "summary.json", lambda t: t.replace(
        '"run_id": "', '"run_id": "0', 1))], [str(tmp / "mixed"), "of different runs"])
    yield ("a run.json nested 100 000 deep", [edited_copy(tmp, "deep", "run.json", lambda t: '{"a": ' + "[" * 100000 +
                                                           "]" * 100000 + "}")],
           [str(tmp / "deep" / "run.json"), "nested too deeply"])
    yield ("an uncommitted folder", [edited_copy(tmp, "uncommitted", "run.json", None)],
           [str(tmp / "uncommitted"), "no run.json", "did not finish committing"])
    yield ("a string gain", ["--batch", batch_copy(tmp)],
           [str(tmp / "batch" / "batch_summary.json"), "frame 1: 'gain' is 'high'", "expected a number or null"])


def read_mask_shape(path):
    with _h5py().File(path, "r") as f:
        return tuple(int(n) for n in f["mask"].shape)


def check(a, tmp):
    failures = []
    for what, options, needles in cases(tmp):
        p = subprocess.run([PYTHON, a.report, *map(str, options), "--lutgen", a.lutgen] if options[0] != "--batch"
                           else [PYTHON, a.report, *map(str, options)], capture_output=True, text=True)
        lines = p.stderr.strip().splitlines()
        problems = []
        if p.returncode == 0:
            problems.append("exit 0")
        if len(lines) != 1 or "Traceback" in p.stderr:
            problems.append(f"{len(lines)} stderr lines")
        problems += [f"no {n!r}" for n in needles if n not in p.stderr]
        print(f"{what}: {'ok' if not problems else 'FAILED'}")
        if problems:
            failures.append(f"{what}: {', '.join(problems)}; stderr {p.stderr.strip()!r}")
    summary = read_json(tmp / "run" / "summary.json")
    if "report" in summary:
        failures.append("the undamaged run's summary.json got a report block")
    return failures


def main():
    here = Path(__file__).resolve().parent
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lutgen", default=str(built_tool("lutgen")), help="lutgen binary (default: %(default)s)")
    ap.add_argument("--invert", default=str(built_tool("invert")), help="invert binary (default: %(default)s)")
    ap.add_argument("--report", default=str(here / "report"), help="scripts/report (default: %(default)s)")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="report_faults."))
    try:
        make_run(a, tmp)
        failures = check(a, tmp)
    except ToolError as e:
        failures = [str(e)]
    for e in failures:
        print(f"report_faults_check: {e}", file=sys.stderr)
    if failures:
        print(f"report_faults_check: outputs kept in {tmp}", file=sys.stderr)
        sys.exit(1)
    shutil.rmtree(tmp)
    print("report_faults_check: ok")


if __name__ == "__main__":
    main()
