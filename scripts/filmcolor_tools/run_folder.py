"""Is a run's folder one run's, committed whole? The readers' check of ``run.json`` and the run ids.

``invert`` records one run id in every file it writes into a folder
(``summary.json`` key ``run_id``, ``result.h5`` attribute ``run_id``) and
commits the folder by removing the earlier ``run.json`` before its first
rename and writing its own, listing every file with its size and CRC-32,
after the last (docs/file-formats.md, "run.json"). So:

- :func:`run_folder_problem`: why a folder is not one committed run (its
  files record different run ids; they record one but there is no
  ``run.json``, i.e. the run was killed while committing; ``run.json`` is of
  another run; a listed file is missing, of another size, or, when
  ``check_crc``, of another CRC-32), or None. A folder whose files record no
  run id at all was written before run ids and is accepted as it is.
- :func:`batch_folder_problem`: why a batch folder (``invert --images``) is
  not a finished batch whose rows describe its frames' folders: the summary
  says it is incomplete (rows pending: the batch was interrupted), or an ok
  row's folder is not the run that row names.
"""

import json
import zlib
from pathlib import Path

MANIFEST, MANIFEST_FORMAT, MANIFEST_VERSION = "run.json", "filmcolor-run-manifest", 1


def file_crc32(path):
    """CRC-32 (zlib's) of a file, as 8 lower-case hexadecimal digits."""
    crc = 0
    with Path(path).open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            crc = zlib.crc32(block, crc)
    return f"{crc & 0xffffffff:08x}"


def load_json_file(path):
    """A JSON file's value; ValueError (a sentence naming the file) when it cannot be read or parsed."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: unreadable ({e})")
    except RecursionError:  # Python's parser recurses once per level of nesting
        raise ValueError(f"{path}: unreadable (nested too deeply for a filmcolor JSON file)")


def read_manifest(folder):
    """``FOLDER/run.json`` as a dict, None when absent; ValueError (a sentence) when it is not a manifest."""
    path = Path(folder) / MANIFEST
    if not path.exists():
        return None
    m = load_json_file(path)
    if not isinstance(m, dict) or (m.get("format"), m.get("format_version")) != (MANIFEST_FORMAT, MANIFEST_VERSION):
        raise ValueError(f"{path}: not a {MANIFEST_FORMAT} version {MANIFEST_VERSION} file")
    if not isinstance(m.get("run_id"), str) or not isinstance(m.get("files"), list):
        raise ValueError(f"{path}: no run_id or files list")
    return m


def manifest_problem(folder, run_id=None, check_crc=True):
    """Why FOLDER is not the committed run ``run_id`` (any run when None) by its ``run.json``, or None."""
    folder = Path(folder)
    try:
        m = read_manifest(folder)
    except ValueError as e:
        return str(e)
    if m is None:
        return (f"{folder}: no {MANIFEST}: the run that wrote it did not finish committing the folder (killed "
                f"while moving its files into place?); run it again")
    if run_id is not None and m["run_id"] != run_id:
        return f"{folder / MANIFEST}: of run {m['run_id']}, expected run {run_id} (the folder holds another run)"
    for entry in m["files"]:
        name = entry.get("name") if isinstance(entry, dict) else None
        if not isinstance(name, str) or "/" in name or name in ("", ".", ".."):
            return f"{folder / MANIFEST}: a file entry without a plain name ({entry!r})"
        p = folder / name
        if not p.exists():
            return f"{p}: missing, though {MANIFEST} lists it (the folder changed after its run)"
        size = p.stat().st_size
        if size != entry.get("bytes"):
            return f"{p}: {size} bytes, {MANIFEST} says {entry.get('bytes')} (another run's file, or changed since)"
        if check_crc and file_crc32(p) != entry.get("crc32"):
            return f"{p}: its CRC-32 differs from {MANIFEST}'s (another run's file, or changed since)"
    return None


def run_folder_problem(folder, recorded, check_crc=True):
    """Why FOLDER is not one committed run, or None.

    ``recorded``: {file name: the run id it records, or None} for the files
    the reader has opened (``{"result.h5": attrs.get("run_id"), "summary.json": summary.get("run_id")}``).
    """
    for name, rid in recorded.items():
        if rid is not None and not isinstance(rid, str):
            return f"{Path(folder) / name}: its run_id is {rid!r}, expected a string"
    ids = {name: rid for name, rid in recorded.items() if rid is not None}
    if not ids and not (Path(folder) / MANIFEST).exists():
        return None  # written before run ids
    distinct = sorted(set(ids.values()))
    if len(distinct) > 1:
        shown = ", ".join(f"{name} of run {rid}" for name, rid in sorted(ids.items()))
        return f"{folder}: its files are of different runs ({shown}): a run was interrupted while committing"
    missing = [name for name, rid in recorded.items() if rid is None]
    if ids and missing:
        return (f"{folder}: {', '.join(missing)} records no run id but {', '.join(sorted(ids))} records run "
                f"{distinct[0]}: the files are of different runs")
    return manifest_problem(folder, distinct[0] if distinct else None, check_crc)


def batch_folder_problem(folder, summary):
    """Why the batch folder FOLDER (its parsed ``batch_summary.json``) is not a finished, consistent batch, or None.

    Each ok row's folder must be the run the row names (its ``run.json`` of that run id, every listed file there
    with its size; the CRC-32s are left to the per-frame report, as they read every file).
    """
    path = Path(folder) / "batch_summary.json"
    if not isinstance(summary, dict) or not isinstance(summary.get("frames"), list):
        return f"{path}: not a batch summary (expected an object with a 'frames' list)"
    frames = summary["frames"]
    for n, f in enumerate(frames, 1):
        if not isinstance(f, dict):
            return f"{path}: frame {n} is {f!r}, expected an object"
    pending = [f for f in frames if isinstance(f, dict) and f.get("status") == "pending"]
    if summary.get("complete") is not True or pending:
        return (f"{path}: the batch is incomplete ({len(pending)} of {len(frames)} frames pending): it was "
                f"interrupted or is still running; finish it with the same invert command and --resume")
    for f in frames:
        if not isinstance(f, dict) or f.get("status") != "ok":
            continue
        sub = f.get("folder")
        if not isinstance(sub, str) or not isinstance(f.get("run_id"), str):
            return f"{path}: frame {f.get('frame')}: no folder or run_id (expected both for an ok frame)"
        problem = manifest_problem(Path(folder) / sub, f["run_id"], check_crc=False)
        if problem:
            return f"frame {f.get('frame')} of {path}: {problem}"
    return None


def amend_manifest(folder, names, write_text_atomically):
    """Record in ``FOLDER/run.json`` the new size and CRC-32 of the files ``names`` (a reader that adds to a
    run's file, as ``scripts/report`` adds its block to ``summary.json``, so that the folder still reads as its
    run). Nothing happens in a folder without a manifest (written before run ids)."""
    m = read_manifest(folder)
    if m is None:
        return
    for name in names:
        p = Path(folder) / name
        entry = {"name": name, "bytes": p.stat().st_size, "crc32": file_crc32(p)}
        for i, e in enumerate(m["files"]):
            if isinstance(e, dict) and e.get("name") == name:
                m["files"][i] = entry
                break
        else:
            m["files"].append(entry)
    write_text_atomically(Path(folder) / MANIFEST, json.dumps(m, indent=2) + "\n")
