"""``wmrctl compare`` / ``simulate`` / ``--help`` now and at a baseline revision, side by side.

Issue 22: ``wmrctl compare`` on the built-in scenario <= 3 s wall (first run after install
included), ``simulate`` <= 2 s, ``--help`` < 0.5 s. Both trees are extracted with ``git
archive`` (the package only, no bytecode yet) and run with the same interpreter and
dependencies, alternately (old, new, old, new, ...), so that the load of a shared machine falls
on both alike. The first ``compare`` of each tree is reported on its own: it compiles the
package's bytecode, as the first run after an install does (pip has compiled the dependencies'
already). Wall time and CPU time (user + system of the process and its workers) per command;
``uptime`` before and after.

A second part times the phases of one ``compare`` in one process of each tree: the imports, each
run on the python-control interconnect and on the direct loop (the interconnect's ratio to the
direct loop), the CSV files and the figures.

Prints Markdown; ``--write`` puts it into the ``compare-speed`` section of
``reports/benchmarks.md``.

Run: ``python benchmarks/bench_compare_speed.py [--baseline REV] [--repeat 3] [--write]``
"""

from __future__ import annotations

import argparse
import json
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
#: The start of this round (the ``integration`` branch before issue 22's compare work).
BASELINE = "1674a06"

COMMANDS = (
    ("wmrctl compare", ["compare", "--out", "{out}", "--force", "--quiet"]),
    ("wmrctl compare --workers 1", ["compare", "--out", "{out}", "--force", "--quiet",
                                    "--workers", "1"]),
    ("wmrctl simulate", ["simulate", "--out", "{out}", "--force", "--quiet"]),
    ("wmrctl compare --help", ["compare", "--help"]),
)  # fmt: skip

#: One compare, phase by phase, in one process (run with the tree on PYTHONPATH).
PHASES = r"""
import json, sys, tempfile, time
from pathlib import Path
t = {}
t0 = time.perf_counter()
from wmrctl.cli import common
from wmrctl.engines import simulate as S
import wmrctl.reporting.plots  # noqa: F401
t["imports (python-control, SciPy, matplotlib, wmrctl)"] = time.perf_counter() - t0
scenario = common.load(None)
names = __import__("wmrctl.registry", fromlist=["x"]).default_controllers()
results = []
for engine in ("interconnect", "direct"):
    for c in names:
        t0 = time.perf_counter()
        r = S.simulate(scenario, c, engine=engine)
        t[f"one run: {c}, {engine}"] = time.perf_counter() - t0
        if engine == "interconnect":
            results.append(r)
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    for r in results:
        path = Path(tmp) / f"timeseries_{r.controller}.csv"
        try:
            from wmrctl.core.csvfile import write_csv
        except ImportError:
            r.timeseries.to_csv(path, index=False, float_format="%.10g")
        else:
            write_csv(r.timeseries, path, float_format="%.10g")
    t["CSV: both time series"] = time.perf_counter() - t0
    from wmrctl.reporting import plots
    t0 = time.perf_counter()
    plots.save(plots.path_figure(results), Path(tmp) / "path.png")
    plots.save(plots.errors_figure(results), Path(tmp) / "errors.png")
    plots.save(plots.commands_figure(results), Path(tmp) / "commands.png")
    t["figures (3 PNG)"] = time.perf_counter() - t0
print(json.dumps(t))
"""


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime unavailable"


def run_once(tree, args, out):
    """Wall and CPU seconds of one ``python -m wmrctl *args`` run from ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, "-m", "wmrctl", *[a.format(out=out) for a in args]]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, env=env, cwd=tree)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"{cmd} failed: {done.stderr.decode()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def phases(tree):
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, "-c", PHASES], capture_output=True, text=True, env=env, cwd=tree,
        check=True,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def check_tree(tree):
    env = dict(os.environ, PYTHONPATH=str(tree))
    probe = [sys.executable, "-c", "import wmrctl; print(wmrctl.__file__)"]
    where = subprocess.run(probe, text=True, capture_output=True, env=env, cwd=tree).stdout
    assert Path(where.strip()).resolve().is_relative_to(Path(tree).resolve()), where


def measure(trees, repeat, work):
    """{tree label: {"first": (wall, cpu), command label: [(wall, cpu), ...]}}."""
    found = {label: {name: [] for name, _ in COMMANDS} for label in trees}
    for label, tree in trees.items():  # the first compare: no bytecode of the package yet
        found[label]["first"] = run_once(tree, COMMANDS[0][1], work / f"{label}-first")
    for _ in range(repeat):
        for name, args in COMMANDS:
            for label, tree in trees.items():
                found[label][name].append(run_once(tree, args, work / label))
    for label, tree in trees.items():
        found[label]["phases"] = phases(tree)
    return found


def _median(pairs, k):
    return statistics.median(p[k] for p in pairs)


def markdown(found, rev, repeat, load_before, load_after, command):
    old, new = found["baseline"], found["now"]
    lines = [
        "## `wmrctl compare` at interactive speed (issue 22)",
        "",
        f"Written by `{command}`: the package at `{rev}` (the start of this round) and now, "
        "each extracted with `git archive` and run with the same interpreter and "
        f"dependencies, alternately, {repeat} times per command (median; wall and CPU = "
        "user + system of the command and its workers). Machine: "
        f"{platform.machine()}, {os.cpu_count()} cores shared with other jobs, Python "
        f"{platform.python_version()}.",
        "",
        f"- `uptime` before: `{load_before}`",
        f"- `uptime` after: `{load_after}`",
        "",
        f"| command | at `{rev}`: wall [s] | CPU [s] | now: wall [s] | CPU [s] | goal |",
        "|---|---:|---:|---:|---:|---|",
        f"| first `wmrctl compare` (no bytecode of the package yet) | {old['first'][0]:.2f} "
        f"| {old['first'][1]:.2f} | {new['first'][0]:.2f} | {new['first'][1]:.2f} | ≤ 3 s |",
    ]
    goals = {"wmrctl compare": "≤ 3 s", "wmrctl simulate": "≤ 2 s",
             "wmrctl compare --help": "< 0.5 s", "wmrctl compare --workers 1": "—"}  # fmt: skip
    for name, _ in COMMANDS:
        o, n = old[name], new[name]
        lines.append(
            f"| `{name}` | {_median(o, 0):.2f} | {_median(o, 1):.2f} | {_median(n, 0):.2f} "
            f"| {_median(n, 1):.2f} | {goals[name]} |"
        )
    lines += [
        "",
        "One `compare`, phase by phase, in one process (`--workers 1` order; seconds):",
        "",
        f"| phase | at `{rev}` | now |",
        "|---|---:|---:|",
    ]
    for key in new["phases"]:
        lines.append(f"| {key} | {old['phases'].get(key, float('nan')):.2f} "
                     f"| {new['phases'][key]:.2f} |")  # fmt: skip
    ratios = []
    for c in ("fuzzy", "backstepping"):
        i, d = f"one run: {c}, interconnect", f"one run: {c}, direct"
        if i in new["phases"] and d in new["phases"]:
            ratios.append(f"{c} {new['phases'][i] / new['phases'][d]:.1f}×")
    lines += ["", "The python-control interconnect's time over the direct loop's, now: "
              + ", ".join(ratios) + ".", ""]  # fmt: skip
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=BASELINE, help=f"git revision (default {BASELINE})")
    parser.add_argument("--now", default="HEAD", help="git revision of 'now' (default HEAD)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--write", action="store_true", help="update reports/benchmarks.md")
    parser.add_argument("--json", help="also write the raw figures to this file")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for label in ("baseline", "now"):
            (Path(tmp) / label).mkdir()
        trees = {
            "baseline": extract(args.baseline, Path(tmp) / "baseline"),
            "now": extract(args.now, Path(tmp) / "now"),
        }
        for tree in trees.values():
            check_tree(tree)
        work = Path(tmp) / "out"
        work.mkdir()
        load_before = uptime()
        found = measure(trees, args.repeat, work)
        load_after = uptime()
    command = (
        "python benchmarks/bench_compare_speed.py"
        + (f" --baseline {args.baseline}" if args.baseline != BASELINE else "")
        + f" --repeat {args.repeat}"
    )
    text = markdown(found, args.baseline, args.repeat, load_before, load_after, command)
    if args.json:
        Path(args.json).write_text(json.dumps(found, indent=1), encoding="utf-8")
    if args.write:
        put_section(ROOT / "reports" / "benchmarks.md", "compare-speed", text)
    print(text)


if __name__ == "__main__":
    main()
