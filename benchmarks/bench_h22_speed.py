"""Issue 22's command goals, the previous code and this one side by side in one run.

Goals (issue 22): ``wmrctl --help`` and ``wmrctl COMMAND --help`` < 0.5 s, ``wmrctl simulate``
≤ 2 s, ``wmrctl linearize`` ≤ 20 s, ``wmrctl report --quick`` ≤ 15 s and ``wmrctl report``
≤ 60 s (built-in scenario, default engine). Both packages are extracted with ``git archive``
(``--old``, default ``main``; ``--new``, default ``HEAD``) and run as the command a user runs
(``python -m wmrctl ...``, same interpreter and dependencies), old then new for each command,
so that the load of the shared machine falls on both alike; wall time and CPU time (user +
system of the command and its worker processes) of each, ``uptime`` before each.
The output folders of old and new are then compared file by file, byte for byte (PNG, GIF and
CSV included).

Prints Markdown; ``--write`` puts it into the ``h22-speed-table`` section of
``reports/benchmarks.md``.

Run: ``python benchmarks/bench_h22_speed.py [--old main] [--new HEAD] [--repeat 5]
[--skip report] [--write]``
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _sections import put_section  # noqa: E402
from bench_help import extract  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: (label, arguments, goal [s], writes an output folder, repeats)
COMMANDS = (
    ("wmrctl --help", ["--help"], 0.5, False, "repeat"),
    ("wmrctl compare --help", ["compare", "--help"], 0.5, False, "repeat"),
    ("wmrctl simulate --help", ["simulate", "--help"], 0.5, False, "repeat"),
    ("wmrctl simulate", ["simulate", "--out", "{out}", "--force", "--quiet"], 2.0, True, 1),
    ("wmrctl linearize", ["linearize", "--out", "{out}", "--force", "--quiet"], 20.0, True, 1),
    ("wmrctl report --quick", ["report", "--quick", "--out", "{out}", "--force", "--quiet"],
     15.0, True, 1),
    ("wmrctl report", ["report", "--out", "{out}", "--force", "--quiet"], 60.0, True, 1),
)  # fmt: skip


def uptime() -> str:
    out = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout
    return out.strip().split("load average:")[-1].strip()


def run_once(tree, args, out):
    """Wall and CPU seconds of one ``python -m wmrctl *args`` run from ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "wmrctl", *[a.format(out=out) for a in args]]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, env=env, cwd=tree)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # 3: a run that is not a result (the report's MuJoCo section without mujoco, say).
    if done.returncode not in (0, 3):
        raise RuntimeError(f"{cmd} failed ({done.returncode}): {done.stderr.decode()[-800:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def compare_folders(old: Path, new: Path):
    """``(identical file count, [files that differ or exist on one side only])``."""
    names = {p.relative_to(old) for p in old.rglob("*") if p.is_file()}
    names |= {p.relative_to(new) for p in new.rglob("*") if p.is_file()}
    same, differ = 0, []
    for name in sorted(names):
        a, b = old / name, new / name
        if a.is_file() and b.is_file() and a.read_bytes() == b.read_bytes():
            same += 1
        else:
            differ.append(str(name))
    return same, differ


def check_tree(tree):
    env = dict(os.environ, PYTHONPATH=str(tree))
    probe = [sys.executable, "-c", "import wmrctl; print(wmrctl.__file__)"]
    where = subprocess.run(probe, text=True, capture_output=True, env=env, cwd=tree).stdout
    assert Path(where.strip()).resolve().is_relative_to(Path(tree).resolve()), where


def measure(trees, work, repeat, skip):
    rows = []
    for label, args, goal, writes, times in COMMANDS:
        if label in {f"wmrctl {s}" for s in skip}:
            continue
        n = repeat if times == "repeat" else times
        found = {}
        if not writes:  # one warm-up each: the file cache, not the package, is what it warms
            for tree_label, tree in trees.items():
                run_once(tree, args, work / f"warm-{tree_label}")
        for tree_label, tree in trees.items():
            load = uptime()
            pairs = [run_once(tree, args, work / f"{tree_label}-{label}") for _ in range(n)]
            found[tree_label] = (pairs, load)
        verdict = ""
        if writes:
            same, differ = compare_folders(work / f"old-{label}", work / f"new-{label}")
            verdict = f"{same} files byte-identical" + (
                f"; differ: {', '.join(differ)}" if differ else ""
            )
        rows.append((label, goal, found, verdict))
        print(label, {k: v[0] for k, v in found.items()}, verdict, flush=True)
    return rows


def markdown(rows, old_rev, new_rev, command, start, end):
    lines = [
        "### Issue 22's command goals: the table of bench_h22_speed.py",
        "",
        f"Written by `{command}`: the package at `{old_rev}` (old) and at `{new_rev}` (new), "
        "each extracted with `git archive` and run as `python -m wmrctl ...` with the same "
        "interpreter and dependencies, old then new for each command (median of the repeats; "
        "wall, and CPU = user + system of the command and its workers; the 1-, 5-, 15-minute "
        "load before each). Output folders compared byte for byte (every file, PNG and GIF "
        f"included). Machine: {platform.machine()}, {os.cpu_count()} cores shared with "
        f"other jobs, Python {platform.python_version()}. Load at the start: {start}; at "
        f"the end: {end}.",
        "",
        "| command | old: wall [s] | CPU [s] | load | new: wall [s] | CPU [s] | load | goal "
        "| output |",
        "|---|---:|---:|---|---:|---:|---|---|---|",
    ]
    for label, goal, found, verdict in rows:
        (op, ol), (np_, nl) = found["old"], found["new"]
        ow, oc = statistics.median(p[0] for p in op), statistics.median(p[1] for p in op)
        nw, nc = statistics.median(p[0] for p in np_), statistics.median(p[1] for p in np_)
        sign = "<" if "help" in label else "≤"
        lines.append(
            f"| `{label}` ({len(op)}×) | {ow:.2f} | {oc:.2f} | {ol} | {nw:.2f} | {nc:.2f} "
            f"| {nl} | {sign} {goal:g} s | {verdict or '—'} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default="main", help="git revision of the old code")
    parser.add_argument("--new", default="HEAD", help="git revision of the new code")
    parser.add_argument("--repeat", type=int, default=5, help="repeats of the --help commands")
    parser.add_argument(
        "--skip", action="append", default=[],
        help="leave out `wmrctl SKIP` (repeatable; e.g. 'report', 'report --quick')",
    )  # fmt: skip
    parser.add_argument("--write", action="store_true", help="update reports/benchmarks.md")
    args = parser.parse_args(argv)
    command = "python benchmarks/bench_h22_speed.py " + " ".join(argv or sys.argv[1:])
    revs = {}
    for rev in (args.old, args.new):
        done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev],
                              capture_output=True, text=True, check=True)  # fmt: skip
        revs[rev] = done.stdout.strip()
    with tempfile.TemporaryDirectory(prefix="h22-speed-") as tmp:
        tmp = Path(tmp)
        trees = {}
        for label, rev in (("old", args.old), ("new", args.new)):
            (tmp / f"{label}-tree").mkdir()
            trees[label] = extract(rev, tmp / f"{label}-tree")
        for tree in trees.values():
            check_tree(tree)
        start = uptime()
        rows = measure(trees, tmp, args.repeat, args.skip)
        end = uptime()
    text = markdown(rows, revs[args.old], revs[args.new], command.strip(), start, end)
    print(text)
    if args.write:
        put_section(ROOT / "reports" / "benchmarks.md", "h22-speed-table", text)


if __name__ == "__main__":
    main()
