"""Command lines of the filmcolor scripts: argparse with one-line errors, validators, dependency check.

- :class:`ArgumentParser`: ``parser.error`` prints one line (``PROGRAM: error:
  MESSAGE (see --help)``) and exits 2, the same form as :func:`io.fail`.
- Argument types that refuse a bad value at parse time: :func:`region`,
  :func:`int_at_least`, :func:`float_at_least`, :func:`positive_float`,
  :func:`existing_folder`.
- :func:`require_executable`: a ``--lutgen`` / ``--invert`` path that is not
  an executable is a parser error naming the option.
- :func:`require_modules`: the plotting dependencies checked before anything
  heavy is imported; a missing one is one line with the Debian packages.

Standard library only, so that it can run before numpy is known to exist.
"""

import argparse
import importlib.util
import math
import os
from pathlib import Path

from .io import fail

DEBIAN_PACKAGES = {"numpy": "python3-numpy", "matplotlib": "python3-matplotlib", "h5py": "python3-h5py",
                   "PIL": "python3-pil"}


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line with exit status 2."""

    def error(self, message):
        fail(f"{message} (see --help)", 2)


def require_modules(*names, nothing_written="nothing written"):
    """Exit 3 with one line when a plotting dependency is not installed."""
    for name in names:
        if importlib.util.find_spec(name) is None:
            fail(f"missing plotting dependency '{name}' (Debian: apt-get install "
                 f"{' '.join(DEBIAN_PACKAGES.values())}); {nothing_written}", 3)


def require_executable(parser, option, path):
    """``path`` as given when it is an executable file, else a parser error naming ``--option``."""
    if not os.access(path, os.X_OK):
        parser.error(f"--{option} {path}: not an executable (build first: cmake --build build, or pass --{option})")
    return path


def region(text):
    """``x,y,w,h`` (image pixels, w and h > 0) as a tuple of ints."""
    try:
        x, y, w, h = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': expected x,y,w,h (four integers)") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"'{text}': expected x,y,w,h with positive w, h")
    return x, y, w, h


def int_at_least(minimum):
    """An argparse type: an integer >= ``minimum``."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}': expected an integer") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{v}: expected at least {minimum}")
        return v
    parse.__name__ = f"integer >= {minimum}"
    return parse


def float_at_least(minimum):
    """An argparse type: a finite number >= ``minimum``."""
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}': expected a number") from None
        if not math.isfinite(v) or v < minimum:
            raise argparse.ArgumentTypeError(f"{text}: expected a finite number >= {minimum:g}")
        return v
    parse.__name__ = f"number >= {minimum:g}"
    return parse


def positive_float(text):
    """An argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}': expected a number") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"{text}: expected a finite number > 0")
    return v


def existing_folder(text):
    """An argparse type: a path to an existing folder (kept as given)."""
    if not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text}: not a folder")
    return text
