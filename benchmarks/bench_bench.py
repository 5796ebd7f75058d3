"""The full ``wmrctl bench``, on the local backend and on Dask, timed in one run.

Usage: ``python benchmarks/bench_bench.py [--budget 400] [--keep DIR] [--quick]
[--suite wmr-track-v2 --seeds 0,1 --population 20]``.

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

``--suite wmr-track-v2`` (with ``--seeds`` and ``--population``, passed on to ``wmrctl bench``)
times a reduced v2 bench the same way and writes the section ``bench-v2``: the backends' ratio
and byte identity on the v2 procedure (lock-step tunings, both tracks, MuJoCo), for the full
run's wall time to be read with.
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
    cmd = [sys.executable, "-m", "wmrctl", "bench", "--budget", str(args.budget), "--out", out,
           "--force", *args.extra]  # fmt: skip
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
    return wall, before, os.getloadavg()[0]


def differing(a: Path, b: Path) -> list[str]:
    """Relative paths that differ between two folders (missing on one side counts)."""
    files_a = {p.relative_to(a) for p in a.rglob("*") if p.is_file()}
    files_b = {p.relative_to(b) for p in b.rglob("*") if p.is_file()}
    bad = sorted(str(p) for p in files_a ^ files_b)
    bad += sorted(str(p) for p in files_a & files_b if not filecmp.cmp(a / p, b / p, shallow=False))
    return bad


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", type=int, default=400, help="candidates per controller (400)")
    p.add_argument("--keep", help="keep the local result in this folder (e.g. reports/bench-v1)")
    p.add_argument("--quick", action="store_true", help="budget 20: a check of the script")
    p.add_argument("--suite", help="the suite (default wmrctl bench's, wmr-track-v1)")
    p.add_argument("--seeds", help="optimiser seeds of a format-2 suite, e.g. 0,1")
    p.add_argument("--population", help="candidates per generation (a format-2 suite's cap "
                   "must be at least its population)")  # fmt: skip
    args = p.parse_args()
    if args.quick:
        args.budget = 20
    work = Path(tempfile.mkdtemp(prefix="bench_bench-"))
    rows = {}
    try:
        for name, extra in (("local", ["--scheduler", "local"]),
                            ("dask", ["--scheduler", "dask", "--workers", "2"])):  # fmt: skip
            args.extra = extra
            print(f"bench_bench: {name} ...", file=sys.stderr, flush=True)
            rows[name] = run(args, str(work / name))
            print(f"bench_bench: {name} {rows[name][0]:.0f} s", file=sys.stderr, flush=True)
        bad = differing(work / "local", work / "dask")
        if args.keep:
            keep = ROOT / args.keep if not Path(args.keep).is_absolute() else Path(args.keep)
            if keep.exists():
                shutil.rmtree(keep)
            shutil.copytree(work / "local", keep)
        manifest = (work / "local" / "bench.toml").read_text(encoding="utf-8")
        board = (work / "local" / "leaderboard.csv").read_text(encoding="utf-8").splitlines()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    local, dask = rows["local"][0], rows["dask"][0]
    controllers = len(board) - 1
    same = "**byte-identical** (every file)" if not bad else f"**different**: {', '.join(bad)}"
    suite = args.suite or "wmr-track-v1"
    options = " ".join(
        f"--{k} {v}" for k, v in (("suite", args.suite), ("seeds", args.seeds),
                                  ("population", args.population)) if v
    )  # fmt: skip
    if suite == "wmr-track-v1":
        what = (f"suite wmr-track-v1, {controllers} controllers, budget {args.budget} candidate "
                "evaluations each, 32 cases per held-out family")  # fmt: skip
    else:  # a v2 leaderboard has a row per track and controller
        what = (f"suite {suite}, both tracks, every controller, budget {args.budget} candidate "
                f"evaluations each, {options}: a reduced v2 bench")  # fmt: skip
    title = "The full bench" if suite == "wmr-track-v1" else f"A reduced {suite} bench"
    text = "\n".join(
        [
            f"## {title}: local vs Dask ({'quick check, ' if args.quick else ''}"
            f"budget {args.budget})",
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
            "",
            "Manifest of the run (`bench.toml`):",
            "",
            "```toml",
            manifest.strip(),
            "```",
        ]
    )
    section = "bench" if suite == "wmr-track-v1" else "bench-v2"
    put_section(ROOT / "reports" / "benchmarks.md", section, text)
    print(text)


if __name__ == "__main__":
    main()
