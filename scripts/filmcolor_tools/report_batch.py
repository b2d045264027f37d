"""The batch page of ``scripts/report --batch DIR``: every frame of an ``invert --images`` run on one page.

:func:`write_batch_report` reads ``DIR/batch_summary.json`` (written by
``invert --images LIST --out DIR``, or merged from chunks by
``scripts/cluster/merge_batch_summaries.py``; format in
docs/file-formats.md, "Batch files") and writes ``DIR/batch_report.html``
(atomically, the figure embedded as a data URI, no network). A batch that
is not finished (rows pending: interrupted, or still running) or whose ok
rows' folders are not the runs the rows name is refused
(``run_folder.batch_folder_problem``). The page shows:

* the batch: table, command line, frames ok and failed, per-frame or shared
  globals, schedule and times; with ``--shared-globals`` the shared D0, α, g
  and their intervals; for a merged summary, its chunks;
* one row per frame in list order: its folder (a link to the frame's
  ``report.html`` when ``scripts/report`` has written one), image, status, D0,
  α and g each with its interval (an open end marked "open"), valid fraction,
  mean and median ΔE00 and time; a failed frame's row is marked failed and
  shows its error;
* one panel per global across frames, the intervals as bars (the shared value
  and interval as a line and band), failed frames marked on the frame axis.

Numbers are shown to 6 significant digits; each cell carries ``data-key``
(the ``batch_summary.csv`` column) and its row ``data-frame``, so a checker
can compare them with the JSON.
"""

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from .io import fail, read_json, write_text_atomically
from .run_folder import batch_folder_problem
from .plots import matplotlib, plt

BATCH_FORMAT, BATCH_FORMAT_VERSION = "filmcolor-batch-summary", 2
# The globals of a frame: (JSON key, CSV interval columns, label, unit).
GLOBALS = (("d0_nm", ("d0_lo_nm", "d0_hi_nm"), "D0", "nm"),
           ("roughness", ("roughness_lo", "roughness_hi"), "α", ""),
           ("gain", ("gain_lo", "gain_hi"), "gain g", ""))
PAGE_STYLE = ("body{font-family:sans-serif;max-width:1500px;margin:auto}table{border-collapse:collapse;"
              "font-size:90%}td,th{border:1px solid #ddd;padding:2px 6px}tr.failed{background:#fdd}"
              ".open{color:#a00;font-size:80%}img{max-width:100%;height:auto}")


def number(v):
    """A number as the page shows it: 6 significant digits; "—" for none."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    return f"{v:.6g}"


def load_batch_summary(folder):
    """``FOLDER/batch_summary.json``, checked for its format, version and frames (one-line fail otherwise)."""
    path = Path(folder) / "batch_summary.json"
    if not path.exists():
        fail(f"{path} not found (expected the --out folder of invert --images)")
    summary = read_json(path)
    if not isinstance(summary, dict):
        fail(f"{path}: holds {type(summary).__name__}, expected an object (an invert --images batch summary)")
    got = (summary.get("format"), summary.get("format_version"))
    if got != (BATCH_FORMAT, BATCH_FORMAT_VERSION):
        fail(f"{path}: format {got[0]!r} version {got[1]!r}, expected {BATCH_FORMAT!r} version {BATCH_FORMAT_VERSION}")
    if not isinstance(summary.get("frames"), list) or not summary["frames"]:
        fail(f"{path}: no 'frames' list (expected one entry per frame)")
    shown = [g[0] for g in GLOBALS]
    for n, frame in enumerate(summary["frames"], 1):
        check_numbers(path, f"frame {n}", frame,
                      shown + ["frame", "valid_fraction", "mean_delta_e00", "median_delta_e00", "seconds"])
    if summary.get("shared_globals") is not None:
        check_numbers(path, "shared_globals", summary["shared_globals"], shown)
    problem = batch_folder_problem(folder, summary)
    if problem:
        fail(problem)
    return summary


def is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_numbers(path, where, frame, keys):
    """Refuse (one line) a frame (or the shared globals) whose ``keys``, which the page shows, are not numbers."""
    if not isinstance(frame, dict):
        fail(f"{path}: {where} is {frame!r}, expected an object")
    for key in keys:
        v = frame.get(key)
        if v is not None and not is_number(v):
            fail(f"{path}: {where}: '{key}' is {v!r}, expected a number or null")
    intervals = frame.get("intervals")
    if intervals is not None and not isinstance(intervals, dict):
        fail(f"{path}: {where}: 'intervals' is {intervals!r}, expected an object or null")
    for key, iv in (intervals or {}).items():
        ends = iv.get("interval") if isinstance(iv, dict) else iv
        if ends is not None and not (isinstance(ends, list) and len(ends) == 2 and all(map(is_number, ends))):
            fail(f"{path}: {where}: the interval of '{key}' is {ends!r}, expected [lo, hi] numbers or null")


def interval_of(frame_or_shared, key):
    """(lo, hi, open_lo, open_hi) of a global's interval, or None."""
    iv = (frame_or_shared.get("intervals") or {}).get(key)
    if not isinstance(iv, dict) or not iv.get("interval"):
        return None  # load_batch_summary checked the ends are two numbers
    lo, hi = iv["interval"]
    ends_open = iv.get("interval_open")
    open_lo, open_hi = ends_open if isinstance(ends_open, list) and len(ends_open) == 2 else (False, False)
    return lo, hi, bool(open_lo), bool(open_hi)


def global_cell(frame, key, columns):
    """A global's cell: the value and its interval, each number in a ``data-key`` span."""
    value = f"<span data-key='{key}'>{number(frame.get(key))}</span>"
    iv = interval_of(frame, key)
    if iv is None:
        return value
    lo, hi, open_lo, open_hi = iv
    mark = "<span class='open'> open</span>"
    return (f"{value} [<span data-key='{columns[0]}'>{number(lo)}</span>{mark if open_lo else ''}, "
            f"<span data-key='{columns[1]}'>{number(hi)}</span>{mark if open_hi else ''}]")


def frame_row(folder, frame):
    """One frame's table row (``data-frame`` = its 1-based position in the list)."""
    esc = html.escape
    sub = str(frame.get("folder", ""))
    report = Path(folder) / sub / "report.html"
    link = (f"<a data-key='report' href='{esc(Path(sub, 'report.html').as_posix())}'>report</a>"
            if sub and report.exists() else "")
    ok = frame.get("status") == "ok"
    cells = [f"<td data-key='frame'>{frame.get('frame')}</td>",
             f"<td><span data-key='folder'>{esc(sub)}</span> {link}</td>",
             f"<td data-key='image'>{esc(str(frame.get('image')))}</td>",
             f"<td data-key='status'>{esc(str(frame.get('status')))}</td>"]
    if ok:
        cells += [f"<td>{global_cell(frame, key, cols)}</td>" for key, cols, _, _ in GLOBALS]
        cells += [f"<td data-key='{k}'>{number(frame.get(k))}</td>"
                  for k in ("valid_fraction", "mean_delta_e00", "median_delta_e00")]
    else:
        cells.append(f"<td colspan='6' data-key='error'>{esc(str(frame.get('error')))}</td>")
    cells.append(f"<td data-key='seconds'>{number(frame.get('seconds'))}</td>")
    return f"<tr data-frame='{frame.get('frame')}'{'' if ok else ' class=failed'}>{''.join(cells)}</tr>"


def plot_globals_across_frames(summary, **kwargs):
    """One panel per global with a value in any frame: value and interval bar per frame. Returns (fig, axes).

    Failed frames are marked × on the frame axis; with shared globals the
    shared value is a line and its interval a band.
    """
    frames = summary["frames"]
    shared = summary.get("shared_globals") or {}
    keys = [g for g in GLOBALS if any(f.get(g[0]) is not None for f in frames)]
    fig, axes = plt.subplots(max(1, len(keys)), 1, figsize=(9, 2.4 * max(1, len(keys))), sharex=True,
                             squeeze=False, **kwargs)
    axes = axes[:, 0]
    n = [f["frame"] for f in frames]
    for ax, (key, _, label, unit) in zip(axes, keys):
        ok = [f for f in frames if f.get(key) is not None]
        x = np.array([f["frame"] for f in ok], dtype=float)
        y = np.array([f[key] for f in ok], dtype=float)
        err = np.zeros((2, len(ok)))
        for i, f in enumerate(ok):
            iv = interval_of(f, key)
            if iv is not None:
                err[:, i] = (f[key] - iv[0], iv[1] - f[key])
        ax.errorbar(x, y, yerr=err, fmt="o", ms=4, capsize=3, color="C0", label="frame (interval)")
        if shared.get(key) is not None:
            ax.axhline(shared[key], color="C1", lw=1, label="shared")
            iv = interval_of(shared, key)
            if iv is not None:
                ax.axhspan(iv[0], iv[1], color="C1", alpha=0.2)
        failed = [f["frame"] for f in frames if f.get("status") != "ok"]
        if failed:
            ax.plot(failed, [ax.get_ylim()[0]] * len(failed), "x", color="C3", ms=8, clip_on=False, label="failed")
        ax.set_ylabel(f"{label} ({unit})" if unit else label)
        ax.legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("frame (position in the list)")
    axes[-1].xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    if n:
        axes[-1].set_xlim(min(n) - 0.5, max(n) + 0.5)
    fig.tight_layout()
    return fig, axes


def figure_png_b64(fig):
    """A figure as a base64 PNG (closed afterwards)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def batch_header(summary):
    """The batch's own numbers, as (label, value, data-key) rows."""
    sched = summary.get("schedule") or {}
    secs = summary.get("seconds") or {}
    rows = [("table", summary.get("table"), "table"), ("command line", summary.get("command_line"), "command_line"),
            ("frames", summary.get("frames_total"), "frames_total"), ("ok", summary.get("frames_ok"), "frames_ok"),
            ("failed", summary.get("frames_failed"), "frames_failed"),
            ("globals", summary.get("globals"), "globals"),
            ("frames at once × threads per frame",
             f"{sched.get('frames_at_once', '—')} × {sched.get('threads_per_frame', '—')}", "schedule"),
            ("reading the table (s)", number(secs.get("read_table")), "read_table_seconds"),
            ("whole batch (s)", number(secs.get("total")), "total_seconds")]
    merged = summary.get("merged")
    if merged:
        rows.append(("merged from", f"{len(merged.get('chunks', []))} chunks of {merged.get('list')} "
                                    f"(times summed over the chunks)", "merged"))
    return rows


def shared_block(summary):
    """The shared globals' table (``--shared-globals``), or ""."""
    shared = summary.get("shared_globals")
    if not shared:
        return ""
    rows = "".join(f"<tr><td>{label}</td><td data-shared='{key}'>{global_cell(shared, key, cols)}</td></tr>"
                   for key, cols, label, _ in GLOBALS if shared.get(key) is not None)
    return (f"<h2>Shared globals (--shared-globals: one fit over {number(shared.get('frames'))} frames, "
            f"{number(shared.get('sampled_pixels'))} sampled pixels)</h2><table id='shared'>{rows}</table>")


def batch_html(folder, summary):
    """The whole page."""
    esc = html.escape
    head = "".join(f"<tr><td>{esc(label)}</td><td data-key='{key}'>{esc(str(value))}</td></tr>"
                   for label, value, key in batch_header(summary))
    columns = ("frame", "folder", "image", "status", "D0 (nm) [interval]", "α [interval]", "gain g [interval]",
               "valid fraction", "mean ΔE00", "median ΔE00", "time (s)")
    rows = "".join(frame_row(folder, f) for f in summary["frames"])
    fig, _ = plot_globals_across_frames(summary)
    png = figure_png_b64(fig)
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>filmcolor batch report</title>"
            f"<style>{PAGE_STYLE}</style></head><body>"
            f"<h1>filmcolor batch report: {esc(str(Path(folder).resolve()))}</h1>"
            f"<table id='batch'>{head}</table>{shared_block(summary)}"
            f"<h2>Frames</h2><p>Each frame's folder links to its report where <code>scripts/report "
            f"{esc(str(folder))}/FOLDER</code> has written one. Intervals from each frame's joint-fit profiles "
            f"(none for a fixed global, the sweep, or shared globals).</p>"
            f"<table id='frames'><tr>{''.join(f'<th>{esc(c)}</th>' for c in columns)}</tr>{rows}</table>"
            f"<h2>Globals across frames</h2><img alt='globals across frames' src='data:image/png;base64,{png}'>"
            f"</body></html>")


def write_batch_report(folder):
    """``FOLDER/batch_report.html`` from ``FOLDER/batch_summary.json``; prints one line."""
    summary = load_batch_summary(folder)
    page = batch_html(folder, summary)
    out = Path(folder) / "batch_report.html"
    write_text_atomically(out, page)
    failed = sum(1 for f in summary["frames"] if f.get("status") != "ok")
    print(f"report: {out} ({len(summary['frames'])} frames, {failed} failed)")
