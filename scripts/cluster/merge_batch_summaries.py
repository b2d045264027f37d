#!/usr/bin/python3
"""Merge the batch summaries of chunked ``invert --images`` runs into one, checked against the whole list.

``scripts/cluster/merge_batch_summaries.py --list LIST --out DIR CHUNK_DIR...``
reads each ``CHUNK_DIR/batch_summary.json`` and ``batch_summary.csv``
(written by ``invert --images CHUNK_LIST --out CHUNK_DIR``) and writes
``DIR/batch_summary.csv`` and ``DIR/batch_summary.json`` in invert's batch
format (docs/file-formats.md, "Batch files"), one row per frame of LIST in
LIST's order, so that ``scripts/report --batch DIR`` and every reader of a
single batch's summary read the merged one:

- every frame of the chunks is matched to a frame of LIST by its files (the
  image and height map as real paths; relative paths in a chunk summary are
  taken from the working folder, as invert opened them): a frame that is not
  in LIST, a frame more often in the chunks than in LIST (duplicated), and a
  frame of LIST in no chunk (missing, named by ``LIST:LINE``) are errors;
- ``frame`` becomes the position in LIST, ``list_line`` its line there and
  ``folder`` the frame's folder relative to DIR (``chunk_000/t01``); every
  other CSV cell is copied as the chunk wrote it;
- the JSON's counts are recomputed, ``seconds`` and ``search_indices_built``
  are summed over the chunks (the chunks ran side by side: the sum is the
  work, not the wall time), ``schedule`` is the chunks' when they agree
  (else null), ``merged`` lists the chunks (folder, frames, command line,
  schedule, seconds) and ``command_line`` is this merge's.

Each ok frame keeps its ``run_id``, the run its folder holds; the merged
summary gets a run id of its own and is ``complete``.

Refused (one line on stderr, exit 1, nothing written): a missing or
unreadable summary (the chunk did not finish), a chunk whose summary is
incomplete (frames pending: interrupted) or whose ok rows' folders are not
the runs they name (``filmcolor_tools.run_folder``), another format or version,
chunks of another table or CSV header, a chunk run with ``--shared-globals``
(each chunk fitted its own shared globals: they are not one sample's fit),
the CSV and JSON of a chunk disagreeing about its frames, and the matching
errors above. Both files are written under temporary names and renamed into
place, the CSV first and the JSON last. Exit 0 when every frame succeeded, 4
when some failed (as invert), after printing one line.
"""

import csv
import json
import os
import secrets
import shlex
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent)]

from filmcolor_tools.cli import ArgumentParser, existing_folder  # noqa: E402
from filmcolor_tools.io import fail, read_csv, read_json, write_atomically, write_csv  # noqa: E402
from filmcolor_tools.run_folder import batch_folder_problem  # noqa: E402
from image_list import ListError, frame_key, read_image_list  # noqa: E402

BATCH_FORMAT, BATCH_FORMAT_VERSION = "filmcolor-batch-summary", 2
EXIT_SOME_FAILED = 4  # invert's exit code when some frames failed


def load_chunk(folder):
    """(JSON, CSV header, CSV rows by chunk-local frame) of one chunk folder, checked; fail otherwise."""
    folder = Path(folder)
    js_path, csv_path = folder / "batch_summary.json", folder / "batch_summary.csv"
    for p in (js_path, csv_path):
        if not p.exists():
            fail(f"{p} not found: that chunk did not finish (rerun it; expected invert --images ... --out {folder})")
    summary = read_json(js_path)
    if not isinstance(summary, dict):
        fail(f"{js_path}: holds {type(summary).__name__}, expected an object (an invert --images batch summary)")
    got = (summary.get("format"), summary.get("format_version"))
    if got != (BATCH_FORMAT, BATCH_FORMAT_VERSION):
        fail(f"{js_path}: format {got[0]!r} version {got[1]!r}, expected {BATCH_FORMAT!r} "
             f"version {BATCH_FORMAT_VERSION}")
    if summary.get("globals") == "shared" or summary.get("shared_globals"):
        fail(f"{js_path}: run with --shared-globals; each chunk fitted its own shared globals, which are not one "
             f"fit over the sample (run one batch, or per-frame globals in chunks)")
    if not isinstance(summary.get("frames"), list) or not summary["frames"]:
        fail(f"{js_path}: no 'frames' list (expected one entry per frame)")
    problem = batch_folder_problem(folder, summary)
    if problem:
        fail(problem)
    try:
        header, rows = read_csv(csv_path)
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        fail(f"{csv_path}: unreadable ({e})")
    by_frame = {r.get("frame"): r for r in rows}
    frames_js = [str(f.get("frame")) for f in summary["frames"]]
    if sorted(by_frame) != sorted(frames_js) or len(rows) != len(frames_js):
        fail(f"{csv_path}: frames {', '.join(r.get('frame') or '?' for r in rows)} differ from "
             f"{js_path}'s {', '.join(frames_js)}")
    return summary, header, by_frame


def match_frames(list_path, frames, chunks):
    """For each LIST frame, the (chunk index, chunk frame) that holds it; fail on unlisted, duplicated, missing."""
    slots = {}
    for i, f in enumerate(frames):
        slots.setdefault(frame_key(f.image, f.height), []).append(i)
    taken = [None] * len(frames)
    for c, (folder, summary, _, _) in enumerate(chunks):
        for fr in summary["frames"]:
            key = frame_key(fr.get("image"), fr.get("height_map"))
            free = [i for i in slots.get(key, []) if taken[i] is None]
            what = f"{Path(folder) / 'batch_summary.json'}: frame {fr.get('frame')} ({fr.get('image')}"
            what += f", {fr.get('height_map')})" if fr.get("height_map") else ")"
            if key not in slots:
                fail(f"{what} is not in {list_path}")
            if not free:
                earlier = taken[slots[key][-1]]
                fail(f"{what} is duplicated: {list_path} lists it {len(slots[key])} time(s), already merged from "
                     f"{chunks[earlier[0]][0]}")
            taken[free[0]] = (c, fr)
    missing = [frames[i] for i, t in enumerate(taken) if t is None]
    if missing:
        shown = ", ".join(f"{list_path}:{f.line} ({f.image})" for f in missing[:5])
        fail(f"{len(missing)} frame(s) of {list_path} in no chunk: {shown}{' …' if len(missing) > 5 else ''}")
    return taken


def check_same(chunks, what, get):
    """A value that must agree between the chunks (table, CSV header)."""
    values = {json.dumps(get(c), sort_keys=True) for c in chunks}
    if len(values) > 1:
        fail(f"the chunks differ in {what}: {' / '.join(sorted(values))} (expected one batch's chunks)")


def merged_summary(list_path, out, frames, chunks, taken, command_line):
    """The merged batch_summary.json (a dict) and the merged CSV rows."""
    first = chunks[0][1]
    rel = [os.path.relpath(folder, out) for folder, *_ in chunks]
    frames_out, rows_out = [], []
    for i, (f, (c, fr)) in enumerate(zip(frames, taken), start=1):
        folder = Path(rel[c], fr["folder"]).as_posix()
        frames_out.append({**fr, "frame": i, "list_line": f.line, "folder": folder})
        row = dict(chunks[c][3][str(fr["frame"])])
        row.update({"frame": str(i), "folder": folder})
        rows_out.append(row)
    schedules = {json.dumps(s.get("schedule"), sort_keys=True) for _, s, _, _ in chunks}
    n_failed = sum(1 for f in frames_out if f.get("status") != "ok")
    summary = {
        "format": BATCH_FORMAT, "format_version": BATCH_FORMAT_VERSION, "table": first.get("table"),
        "run_id": time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + secrets.token_hex(16),
        "resume_key": None, "complete": True, "frames_pending": 0,
        "out": str(out), "command_line": command_line, "globals": first.get("globals"),
        "frames_total": len(frames_out), "frames_ok": len(frames_out) - n_failed, "frames_failed": n_failed,
        "schedule": first.get("schedule") if len(schedules) == 1 else None,
        "search_indices_built": sum(int(s.get("search_indices_built") or 0) for _, s, _, _ in chunks),
        "seconds": {k: sum(float((s.get("seconds") or {}).get(k) or 0.0) for _, s, _, _ in chunks)
                    for k in ("read_table", "total")},
        "shared_globals": None,
        "merged": {"list": str(list_path), "seconds_are": "sums over the chunks",
                   "chunks": [{"folder": r, "frames": len(s["frames"]), "command_line": s.get("command_line"),
                               "schedule": s.get("schedule"), "seconds": s.get("seconds")}
                              for r, (_, s, _, _) in zip(rel, chunks)]},
        "frames": frames_out}
    return summary, rows_out


def main():
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--list", required=True, help="the whole image list the chunks were cut from")
    ap.add_argument("--out", required=True, type=existing_folder, help="folder for the merged batch_summary.*")
    ap.add_argument("chunks", nargs="+", type=existing_folder, help="the chunks' invert --out folders")
    a = ap.parse_args()
    try:
        frames = read_image_list(a.list)
    except ListError as e:
        fail(e)
    chunks = [(folder, *load_chunk(folder)) for folder in a.chunks]
    check_same(chunks, "table", lambda c: c[1].get("table"))
    check_same(chunks, "CSV header", lambda c: c[2])
    taken = match_frames(a.list, frames, chunks)
    command_line = shlex.join([sys.argv[0], *sys.argv[1:]])
    summary, rows = merged_summary(a.list, a.out, frames, chunks, taken, command_line)
    header = chunks[0][2]
    out = Path(a.out)
    write_csv(out / "batch_summary.csv", header, rows, lambda column, value: value)
    text = json.dumps(summary, indent=2, sort_keys=True) + "\n"
    write_atomically(out / "batch_summary.json", lambda tmp: tmp.write_text(text, encoding="utf-8"))
    print(f"merge_batch_summaries: {summary['frames_total']} frames ({summary['frames_failed']} failed) from "
          f"{len(chunks)} chunks into {out / 'batch_summary.csv'} and .json")
    sys.exit(EXIT_SOME_FAILED if summary["frames_failed"] else 0)


if __name__ == "__main__":
    main()
