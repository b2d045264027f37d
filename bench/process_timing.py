"""Whole-process timing shared by the bench scripts: run a command and time it, and invert's stage lines."""
import os
import subprocess
import sys
import time


def run(cmd, who):
    """Run ``cmd``; (wall seconds, stderr).  A failure exits with one line naming ``who`` and the command."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{who}: {' '.join(cmd)} failed: {p.stderr.strip().splitlines()[-1:]}")
    return time.perf_counter() - t0, p.stderr


def stage_seconds(stderr):
    """invert's 'invert: STAGE SECONDS s' lines as {stage: seconds}, a stage printed twice summed, in order."""
    out = {}
    for line in stderr.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[0] == "invert:" and parts[3] == "s":
            out[parts[1]] = out.get(parts[1], 0.0) + float(parts[2])
    return out


def write_report(path, lines):
    """Write the Markdown lines to ``path`` under a temporary name, renamed into place (a failed run keeps the old)."""
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(path + ".tmp", path)
