"""The full ``wmrctl bench``, on the local backend and on Dask, timed in one run.

Usage: ``python benchmarks/bench_bench.py [--budget 400] [--keep DIR] [--quick]
[--suite wmr-track-v2 [--seeds 0,1 --population 20] [--against reports/bench]]``.

Runs ``wmrctl bench`` (every registered controller, the shipped suite ``wmr-track-v1``, the
given budget) twice, one after the other: with ``--scheduler local`` (the default: a pool of
one process per core) and with ``--scheduler dask --workers 2`` (a Dask ``LocalCluster`` of two
process workers, one thread each, started and stopped by the command), compares the two output
folders file by file (they must be byte-identical), and writes the section ``bench`` of
``reports/benchmarks.md`` with both wall times, the ratio, the 1-minute load average before and
after each (the machine is shared), and whether the bytes agree. ``--keep DIR`` keeps the local
result in DIR (e.g. ``reports/bench-v1``, the committed result, which the byte comparison then
shows to be what the Dask backend gives too). ``--quick``: budget 20, for a check of the script.
Nothing here is a timed test; every number in the section comes from this run.

``--suite wmr-track-v2`` times the v2 bench the same way: with ``--seeds`` or
``--population`` (passed on to ``wmrctl bench``) a reduced one, written to the section
``bench-v2``; without them the full one at the suite's own caps (``--budget`` is then not
passed unless given), written to the section ``bench-v2-full`` with the command's own account
of where the time went (tuning and scoring, the tuning time of each track and controller).
``--against DIR`` compares the local result with a committed one (``reports/bench``) file by
file: every file the command writes must be the same bytes (the files of DIR the command does
not write, such as ``run.log``, are listed apart).
"""

from __future__ import annotations

import argparse
import filecmp
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from _sections import put_section  # noqa: E402


def run(args, out):
    """Run one ``wmrctl bench``; return (wall seconds, load before, load after)."""
    before = os.getloadavg()[0]
    start = time.perf_counter()
    cmd = [sys.executable, "-m", "wmrctl", "bench", "--out", out, "--force", *args.extra]
    if args.budget is not None:
        cmd += ["--budget", str(args.budget)]
    if args.suite:
        cmd += ["--suite", args.suite]
    if args.seeds:
        cmd += ["--seeds", args.seeds]
    if args.population:
        cmd += ["--population", args.population]
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        sys.exit(f"bench_bench: {' '.join(cmd)} failed ({done.returncode}): {done.stderr.strip()}")
    return wall, before, os.getloadavg()[0], done.stdout


def differing(a: Path, b: Path) -> list[str]:
    """Relative paths that differ between two folders (missing on one side counts)."""
    files_a = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    bad = sorted(str(p) for p in files_a ^ files_b)
    bad += sorted(str(p) for p in files_a & files_b if not filecmp.cmp(a / p, b / p, shallow=False))
    return bad


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", type=int, help="candidates per controller (v1: 400; a format-2 "
                   "suite: its own caps)")  # fmt: skip
    p.add_argument("--keep", help="keep the local result in this folder (e.g. reports/bench-v1)")
    p.add_argument("--quick", action="store_true", help="budget 20: a check of the script")
    p.add_argument("--suite", help="the suite (default wmrctl bench's, wmr-track-v1)")
    p.add_argument("--seeds", help="optimiser seeds of a format-2 suite, e.g. 0,1")
    p.add_argument("--population", help="candidates per generation (a format-2 suite's cap "
                   "must be at least its population)")  # fmt: skip
    p.add_argument("--against", help="a committed result to compare the local one with, file "
                   "by file (e.g. reports/bench)")  # fmt: skip
    args = p.parse_args()
    if args.quick:
        args.budget = 20
    suite = args.suite or "wmr-track-v1"
    full_v2 = suite != "wmr-track-v1" and not (args.seeds or args.population or args.quick)
    if args.budget is None and suite == "wmr-track-v1":
        args.budget = 400
    against = None
    if args.against:
        against = Path(args.against) if Path(args.against).is_absolute() else ROOT / args.against
        if not against.is_dir():
            sys.exit(f"bench_bench: --against {args.against}: no such folder")
    work = Path(tempfile.mkdtemp(prefix="bench_bench-"))
    rows = {}
    try:
        for name, extra in (("local", ["--scheduler", "local"]),
                            ("dask", ["--scheduler", "dask", "--workers", "2"])):  # fmt: skip
            args.extra = extra
            print(f"bench_bench: {name} ...", file=sys.stderr, flush=True)
            rows[name] = run(args, str(work / name))
            print(f"bench_bench: {name} {rows[name][0]:.0f} s", file=sys.stderr, flush=True)
            for line in rows[name][3].splitlines():  # the command's own account, kept
                if line.startswith(("wall time", "tuning time per")):
                    print(f"bench_bench: {name}: {line}", file=sys.stderr, flush=True)
            if name == "local" and args.keep:  # at once: a failing Dask run must not lose it
                keep = ROOT / args.keep if not Path(args.keep).is_absolute() else Path(args.keep)
                if keep.exists():
                    shutil.rmtree(keep)
                shutil.copytree(work / "local", keep)
        bad = differing(work / "local", work / "dask")
        if against is not None:
            versus = against_committed(work / "local", against)
        manifest = (work / "local" / "bench.toml").read_text(encoding="utf-8")
        board = (work / "local" / "leaderboard.csv").read_text(encoding="utf-8").splitlines()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    local, dask = rows["local"][0], rows["dask"][0]
    controllers = len(board) - 1
    same = "**byte-identical** (every file)" if not bad else f"**different**: {', '.join(bad)}"
    options = " ".join(
        f"--{k} {v}" for k, v in (("suite", args.suite), ("seeds", args.seeds),
                                  ("population", args.population), ("budget", args.budget),
                                  ("against", args.against)) if v
    )  # fmt: skip
    if suite == "wmr-track-v1":
        what = (f"suite wmr-track-v1, {controllers} controllers, budget {args.budget} candidate "
                "evaluations each, 32 cases per held-out family")  # fmt: skip
        title = f"The full bench: local vs Dask (budget {args.budget})"
    elif full_v2:
        what = (f"suite {suite}, both tracks, every controller of the suite, each at its own "
                "tuning cap, the suite's optimiser seeds: the committed bench")  # fmt: skip
        title = f"The full {suite} bench: local vs Dask"
    else:  # a v2 leaderboard has a row per track and controller
        what = (f"suite {suite}, both tracks, every controller, budget {args.budget} candidate "
                f"evaluations each, {options}: a reduced v2 bench")  # fmt: skip
        title = f"A reduced {suite} bench: local vs Dask (budget {args.budget})"
    if args.quick:
        title += " (quick check)"
    lines = [
        f"## {title}",
        "",
        f"Generated by `python benchmarks/bench_bench.py{' --quick' if args.quick else ''}"
        f"{' ' + options if options else ''}`"
        f" on {os.cpu_count()} cores, Python {platform.python_version()}: `wmrctl bench` "
        f"({what}) run twice, one after the other.",
        "",
        "| backend | wall time [s] | wall time [min] | load before → after |",
        "| --- | ---: | ---: | --- |",
        f"| `--scheduler local` (one process per core) | {local:.0f} | {local / 60:.1f} | "
        f"{rows['local'][1]:.2f} → {rows['local'][2]:.2f} |",
        f"| `--scheduler dask --workers 2` (LocalCluster, 1 thread each) | {dask:.0f} | "
        f"{dask / 60:.1f} | {rows['dask'][1]:.2f} → {rows['dask'][2]:.2f} |",
        "",
        f"Dask / local: {dask / local:.3f}. The two results are {same}.",
    ]
    if against is not None:
        lines += ["", versus]
    if suite != "wmr-track-v1":
        lines += ["", "Where the time went, as each command printed it:", ""]
        for name in ("local", "dask"):
            account = [ln for ln in rows[name][3].splitlines()
                       if ln.startswith(("wall time", "tuning time per"))]  # fmt: skip
            lines += [f"- {name}:"] + [f"  - {ln}" for ln in account]
    lines += ["", "Manifest of the run (`bench.toml`):", "", "```toml", manifest.strip(), "```"]
    text = "\n".join(lines)
    section = "bench" if suite == "wmr-track-v1" else "bench-v2-full" if full_v2 else "bench-v2"
    put_section(ROOT / "reports" / "benchmarks.md", section, text)
    print(text)


def against_committed(new: Path, committed: Path) -> str:
    """One paragraph: whether every file of ``new`` is the same bytes in ``committed``."""
    written = {p.relative_to(new) for p in new.rglob("*") if p.is_file()}
    kept = {p.relative_to(committed) for p in committed.rglob("*") if p.is_file()}
    missing = sorted(str(p) for p in written - kept)
    changed = sorted(str(p) for p in written & kept
                     if not filecmp.cmp(new / p, committed / p, shallow=False))  # fmt: skip
    extra = sorted(str(p) for p in kept - written)

    def names(paths, most=12):
        return ", ".join(paths[:most]) + (
            f" and {len(paths) - most} more" if len(paths) > most else ""
        )

    n_changed = len(changed)
    missing, changed, extra = (names(x) if x else "" for x in (missing, changed, extra))
    rel = committed.relative_to(ROOT) if committed.is_relative_to(ROOT) else committed
    if not missing and not changed:
        head = (f"Against the committed result `{rel}`: all {len(written)} files the command "
                "writes are **byte-identical**")  # fmt: skip
    else:
        head = (
            f"Against the committed result `{rel}`: **{n_changed} of {len(written)} files "
            f"differ** ({changed or 'none'}); not in it: {missing or 'none'}"
        )
    tail = (
        f"; the committed folder also holds {extra}, which the command does not write"
        if extra
        else ""
    )
    return head + tail + "."


if __name__ == "__main__":
    main()
