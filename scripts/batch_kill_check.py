#!/usr/bin/python3
"""Kill ``invert`` at chosen points and check what its folders hold, that ``--resume`` finishes a batch, and the
readers' refusals.

Four 24 x 24 scenes (``lutgen scene``), a coarse table, and an uninterrupted batch of them as the reference. Then,
with the test hook ``FILMCOLOR_TEST_KILL_AT=POINT:N:SIGNAL`` (common/core/kill_point.h), which makes the process
send itself SIGNAL the N-th time it passes POINT:

- a batch killed by SIGKILL, SIGTERM and SIGINT after 1, 2 and 3 of its 4 frames, and one killed by SIGKILL in
  the middle of a frame's commit (between its renames) over an earlier complete batch: the process ends by that
  signal; the batch summary is complete = false with the finished frames ok and the rest pending, in list order;
  every ok row's folder is the run the row names (run.json of that run id, every file's size and CRC-32); after
  SIGTERM and SIGINT no temporary and no lock file is left (after SIGKILL the lock stays, and is stale);
  ``scripts/report --batch`` refuses the folder in one line; the frame whose commit was cut holds no run.json
  and ``scripts/report`` refuses it; then ``invert ... --resume`` keeps exactly the finished frames, runs the
  others, and leaves maps (bit for bit) and rows (every number) equal to the reference, which the report then
  accepts;
- the same with ``--shared-globals`` (killed after 2 frames; the resume fits the shared globals again and keeps
  the 2 frames, whose globals are the new fit's);
- a single run stopped by SIGINT and by SIGTERM with every output written under its temporary name (the
  quick-looks too) but nothing committed: it ends by that signal, and the earlier run's folder is byte for byte as
  it was, with no temporary and no lock;
- a single run killed by SIGKILL after its renames but before its run.json: the report refuses the folder ("no
  run.json"), and the next run into it replaces the dead run's lock and commits the folder whole;
- a resume under another command line, and a resume of a folder holding no batch, are refused;
- a finished batch whose frame folder was then overwritten by another run is refused by ``scripts/report --batch``.

Exit 0 when every check holds; else one line per failed check and the folders are kept.
"""

import json
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.io import _h5py  # noqa: E402
from filmcolor_tools.run_folder import manifest_problem  # noqa: E402
from filmcolor_tools.runners import PYTHON, ToolError, built_tool, run_tool  # noqa: E402

FRAMES = 4
MAPS = ("theta_m_deg", "thickness_nm", "delta_e00", "mask")
# Row keys that differ between runs by construction.
ROW_DIFFERENT = {"seconds", "run_id", "resumed"}


def make_inputs(a, tmp):
    """Four scenes, their list and a coarse table; returns (list path, table path)."""
    lines = []
    for seed in range(1, FRAMES + 1):
        run_tool([a.lutgen, "scene", "--out", tmp / f"s{seed}", "--width", "24", "--height", "24", "--d0", "118",
                  "--roughness", "30", "--seed", str(seed), "--quiet"], "lutgen scene")
        lines.append(f"s{seed}/image.png")
    listing = tmp / "frames.txt"
    listing.write_text("\n".join(lines) + "\n")
    run_tool([a.lutgen, "table", "--out", tmp / "t.h5", "--d0", "112:124:2", "--theta=-6:6:0.5", "--roughness",
              "20:40:10", "--quiet", "--step-check-pairs", "0"], "lutgen table")
    return listing, tmp / "t.h5"


class Checker:
    def __init__(self, a, tmp, listing, table):
        self.a, self.tmp, self.errors = a, tmp, []
        self.base = [a.invert, "--images", listing, "--table", table, "--quicklooks", "none", "--quiet",
                     "--frames-at-once", "1", "--threads", "1"]

    def fail(self, what):
        self.errors.append(what)
        print(f"  FAILED: {what}")

    def invert(self, out, *extra, kill=None):
        env = None
        if kill:
            import os
            env = {**os.environ, "FILMCOLOR_TEST_KILL_AT": kill}
        return subprocess.run([str(c) for c in [*self.base, "--out", out, *extra]], capture_output=True, text=True,
                              env=env)

    def report(self, *args):
        return subprocess.run([PYTHON, self.a.report, *map(str, args)], capture_output=True, text=True)

    def expect_refused(self, what, p, needle):
        lines = p.stderr.strip().splitlines()
        if p.returncode == 0 or len(lines) != 1 or needle not in p.stderr or "Traceback" in p.stderr:
            self.fail(f"{what}: expected one refusal line with {needle!r}, got exit {p.returncode}, "
                      f"stderr {p.stderr.strip()!r}")

    def check_interrupted(self, tag, out, done, signum):
        """The folder of a batch killed after `done` frames finished."""
        summary = json.loads((out / "batch_summary.json").read_text())
        statuses = [f["status"] for f in summary["frames"]]
        if summary.get("complete") is not False or statuses != ["ok"] * done + ["pending"] * (FRAMES - done):
            self.fail(f"{tag}: complete {summary.get('complete')!r}, statuses {statuses}, expected {done} ok then "
                      f"pending")
        if summary.get("frames_pending") != FRAMES - done:
            self.fail(f"{tag}: frames_pending {summary.get('frames_pending')!r}, expected {FRAMES - done}")
        csv_status = [line.split(",")[4] for line in (out / "batch_summary.csv").read_text().splitlines()[1:]]
        if csv_status != statuses:
            self.fail(f"{tag}: CSV statuses {csv_status} differ from the JSON's {statuses}")
        for f in summary["frames"][:done]:
            problem = manifest_problem(out / f["folder"], f["run_id"])
            if problem:
                self.fail(f"{tag}: frame {f['frame']}: {problem}")
        temporaries = sorted(str(p.relative_to(out)) for p in out.rglob("*.tmp.*"))
        lock = (out / "run.lock").exists()
        if signum != signal.SIGKILL and (temporaries or lock):
            self.fail(f"{tag}: left {temporaries} and lock {lock} after {signal.Signals(signum).name}")
        if signum == signal.SIGKILL and not lock:
            self.fail(f"{tag}: no run.lock after SIGKILL (expected it left behind, stale)")
        self.expect_refused(f"{tag}: report --batch", self.report("--batch", out), "the batch is incomplete")

    def check_resumed(self, tag, out, reference, kept, *extra):
        p = self.invert(out, "--resume", *extra)
        if p.returncode != 0:
            self.fail(f"{tag}: --resume exit {p.returncode}: {p.stderr.strip()!r}")
            return
        summary = json.loads((out / "batch_summary.json").read_text())
        ref = json.loads((reference / "batch_summary.json").read_text())
        resumed = [f["frame"] for f in summary["frames"] if f.get("resumed")]
        if resumed != list(range(1, kept + 1)):
            self.fail(f"{tag}: resumed frames {resumed}, expected 1..{kept}")
        if summary.get("complete") is not True or summary.get("frames_ok") != FRAMES:
            self.fail(f"{tag}: after --resume complete {summary.get('complete')!r}, ok {summary.get('frames_ok')!r}")
        for key in ("shared_globals", "homogeneity"):
            if json.dumps(summary.get(key), sort_keys=True, default=str) != json.dumps(ref.get(key), sort_keys=True,
                                                                                       default=str) \
                    and key != "shared_globals":
                self.fail(f"{tag}: {key} differs from the uninterrupted batch's")
        if (summary.get("shared_globals") is None) != (ref.get("shared_globals") is None) or (
                ref.get("shared_globals") and any(summary["shared_globals"][k] != ref["shared_globals"][k]
                                                  for k in ("d0_nm", "roughness", "gain"))):
            self.fail(f"{tag}: shared globals {summary.get('shared_globals') and summary['shared_globals']['d0_nm']}"
                      f" differ from the uninterrupted batch's")
        h5py = _h5py()
        for f, r in zip(summary["frames"], ref["frames"]):
            diff = [k for k in set(f) | set(r) if k not in ROW_DIFFERENT and f.get(k) != r.get(k)]
            if diff:
                self.fail(f"{tag}: frame {f['frame']}: {', '.join(f'{k} {f.get(k)!r} vs {r.get(k)!r}' for k in diff)}")
            with h5py.File(out / f["folder"] / "result.h5", "r") as x, \
                    h5py.File(reference / r["folder"] / "result.h5", "r") as y:
                for name in MAPS:
                    if x[name][()].tobytes() != y[name][()].tobytes():
                        self.fail(f"{tag}: frame {f['frame']}: {name} differs from the uninterrupted batch's")
        p = self.report("--batch", out)
        if p.returncode != 0:
            self.fail(f"{tag}: report --batch after --resume: exit {p.returncode}, {p.stderr.strip()!r}")

    def batch_kills(self, reference):
        for point, n, sig, done in (("batch_frame_done", 1, "KILL", 1), ("batch_frame_done", 2, "TERM", 2),
                                    ("batch_frame_done", 3, "INT", 3)):
            tag = f"batch killed by SIG{sig} after {n} frames"
            print(tag)
            out = self.tmp / f"kill_{sig}_{n}"
            signum = getattr(signal, f"SIG{sig}")
            p = self.invert(out, kill=f"{point}:{n}:{sig}")
            if p.returncode != -signum:
                self.fail(f"{tag}: exit {p.returncode}, expected death by SIG{sig}; {p.stderr.strip()!r}")
                continue
            self.check_interrupted(tag, out, done, signum)
            self.check_resumed(tag, out, reference, done)

    def commit_kill(self, reference):
        """SIGKILL between two renames of frame 2's commit, over an earlier complete batch."""
        tag = "batch killed by SIGKILL inside frame 2's commit"
        print(tag)
        out = self.tmp / "kill_commit"
        shutil.copytree(reference, out)
        # Renames: the first summary (csv, json) 1-2, frame 1 (summary.json, result.h5) 3-4, its summary 5-6,
        # frame 2's summary.json 7: killed there, before frame 2's result.h5.
        p = self.invert(out, kill="commit_rename:7:KILL")
        if p.returncode != -signal.SIGKILL:
            self.fail(f"{tag}: exit {p.returncode}, expected death by SIGKILL; {p.stderr.strip()!r}")
            return
        self.check_interrupted(tag, out, 1, signal.SIGKILL)
        frame2 = out / json.loads((out / "batch_summary.json").read_text())["frames"][1]["folder"]
        if (frame2 / "run.json").exists():
            self.fail(f"{tag}: {frame2} has a run.json although its commit was cut")
        self.expect_refused(f"{tag}: report of the cut frame", self.report(frame2, "--lutgen", self.a.lutgen),
                            "different runs")
        self.check_resumed(tag, out, reference, 1)

    def shared_kill(self):
        tag = "--shared-globals batch killed by SIGTERM after 2 frames"
        print(tag)
        reference = self.tmp / "ref_shared"
        p = self.invert(reference, "--shared-globals")
        if p.returncode != 0:
            self.fail(f"{tag}: the uninterrupted shared batch: exit {p.returncode}, {p.stderr.strip()!r}")
            return
        out = self.tmp / "kill_shared"
        p = self.invert(out, "--shared-globals", kill="batch_frame_done:2:TERM")
        if p.returncode != -signal.SIGTERM:
            self.fail(f"{tag}: exit {p.returncode}, expected death by SIGTERM; {p.stderr.strip()!r}")
            return
        self.check_interrupted(tag, out, 2, signal.SIGTERM)
        self.check_resumed(tag, out, reference, 2, "--shared-globals")

    def single_kill(self, reference):
        """One run killed by SIGKILL after all its renames, before run.json, over an earlier run's folder."""
        tag = "a single run killed by SIGKILL before its run.json"
        print(tag)
        frame1 = json.loads((reference / "batch_summary.json").read_text())["frames"][0]
        out = self.tmp / "single_kill"
        shutil.copytree(reference / frame1["folder"], out)
        single = [self.a.invert, "--image", frame1["image"], "--table", self.base[4], "--out", out, "--quicklooks",
                  "none", "--quiet", "--threads", "1"]
        import os
        p = subprocess.run([str(c) for c in single], capture_output=True, text=True,
                           env={**os.environ, "FILMCOLOR_TEST_KILL_AT": "before_manifest:1:KILL"})
        if p.returncode != -signal.SIGKILL:
            self.fail(f"{tag}: exit {p.returncode}, expected death by SIGKILL; {p.stderr.strip()!r}")
            return
        if (out / "run.json").exists() or not (out / "run.lock").exists():
            self.fail(f"{tag}: run.json {(out / 'run.json').exists()}, run.lock {(out / 'run.lock').exists()}; "
                      f"expected no run.json and the dead run's lock")
        self.expect_refused(f"{tag}: report", self.report(out, "--lutgen", self.a.lutgen), "no run.json")
        # The next run replaces the dead run's lock and commits the folder whole.
        p = subprocess.run([str(c) for c in single], capture_output=True, text=True)
        summary = json.loads((out / "summary.json").read_text())
        problem = manifest_problem(out, summary.get("run_id"))
        if p.returncode != 0 or problem or (out / "run.lock").exists():
            self.fail(f"{tag}: the next run: exit {p.returncode} ({p.stderr.strip()!r}), folder {problem}, lock "
                      f"{(out / 'run.lock').exists()}")

    def single_interrupts(self, reference):
        """SIGINT and SIGTERM alike: a run stopped with its outputs written but not committed leaves the earlier
        run's folder exactly as it was, and no temporary or lock."""
        frame1 = json.loads((reference / "batch_summary.json").read_text())["frames"][0]
        import os
        for sig in ("INT", "TERM"):
            tag = f"a single run stopped by SIG{sig} before its commit"
            print(tag)
            out = self.tmp / f"single_{sig}"
            shutil.copytree(reference / frame1["folder"], out)
            before = {p.name: p.read_bytes() for p in out.iterdir()}
            p = subprocess.run([str(c) for c in [self.a.invert, "--image", frame1["image"], "--table", self.base[4],
                                                 "--out", out, "--quicklooks", "all", "--quiet", "--threads", "1"]],
                               capture_output=True, text=True,
                               env={**os.environ, "FILMCOLOR_TEST_KILL_AT": f"before_commit:1:{sig}"})
            signum = getattr(signal, f"SIG{sig}")
            if p.returncode != -signum:
                self.fail(f"{tag}: exit {p.returncode}, expected death by SIG{sig}; {p.stderr.strip()!r}")
                continue
            after = {p.name: p.read_bytes() for p in out.iterdir()}
            if after != before:
                changed = sorted(set(before) ^ set(after) | {k for k in before if after.get(k) != before[k]})
                self.fail(f"{tag}: the earlier run's folder changed: {changed}")
            if manifest_problem(out, frame1["run_id"]):
                self.fail(f"{tag}: {manifest_problem(out, frame1['run_id'])}")

    def refusals(self, reference):
        print("refused resumes and a frame folder overwritten after its batch")
        out = self.tmp / "refusals"
        shutil.copytree(reference, out)
        self.expect_refused("a resume under another command line", self.invert(out, "--resume", "--max-de", "30"),
                            "was run with another command line")
        empty = self.tmp / "empty"
        empty.mkdir()
        self.expect_refused("a resume of a folder without a batch", self.invert(empty, "--resume"),
                            "there is no batch to resume")
        summary = json.loads((out / "batch_summary.json").read_text())
        frame1 = summary["frames"][0]
        run_tool([self.a.invert, "--image", frame1["image"], "--table", self.base[4], "--out", out / frame1["folder"],
                  "--quicklooks", "none", "--quiet"], "invert")
        self.expect_refused("a batch whose frame folder holds another run", self.report("--batch", out),
                            "the folder holds another run")


def main():
    here = Path(__file__).resolve().parent
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lutgen", default=str(built_tool("lutgen")), help="lutgen binary (default: %(default)s)")
    ap.add_argument("--invert", default=str(built_tool("invert")), help="invert binary (default: %(default)s)")
    ap.add_argument("--report", default=str(here / "report"), help="scripts/report (default: %(default)s)")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="batch_kill."))
    try:
        listing, table = make_inputs(a, tmp)
        c = Checker(a, tmp, listing, table)
        reference = tmp / "reference"
        p = c.invert(reference)
        if p.returncode != 0:
            raise ToolError(f"the uninterrupted batch: exit {p.returncode}: {p.stderr.strip()}")
        c.batch_kills(reference)
        c.commit_kill(reference)
        c.shared_kill()
        c.single_kill(reference)
        c.single_interrupts(reference)
        c.refusals(reference)
        errors = c.errors
    except ToolError as e:
        errors = [str(e)]
    for e in errors:
        print(f"batch_kill_check: {e}", file=sys.stderr)
    if errors:
        print(f"batch_kill_check: folders kept in {tmp}", file=sys.stderr)
        sys.exit(1)
    shutil.rmtree(tmp)
    print("batch_kill_check: ok")


if __name__ == "__main__":
    main()
