"""Running the filmcolor tools (``lutgen``, ``invert``) and ``scripts/report`` as subprocesses.

- :func:`built_tool`: where ``cmake --build build`` puts a tool (the default of
  every ``--lutgen`` / ``--invert`` option).
- :func:`run_tool`: run one command, timed; a failure raises :class:`ToolError`
  whose text is one line: what failed, its exit status and the last line of its
  stderr (the tools end with their ``error:`` line).
- :func:`report_command` and :func:`run_side_by_side`: ``scripts/report`` runs
  are single-threaded (matplotlib), so the studies run several at once.
"""

import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# The interpreter of the reports the scripts start: Debian's python3, which has
# numpy, matplotlib, h5py and PIL (the one CTest runs the scripts with).
PYTHON = "/usr/bin/python3"


def built_tool(name):
    """``<repo>/build/NAME/NAME``: a tool as ``cmake --build build`` builds it."""
    return REPO / "build" / name / name


class ToolError(RuntimeError):
    """A command that could not be started or exited non-zero.

    ``str(error)`` is one line: ``WHAT failed (exit N): LAST STDERR LINE``;
    ``command`` holds the full command line.
    """

    def __init__(self, what, command, returncode=None, stderr="", reason=None):
        self.what, self.command, self.returncode = what, [str(c) for c in command], returncode
        self.stderr = stderr or ""
        if reason is None:
            last = (self.stderr.strip().splitlines() or [""])[-1].strip()
            reason = f"exit {returncode}" + (f": {last}" if last else "")
        super().__init__(f"{what} failed ({reason})")

    def command_line(self):
        return " ".join(self.command)


@dataclass
class ToolRun:
    """A finished command: its stdout and wall time (s)."""

    stdout: str
    seconds: float


def run_tool(command, what, cwd=None):
    """Run ``command`` (stdout and stderr captured); a ToolRun, or ToolError on failure."""
    command = [str(c) for c in command]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    except OSError as e:
        raise ToolError(what, command, reason=f"cannot run {command[0]}: {e.strerror or e}") from None
    seconds = time.perf_counter() - t0
    if p.returncode != 0:
        raise ToolError(what, command, p.returncode, p.stderr)
    return ToolRun(stdout=p.stdout, seconds=seconds)


def report_command(report, run_folder, lutgen, *options):
    """The command line of ``scripts/report RUN_FOLDER --lutgen LUTGEN [OPTIONS]``."""
    return [PYTHON, str(report), str(run_folder), "--lutgen", str(lutgen), *(str(o) for o in options)]


def run_side_by_side(jobs, width, cwd=None):
    """Run ``jobs`` ((what, command) pairs) at most ``width`` at a time.

    Yields (what, ToolError or None) in the jobs' order, each as soon as it and
    the jobs before it have finished; stdout is discarded, stderr kept for the
    error.
    """
    pending, running = list(jobs), []
    while pending or running:
        while pending and len(running) < max(1, width):
            what, command = pending.pop(0)
            command = [str(c) for c in command]
            try:
                p = subprocess.Popen(command, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            except OSError as e:
                running.append((what, command, None, ToolError(what, command, reason=f"cannot run {command[0]}: {e}")))
                continue
            running.append((what, command, p, None))
        what, command, p, error = running.pop(0)
        if p is not None:
            _, err = p.communicate()
            error = None if p.returncode == 0 else ToolError(what, command, p.returncode, err)
        yield what, error
