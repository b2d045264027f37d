#!/usr/bin/python3
"""Deterministic mutations of the JSON files the report's readers take: each is read cleanly or refused in one line.

The Python counterpart of the C++ replays (``tests/fuzz``, ``fuzz_replay_<target>``): a real ``invert`` run
folder and a real two-frame batch folder (``lutgen scene``, ``lutgen table``, ``invert``) are the seeds, and
``--mutations N`` mutations of each of their JSON files (``summary.json`` and ``run.json`` of the run,
``batch_summary.json`` of the batch, ``run.json`` of a frame) are fed, in process, to the readers that open
them: ``io.load_invert_output`` (and its ``run_folder_problem``), ``report_batch.load_batch_summary`` (and
``batch_folder_problem``) and the cluster merge's ``load_chunk``. Mutations come from ``random.Random`` seeded by
the file's name, so every clone runs the same inputs: a value anywhere in the document replaced by another type
or an edge number (null, a string, -1, 1e308, NaN, Infinity, [], {}, true, an array nested 200 deep), a key
removed, the text truncated, a byte flipped, a NUL or an invalid UTF-8 byte inserted.

A clean outcome is the reader returning, or ``SystemExit`` with a non-zero code after exactly one stderr line
(``filmcolor_tools.io.fail``). Anything else is a finding: another exception (a traceback for the user), a
zero exit, several lines. Exit 1 with the first findings and their inputs kept in the temporary folder.
"""

import contextlib
import copy
import io
import json
import random
import shutil
import sys
import tempfile
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE / "cluster")]

from filmcolor_tools.cli import ArgumentParser  # noqa: E402
from filmcolor_tools.runners import ToolError, built_tool, run_tool  # noqa: E402

EDGE_VALUES = [None, "x", -1, 1e308, float("nan"), float("inf"), [], {}, True, 0]


def deep_array(depth):
    v = 1
    for _ in range(depth):
        v = [v]
    return v


def paths_of(doc, prefix=()):
    """Every (path) to a value in a JSON document."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from paths_of(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:8]):  # the first few elements of long arrays
            yield from paths_of(v, prefix + (i,))


def set_at(doc, path, value, delete=False):
    if not path:
        return value
    target = doc
    for p in path[:-1]:
        target = target[p]
    if delete and isinstance(target, dict):
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return doc


def mutations(text, name, count):
    """`count` mutated texts of the JSON `text`, from a generator seeded by `name`."""
    rng = random.Random(name)
    doc = json.loads(text)
    paths = list(paths_of(doc))
    for _ in range(count):
        kind = rng.random()
        if kind < 0.7:
            path = rng.choice(paths)
            value = rng.choice(EDGE_VALUES + [deep_array(200)])
            mutated = set_at(copy.deepcopy(doc), path, value, delete=rng.random() < 0.25)
            yield json.dumps(mutated).encode()
        else:
            raw = bytearray(text.encode())
            pos = rng.randrange(len(raw))
            choice = rng.randrange(4)
            if choice == 0:
                raw = raw[:pos]
            elif choice == 1:
                raw[pos] ^= 1 << rng.randrange(8)
            elif choice == 2:
                raw[pos:pos] = b"\x00"
            else:
                raw[pos:pos] = b"\xff"
            yield bytes(raw)


REFUSED = [0]


def outcome(read):
    """None when `read()` returned or refused cleanly, else what went wrong."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            read()
    except SystemExit as e:
        lines = err.getvalue().strip().splitlines()
        if e.code in (0, None):
            return f"exit {e.code!r} for a refusal"
        if len(lines) != 1:
            return f"{len(lines)} stderr lines: {err.getvalue()[:300]!r}"
        REFUSED[0] += 1
        return None
    except Exception:  # noqa: BLE001 (every other exception is the finding)
        return "exception: " + traceback.format_exc().strip().splitlines()[-1][:300]
    return None


def make_seeds(a, tmp):
    for seed in (1, 2):
        run_tool([a.lutgen, "scene", "--out", tmp / f"s{seed}", "--width", "16", "--height", "16", "--seed",
                  str(seed), "--quiet"], "lutgen scene")
    run_tool([a.lutgen, "table", "--out", tmp / "t.h5", "--d0", "112:124:2", "--theta=-6:6:0.5", "--roughness",
              "20:40:10", "--quiet", "--step-check-pairs", "0"], "lutgen table")
    run_tool([a.invert, "--image", tmp / "s1/image.png", "--table", tmp / "t.h5", "--out", tmp / "run",
              "--quicklooks", "none", "--quiet", "--threads", "1"], "invert")
    (tmp / "list.txt").write_text("s1/image.png\ns2/image.png\n")
    run_tool([a.invert, "--images", tmp / "list.txt", "--table", tmp / "t.h5", "--out", tmp / "batch",
              "--quicklooks", "none", "--quiet", "--threads", "1"], "invert")


def main():
    ap = ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lutgen", default=str(built_tool("lutgen")), help="lutgen binary (default: %(default)s)")
    ap.add_argument("--invert", default=str(built_tool("invert")), help="invert binary (default: %(default)s)")
    ap.add_argument("--mutations", type=int, default=300, help="mutations per seed file (default: %(default)s)")
    a = ap.parse_args()
    from filmcolor_tools.io import load_invert_output
    from filmcolor_tools.report_batch import load_batch_summary
    from merge_batch_summaries import load_chunk

    tmp = Path(tempfile.mkdtemp(prefix="report_readers_fuzz."))
    findings = []
    try:
        make_seeds(a, tmp)
        frame = json.loads((tmp / "batch" / "batch_summary.json").read_text())["frames"][0]["folder"]
        # (seed folder, file in it, readers of that folder)
        seeds = [("run", "summary.json", [load_invert_output]),
                 ("run", "run.json", [load_invert_output]),
                 ("batch", "batch_summary.json", [load_batch_summary, load_chunk]),
                 ("batch", f"{frame}/run.json", [load_batch_summary, load_chunk])]
        runs = 0
        for folder, file, readers in seeds:
            original = (tmp / folder / file).read_text()
            work = tmp / f"work_{folder}"
            for n, data in enumerate(mutations(original, f"{folder}/{file}", a.mutations)):
                if work.exists():
                    shutil.rmtree(work)
                shutil.copytree(tmp / folder, work)
                (work / file).write_bytes(data)
                for read in readers:
                    runs += 1
                    problem = outcome(lambda: read(work))
                    if problem:
                        kept = tmp / f"finding_{len(findings)}_{Path(file).name}"
                        kept.write_bytes(data)
                        findings.append(f"{read.__name__} on {folder}/{file} mutation {n}: {problem} (input {kept})")
                if len(findings) >= 5:
                    break
            print(f"{folder}/{file}: {a.mutations} mutations")
    except ToolError as e:
        findings.append(str(e))
    for f in findings:
        print(f"report_readers_fuzz: {f}", file=sys.stderr)
    if findings:
        print(f"report_readers_fuzz: inputs kept in {tmp}", file=sys.stderr)
        sys.exit(1)
    shutil.rmtree(tmp)
    print(f"report_readers_fuzz: ok ({runs} reads, {REFUSED[0]} refused)")


if __name__ == "__main__":
    main()
