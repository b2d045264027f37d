"""The files the filmcolor scripts read and write, and their one-line error exit.

- :func:`fail`: a user-facing error, one line ``PROGRAM: error: MESSAGE`` on
  stderr and a non-zero exit (a bad file, a missing tool, a bad argument).
- :func:`load_invert_output`: an ``invert --out DIR`` folder, ``result.h5``
  (datasets and attributes) with ``summary.json``, checked on load (format,
  maps, and that the folder is one committed run: ``run_folder.py``).
- :func:`read_truth`: a ``lutgen scene`` truth (``truth.h5``).
- :func:`read_json`, :func:`read_csv`, :func:`write_csv`,
  :func:`write_atomically` (temporary name beside the target, then renamed into
  place with the permissions of a normal file), :func:`file_digest`,
  :func:`resolve_stored_path` (a path ``invert`` stored, found again) and
  :func:`table_facet_length_nm` (a ``lutgen table`` file's L).

h5py is imported only where an HDF5 file is read, so the CSV checkers run on a
Python without it.
"""

import csv
import hashlib
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from .run_folder import load_json_file

# The datasets every invert result.h5 has (a file without them is not an invert result).
RESULT_DATASETS = ("mask", "theta_m_deg", "pixel_xy", "thickness_nm", "delta_e00")
# The format of result.h5 this reader knows, and its newest version (docs/file-formats.md).
RESULT_FORMAT, RESULT_FORMAT_VERSION = "filmcolor-result", 2
# The maps the readers use: [height, width] or [height, width, k] over the inverted region, as the mask.
RESULT_MAPS = RESULT_DATASETS[1:] + ("height_nm", "tilt_deg", "ambiguity_gap_de00", "alternative_theta_m_deg",
                                     "alternative_thickness_nm", "grain_id", "node_index")
# Maps an invert result always answers at its valid pixels (invert writes no result without one).
ANSWER_MAPS = ("theta_m_deg", "thickness_nm", "delta_e00")


def program_name():
    """The running script's name (``report``, ``model_comparison``, ``report_check``, ...)."""
    return Path(sys.argv[0]).stem or "filmcolor_tools"


def fail(message, code=1):
    """Exit with one line ``PROGRAM: error: MESSAGE`` on stderr and exit status ``code``.

    A message of several lines (a tool's stderr) is joined into one with " / ".
    """
    text = " / ".join(line.strip() for line in str(message).splitlines() if line.strip())
    print(f"{program_name()}: error: {text}", file=sys.stderr)
    sys.exit(code)


def warn(message):
    """One line ``PROGRAM: warning: MESSAGE`` on stderr; the script carries on."""
    print(f"{program_name()}: warning: {message}", file=sys.stderr)


def _h5py():
    try:
        import h5py
    except ImportError:
        fail("missing dependency 'h5py' (Debian: apt-get install python3-h5py); nothing written", 3)
    return h5py


def _decoded(attrs):
    """HDF5 attributes as a dict, byte strings decoded."""
    return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in attrs.items()}


def read_json(path):
    """A JSON file, or a one-line :func:`fail` naming the file."""
    try:
        return load_json_file(path)
    except ValueError as e:
        fail(str(e))


@dataclass
class InvertOutput:
    """One ``invert --out`` folder.

    ``result``: the ``result.h5`` datasets by name (numpy arrays; the maps are
    [height, width] or [height, width, k] over the inverted region, row-major
    from its top-left pixel); ``attrs``: its attributes (strings decoded);
    ``summary``: ``summary.json``.
    """

    folder: Path
    result: dict
    attrs: dict
    summary: dict


def load_invert_output(folder):
    """Read ``FOLDER/result.h5`` and ``FOLDER/summary.json``; a missing file or dataset is a one-line fail."""
    folder = Path(folder)
    result_path, summary_path = folder / "result.h5", folder / "summary.json"
    for p in (result_path, summary_path):
        if not p.exists():
            fail(f"{p} not found (run invert --out {folder} first)")
    h5py = _h5py()
    result = {}
    try:
        with h5py.File(result_path, "r") as f:
            for k in f:
                result[k] = f[k][...]
            attrs = _decoded(f.attrs)
    except OSError as e:
        fail(f"{result_path}: unreadable ({e})")
    check_result_format(result_path, attrs)
    summary = read_json(summary_path)
    if not isinstance(summary, dict):
        fail(f"{summary_path}: holds {type(summary).__name__}, expected an object (an invert summary.json)")
    for k in RESULT_DATASETS:
        if k not in result:
            fail(f"{result_path}: no '{k}' dataset (not an invert result; expected {', '.join(RESULT_DATASETS)})")
    check_result_maps(result_path, result)
    from .run_folder import run_folder_problem
    problem = run_folder_problem(folder, {"result.h5": attrs.get("run_id"),
                                          "summary.json": summary.get("run_id")})
    if problem:
        fail(problem)
    return InvertOutput(folder=folder, result=result, attrs=attrs, summary=summary)


def check_result_format(path, attrs):
    """Refuse (one line) a result.h5 of another format or of a version newer than this reader knows."""
    fmt, version = attrs.get("format"), attrs.get("format_version")
    if fmt != RESULT_FORMAT:
        fail(f"{path}: format {fmt!r}, expected {RESULT_FORMAT!r} (an invert result.h5)")
    try:
        number = float(version)
    except (TypeError, ValueError):
        number = math.nan
    if not (1 <= number <= RESULT_FORMAT_VERSION):
        fail(f"{path}: format_version {version!r}, expected 1 .. {RESULT_FORMAT_VERSION} (a newer invert wrote it? "
             f"this reader knows versions up to {RESULT_FORMAT_VERSION})")


def check_result_maps(path, result):
    """Refuse (one line) maps of another shape than the mask and answer maps without one finite value."""
    import numpy as np  # as h5py, only where a result is read
    shape = result["mask"].shape
    if len(shape) != 2 or 0 in shape:
        fail(f"{path}: 'mask' has shape {shape}, expected [height, width]")
    for k in RESULT_MAPS:
        if k in result and (result[k].ndim not in (2, 3) or result[k].shape[:2] != shape):
            fail(f"{path}: '{k}' has shape {result[k].shape}, expected the mask's {shape} (x k)")
    for k in ANSWER_MAPS:
        values = result[k]
        if values.dtype.kind != "f" or not np.isfinite(values).any():
            fail(f"{path}: '{k}' holds no finite value, expected the answers at the valid pixels")


def read_truth(path, datasets=()):
    """A ``lutgen scene`` truth file: (attributes, {name: array} of the named datasets)."""
    h5py = _h5py()
    try:
        with h5py.File(path, "r") as f:
            missing = [k for k in datasets if k not in f]
            if missing:
                fail(f"{path}: no dataset {', '.join(missing)} (not a lutgen scene truth file)")
            return _decoded(f.attrs), {k: f[k][...] for k in datasets}
    except OSError as e:
        fail(f"{path}: unreadable ({e})")


def read_node_index(result_path):
    """The ``node_index`` map of an invert ``result.h5`` (int64 [height, width], -1 where masked)."""
    h5py = _h5py()
    import numpy as np
    with h5py.File(result_path, "r") as f:
        return np.asarray(f["node_index"][...], dtype=np.int64)


def table_facet_length_nm(path):
    """The facet length L (nm) a ``lutgen table`` file was made with, or None when unreadable."""
    h5py = _h5py()
    try:
        with h5py.File(path, "r") as f:
            return float(f.attrs["facet_length_nm"])
    except (OSError, KeyError, TypeError, ValueError):
        return None


def resolve_stored_path(stored, run_folder, override=None):
    """Find a file named in ``result.h5`` (``image``, ``height_map``, ``table``) again.

    ``override`` (a command-line path) wins when it exists. A relative stored
    path is tried against the working folder, ``RUN_FOLDER/..`` and
    ``RUN_FOLDER``, in that order. Returns the absolute path (the override as
    given), or None when no candidate exists.
    """
    if override:
        return Path(override) if Path(override).exists() else None
    if not stored:
        return None
    stored, run_folder = Path(stored), Path(run_folder)
    candidates = [stored] if stored.is_absolute() else [stored, run_folder / ".." / stored, run_folder / stored]
    for c in candidates:
        if c.exists():
            return c.resolve()
    return None


def file_digest(path):
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with Path(path).open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_atomically(path, write):
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    A reader sees the old file or the new one, never half of one. The file gets
    the permissions of a normally created file (0666 less the umask; mkstemp
    makes 0600). On any error the temporary file is removed.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.resolve().parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o666 & ~umask)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomically(path, text):
    """:func:`write_atomically` of a UTF-8 text."""
    write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def read_csv(path):
    """(header, rows) of a CSV file, each row a dict by column; OSError when unreadable."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def write_csv(path, columns, rows, cell, lineterminator="\n"):
    """Write ``rows`` (dicts) under the header ``columns`` atomically; ``cell(column, value)`` formats a value."""
    def write(tmp):
        with tmp.open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f, lineterminator=lineterminator)
            w.writerow(columns)
            for r in rows:
                w.writerow([cell(c, r[c]) for c in columns])
    write_atomically(path, write)
