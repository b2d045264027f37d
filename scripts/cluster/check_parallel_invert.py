#!/usr/bin/python3
"""Check the chunked inversion (GNU parallel, the Slurm script's two modes) against one ``invert --images``.

``scripts/cluster/check_parallel_invert.py --lutgen L --invert I --table T``
renders four 48 × 48 ``lutgen scene`` frames (seeds 1–4, two with height
maps), lists them with relative paths, a comment and a blank line, and:

1. runs ``parallel_invert.sh -j 2 -t 1`` (two invert processes side by side,
   GNU parallel) and one ``invert --images`` of the same list;
2. compares the merged summary with the single run's: four frames in list
   order with the same list lines, images and height maps (as files), status,
   D0, α, g, their intervals and open ends, valid and region pixels, valid
   fraction, mean and median ΔE00, exactly (per-frame globals give the same
   bits whatever the process and thread split), every CSV cell but folder,
   paths and time, and each frame's ``result.h5`` θm and D maps bit for bit;
3. runs ``slurm_invert.sbatch`` outside Slurm as array tasks 0 and 1 of 2
   (``SLURM_ARRAY_TASK_ID``, ``SLURM_ARRAY_TASK_COUNT``,
   ``SLURM_CPUS_PER_TASK`` set by hand) and then with ``--merge``, and
   compares that merged summary with the single run's the same way;
4. checks that ``merge_batch_summaries.py`` refuses, with one line, a
   non-zero exit and nothing written: a chunk given twice (duplicated
   frames), a chunk left out (missing frames, named ``LIST:LINE``), a list
   without the chunks' frames, a chunk folder without a summary, an
   interrupted chunk (a pending row), a chunk whose frame folder holds
   another run than its row names; and that
   ``parallel_invert.sh`` refuses ``--shared-globals``;
5. runs ``scripts/report --batch`` on the merged folder (one row per frame).

The Slurm scheduler itself is not exercised (none on this machine). The
CTest ``cluster_parallel_invert``. Exits non-zero with one line per failure.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path[:0] = [str(HERE), str(HERE.parent)]

import h5py  # noqa: E402

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.io import read_csv  # noqa: E402
from filmcolor_tools.runners import PYTHON, ToolError, built_tool, run_tool  # noqa: E402
from image_list import frame_key  # noqa: E402

# What must be equal per frame between a merged summary and the single batch's (JSON keys).
SAME_KEYS = ("list_line", "status", "error", "globals", "mode", "d0_nm", "roughness", "gain", "intervals",
             "valid_pixels", "region_pixels", "valid_fraction", "mean_delta_e00", "median_delta_e00")
# CSV columns that differ by construction: where the frame's folder is, how its paths were written, its time.
CSV_DIFFERENT = {"folder", "image", "height_map", "seconds", "run_id"}
MAPS = ("theta_m_deg", "thickness_nm")


def make_frames(lutgen, tmp):
    """Four scenes and their list (relative paths, a comment, a blank line); returns the list's path."""
    frames = tmp / "frames"
    frames.mkdir()
    lines = ["# four 48 x 48 scenes"]
    for seed in (1, 2, 3, 4):
        s = frames / f"s{seed}"
        s.mkdir()
        run_tool([lutgen, "scene", "--out", s, "--width", "48", "--height", "48", "--seed", str(seed),
                  "--height-step", "0.01"], "lutgen scene")
        lines.append(f"s{seed}/image.png" + (f", s{seed}/height.tiff" if seed % 2 else ""))
        if seed == 2:
            lines.append("")
    listing = frames / "frames.txt"
    listing.write_text("\n".join(lines) + "\n")
    return listing


def compare_summaries(errors, tag, merged_dir, single_dir):
    """The merged summary against the single batch's (JSON, CSV, maps)."""
    merged = json.loads((merged_dir / "batch_summary.json").read_text())
    single = json.loads((single_dir / "batch_summary.json").read_text())
    if len(merged["frames"]) != len(single["frames"]):
        errors.append(f"{tag}: {len(merged['frames'])} frames merged, {len(single['frames'])} in the single run")
        return
    for key in ("frames_total", "frames_ok", "frames_failed", "globals", "table"):
        if merged.get(key) != single.get(key):
            errors.append(f"{tag}: {key} {merged.get(key)!r}, single run {single.get(key)!r}")
    cwd_single = Path.cwd()
    for m, s in zip(merged["frames"], single["frames"]):
        n = s["frame"]
        if m["frame"] != n:
            errors.append(f"{tag}: frame {m['frame']} where the single run has {n}")
        if frame_key(m["image"], m.get("height_map")) != frame_key(str(cwd_single / s["image"]), s.get("height_map")
                                                                   and str(cwd_single / s["height_map"])):
            errors.append(f"{tag}: frame {n}: files {m['image']}, {m.get('height_map')}; single run {s['image']}, "
                          f"{s.get('height_map')}")
        for key in SAME_KEYS:
            if m.get(key) != s.get(key):
                errors.append(f"{tag}: frame {n} {key}: merged {m.get(key)!r}, single run {s.get(key)!r}")
        with h5py.File(merged_dir / m["folder"] / "result.h5", "r") as a, \
                h5py.File(single_dir / s["folder"] / "result.h5", "r") as b:
            for name in MAPS:
                if a[name][()].tobytes() != b[name][()].tobytes():
                    errors.append(f"{tag}: frame {n}: {name} differs from the single run's")
    mh, mrows = read_csv(merged_dir / "batch_summary.csv")
    sh, srows = read_csv(single_dir / "batch_summary.csv")
    if mh != sh:
        errors.append(f"{tag}: CSV header {mh}, single run {sh}")
    for mr, sr in zip(mrows, srows):
        diff = [c for c in sh if c not in CSV_DIFFERENT and mr.get(c) != sr.get(c)]
        if diff:
            shown = ", ".join(f"{c} {mr.get(c)!r} vs {sr.get(c)!r}" for c in diff)
            errors.append(f"{tag}: CSV frame {sr['frame']}: {shown}")


def run(command, env=None):
    """A command's (exit code, stderr)."""
    p = subprocess.run([str(c) for c in command], capture_output=True, text=True, env=env)
    return p.returncode, p.stderr


def run_slurm_modes(errors, a, listing, out):
    """slurm_invert.sbatch as array tasks 0 and 1 of 2, then --merge, outside Slurm."""
    env = {**os.environ, "FILMCOLOR_ROOT": str(REPO), "FILMCOLOR_INVERT": a.invert, "SLURM_ARRAY_TASK_COUNT": "2",
           "SLURM_ARRAY_TASK_MIN": "0", "SLURM_ARRAY_TASK_MAX": "1", "SLURM_CPUS_PER_TASK": "1"}
    script = HERE / "slurm_invert.sbatch"
    for task in ("0", "1"):
        code, err = run(["bash", script, listing, a.table, out, "--quiet"], {**env, "SLURM_ARRAY_TASK_ID": task})
        if code != 0:
            errors.append(f"slurm task {task}: exit {code}: {' / '.join(err.strip().splitlines()[-2:])}")
            return False
    code, err = run(["bash", script, "--merge", listing, a.table, out], env)
    if code != 0:
        errors.append(f"slurm --merge: exit {code}: {err.strip()}")
        return False
    return True


def check_refusals(errors, a, tmp, listing, par):
    """Each bad merge: one line on stderr, a non-zero exit, no summary written; --shared-globals refused."""
    merge = HERE / "merge_batch_summaries.py"
    other_list = tmp / "frames" / "other.txt"
    other_list.write_text("s1/image.png, s1/height.tiff\n")
    (tmp / "empty_chunk").mkdir()

    def edited_chunk(name, edit):
        """A copy of chunk_001 whose batch_summary.json is edited by ``edit(summary)``."""
        chunk = tmp / name
        shutil.copytree(par / "chunk_001", chunk)
        summary = json.loads((chunk / "batch_summary.json").read_text())
        edit(summary)
        (chunk / "batch_summary.json").write_text(json.dumps(summary))
        return chunk

    def pending(summary):  # an interrupted chunk: its last frame not yet done
        summary["complete"] = False
        summary["frames"][-1]["status"] = "pending"

    def other_run(summary):  # a frame folder that another run has since written
        summary["frames"][0]["run_id"] = "0" + summary["frames"][0]["run_id"]

    cases = (("a chunk given twice", listing, [par / "chunk_000", par / "chunk_000", par / "chunk_001"], "duplicated"),
             ("a chunk left out", listing, [par / "chunk_000"], f"{listing}:"),
             ("another list", other_list, [par / "chunk_000", par / "chunk_001"], "is not in"),
             ("a chunk without a summary", listing, [par / "chunk_000", tmp / "empty_chunk"], "did not finish"),
             ("an interrupted chunk", listing, [par / "chunk_000", edited_chunk("pending_chunk", pending)],
              "the batch is incomplete"),
             ("a chunk whose frame folder holds another run", listing,
              [par / "chunk_000", edited_chunk("mixed_chunk", other_run)], "(the folder holds another run)"))
    for k, (what, lst, chunks, expect) in enumerate(cases):
        out = tmp / f"refused_{k}"
        out.mkdir()
        code, err = run([PYTHON, merge, "--list", lst, "--out", out, *chunks])
        lines = err.strip().splitlines()
        if code == 0 or len(lines) != 1 or expect not in lines[0] or any(out.iterdir()):
            errors.append(f"merge with {what}: exit {code}, stderr {err.strip()!r}, wrote {sorted(os.listdir(out))} "
                          f"(expected one line with '{expect}', nothing written)")
        else:
            print(f"refused, {what}: {lines[0]}")
    code, err = run([HERE / "parallel_invert.sh", "-j", "2", "--invert", a.invert, listing, a.table, tmp / "shared",
                     "--", "--shared-globals"])
    if code == 0 or len(err.strip().splitlines()) != 1 or (tmp / "shared").exists():
        errors.append(f"parallel_invert.sh --shared-globals: exit {code}, stderr {err.strip()!r}")


def main():
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lutgen", default=str(built_tool("lutgen")), help="lutgen binary (default: %(default)s)")
    ap.add_argument("--invert", default=str(built_tool("invert")), help="invert binary (default: %(default)s)")
    ap.add_argument("--table", required=True, help="the table (the CTest uses the build's fixture table)")
    a = ap.parse_args()
    a.lutgen, a.invert, a.table = (str(Path(p).resolve()) for p in (a.lutgen, a.invert, a.table))
    errors, times = [], {}
    tmp = Path(tempfile.mkdtemp(prefix="cluster_check."))
    os.chdir(tmp)
    t0 = time.time()
    try:
        listing = make_frames(a.lutgen, tmp)
        par, single, slurm = tmp / "parallel", tmp / "single", tmp / "slurm"
        times["scenes"] = time.time() - t0
        t = time.time()
        code, err = run([HERE / "parallel_invert.sh", "-j", "2", "-t", "1", "--invert", a.invert, listing, a.table,
                         par, "--", "--quiet"])
        times["parallel_invert.sh, 2 chunks x 1 thread"] = time.time() - t
        if code != 0:
            raise ToolError("parallel_invert.sh", [], code, err)
        t = time.time()
        run_tool([a.invert, "--images", listing.relative_to(tmp), "--table", a.table, "--out", single.name,
                  "--threads", "2", "--quiet"], "invert --images (single batch)")
        times["single invert --images, 2 threads"] = time.time() - t
        compare_summaries(errors, "GNU parallel", par, single)
        t = time.time()
        if run_slurm_modes(errors, a, listing, slurm):
            compare_summaries(errors, "Slurm script outside Slurm", slurm, single)
        times["Slurm script, 2 tasks one after the other and the merge"] = time.time() - t
        check_refusals(errors, a, tmp, listing, par)
        run_tool([PYTHON, REPO / "scripts" / "report", "--batch", par], "scripts/report --batch")
        rows = (par / "batch_report.html").read_text(encoding="utf-8").count("<tr data-frame=")
        if rows != 4:
            errors.append(f"scripts/report --batch on the merged folder: {rows} frame rows, expected 4")
    except ToolError as e:
        errors.append(str(e))
    times["total"] = time.time() - t0
    print("times: " + "; ".join(f"{k} {v:.1f} s" for k, v in times.items()))
    for e in errors:
        print(f"check_parallel_invert: {e}", file=sys.stderr)
    if errors:
        print(f"check_parallel_invert: files kept in {tmp}", file=sys.stderr)
        sys.exit(1)
    os.chdir("/")
    shutil.rmtree(tmp)
    print("check_parallel_invert: ok")


if __name__ == "__main__":
    main()
