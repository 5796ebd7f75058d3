"""The compiled direct loop (wmrctl.compiled, numba) against the NumPy loop, side by side.

Issue 22's goals that the compiled loop serves: one 60 s run of a built-in controller through
``wmrctl.simulate(..., engine="direct")`` ≤ 50 ms (checks included or their cost stated
separately), Monte Carlo batches ≤ 0.5 µs per run-step, a fresh ``compare`` ≤ 3 s (the compile
counts). Every figure of one table comes from one run of this script: the NumPy and the numba
timings alternate repeat by repeat in one process (``WMRCTL_KERNEL`` switches the loop), so the
load of the shared machine falls on both alike; the first-call rows are fresh processes, with
the package's on-disk numba cache warm and with an empty cache (``NUMBA_CACHE_DIR`` pointed at
an empty folder); the commands are run as a user runs them.

Prints Markdown; ``--write`` puts it into the ``compiled-loop`` section of
``reports/benchmarks.md``. Needs numba (``pip install -e ".[fast]"``).

Run: ``python benchmarks/bench_compiled.py [--repeat 5] [--runs 200] [--write]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _sections import put_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAIR = ("fuzzy", "backstepping")

FIRST_CALL = r"""
import time
t0 = time.perf_counter()
import wmrctl
sc = wmrctl.load_scenario()
for c in ("fuzzy", "backstepping"):
    wmrctl.simulate(sc, c, engine="direct", checks=False)
print(time.perf_counter() - t0)
"""


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def load() -> float:
    return os.getloadavg()[0]


def timed(fn, repeat):
    """Median and range [s] of ``repeat`` calls (wall), and their median CPU time."""
    walls, cpus = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), min(walls), max(walls), statistics.median(cpus)


def with_kernel(kernel, fn):
    def call():
        old = os.environ.get("WMRCTL_KERNEL")
        os.environ["WMRCTL_KERNEL"] = kernel
        try:
            return fn()
        finally:
            if old is None:
                del os.environ["WMRCTL_KERNEL"]
            else:
                os.environ["WMRCTL_KERNEL"] = old

    return call


def one_runs(repeat):
    import wmrctl

    sc = wmrctl.load_scenario()
    rows = {}
    for c in PAIR:
        for checks in (False, True):
            fn = lambda c=c, checks=checks: wmrctl.simulate(  # noqa: E731
                sc, c, engine="direct", checks=checks
            )
            # The python-control interconnect (the reference engine) beside them, unchecked.
            inter = lambda c=c: wmrctl.simulate(sc, c, checks=False)  # noqa: E731
            calls = {"numpy": with_kernel("numpy", fn), "numba": with_kernel("numba", fn)}
            if not checks:
                calls["interconnect"] = inter
            # One of each first, not timed: imports, the first design, the compiled code's load.
            for call in calls.values():
                call()
            times = {k: [] for k in calls}
            for _ in range(repeat):
                for kernel, call in calls.items():
                    times[kernel].append(timed(call, 1))
            rows[(c, checks)] = {
                k: (statistics.median(v[0] for v in t), min(v[1] for v in t),
                    max(v[2] for v in t), statistics.median(v[3] for v in t))
                for k, t in times.items()
            }  # fmt: skip
    return rows, sc.times.size


def batches(runs, repeat):
    import wmrctl
    from wmrctl.analysis.montecarlo import sample_cases
    from wmrctl.engines.batch import run_batch

    sc = wmrctl.load_scenario()
    cases = sample_cases(sc, runs=runs, seed=0)
    steps = runs * (sc.times.size - 1)
    out = {}
    for c in PAIR:
        fn = lambda k, c=c: run_batch(sc, c, cases, checks=False, kernel=k)  # noqa: E731
        run_batch(sc, c, n_runs=2, checks=False, kernel="numba")
        times = {"numpy": [], "numba": []}
        for _ in range(repeat):
            for kernel in ("numpy", "numba"):
                times[kernel].append(timed(lambda k=kernel, f=fn: f(k), 1)[0])
        out[c] = {k: 1e6 * statistics.median(v) / steps for k, v in times.items()}
        out[c]["split"] = kernel_share(sc, c, cases, steps)
    return out


def kernel_share(sc, controller, cases, steps):
    """Where a compiled batch's time goes, in one process: the kernel's µs per run-step and
    its share of the whole batch (the rest: metrics, the cases' validation, the Python around)."""
    from wmrctl.compiled import kernels
    from wmrctl.engines.batch import run_batch
    from wmrctl.engines.execution import Execution

    inner, spent = kernels.run, []

    def counted(*args):
        t0 = time.perf_counter()
        result = inner(*args)
        spent.append(time.perf_counter() - t0)
        return result

    kernels.run = counted
    try:
        t0 = time.perf_counter()
        run_batch(sc, controller, cases, checks=False, kernel="numba",
                  execution=Execution(workers=1))  # fmt: skip
        whole = time.perf_counter() - t0
    finally:
        kernels.run = inner
    return 1e6 * sum(spent) / steps, sum(spent) / whole


def first_calls(repeat):
    out = {}
    for label, env in (("warm", {}), ("cold", None)):
        walls = []
        for _ in range(repeat):
            e = dict(os.environ, WMRCTL_KERNEL="auto")
            with tempfile.TemporaryDirectory() as cache:
                if env is None:
                    e["NUMBA_CACHE_DIR"] = cache
                run = subprocess.run([sys.executable, "-c", FIRST_CALL], env=e, cwd=ROOT,
                                     capture_output=True, text=True, check=True)  # fmt: skip
            walls.append(float(run.stdout.split()[-1]))
        out[label] = (statistics.median(walls), min(walls), max(walls))
    return out


def commands(repeat):
    out = {}
    exe = [sys.executable, "-m", "wmrctl", "compare", "--force", "--quiet"]
    for label, extra, kernel in (
        ("compare (interconnect, default)", [], "auto"),
        ("compare --engine direct, NumPy loop", ["--engine", "direct"], "numpy"),
        ("compare --engine direct, compiled loop", ["--engine", "direct"], "auto"),
    ):
        walls = []
        for _ in range(repeat):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                subprocess.run(exe + ["--out", tmp] + extra, cwd=ROOT, check=True,
                               env=dict(os.environ, WMRCTL_KERNEL=kernel),
                               capture_output=True)  # fmt: skip
                walls.append(time.perf_counter() - t0)
        out[label] = (statistics.median(walls), min(walls), max(walls))
    return out


def ms(x):
    return f"{1e3 * x:.1f} ms" if x < 1 else f"{x:.2f} s"


def markdown(args, start, end, ones, n_samples, batch, first, cmds, loads):
    lines = [
        "## The compiled direct loop (issue 22)",
        "",
        'The prototype\'s choice (numba, section "Compiled control step and plant" above) wired '
        "into the package: `wmrctl.compiled` (the `fast` extra), taken by the direct engine for "
        "`fuzzy`, `backstepping`, the two ablations and `linear` wherever it applies (timed "
        "here: the paper's pair), equal to the NumPy loop to 1e-9 "
        '(`tests/engines/test_compiled.py`; docs/engines.md, "The compiled loop").',
        "",
        f"Generated by `python benchmarks/bench_compiled.py --repeat {args.repeat} --runs "
        f'{args.runs}` (numba installed: `pip install -e ".[fast]"`). Load at the start: '
        f"`{start}`; at the end: `{end}`; 1-minute load during the groups: "
        + ", ".join(f"{k} {v:.1f}" for k, v in loads.items())
        + ". NumPy and numba alternate repeat by repeat in one process; medians of "
        f"{args.repeat} (range in brackets). A 60 s run is {n_samples:,} samples.",
        "",
        "| measurement | NumPy loop | compiled loop (numba) | ratio | goal |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    for (c, checks), r in ones.items():
        a, b = r["numpy"], r["numba"]
        what = "checks included" if checks else "checks=False"
        lines.append(
            f'| `wmrctl.simulate(sc, "{c}", engine="direct")`, {what} | {ms(a[0])} '
            f"({ms(a[1])}–{ms(a[2])}) | {ms(b[0])} ({ms(b[1])}–{ms(b[2])}) | "
            f"{a[0] / b[0]:.0f}× | ≤ 50 ms |"
        )
    for c in PAIR:
        on, off = ones[(c, True)]["numba"][0], ones[(c, False)]["numba"][0]
        lines.append(
            f"| the checks' cost (compiled, {c}: with minus without) | | {ms(on - off)} | | "
            "stated |"
        )
    for c, r in batch.items():
        lines.append(
            f"| Monte Carlo, {c}: µs per run-step ({args.runs} cases, `run_batch`, "
            f"checks=False, default workers) | {r['numpy']:.2f} | {r['numba']:.2f} | "
            f"{r['numpy'] / r['numba']:.1f}× | ≤ 0.5 µs |"
        )
    for label, (med, lo, hi) in first.items():
        lines.append(
            f"| first call in a fresh process (import + both runs), numba cache {label} | | "
            f"{ms(med)} ({ms(lo)}–{ms(hi)}) | | counts in a fresh `compare` |"
        )
    for label, (med, lo, hi) in cmds.items():
        lines.append(f"| `wmrctl {label}` (wall) | {ms(med)} ({ms(lo)}–{ms(hi)}) | | | ≤ 3 s |")
    lines += ["", "The python-control interconnect (`engine=\"interconnect\"`, the reference of "
              "every engine), timed in the same alternation, checks=False: "
              + "; ".join(
                  f"{c} {ms(ones[(c, False)]['interconnect'][0])} "
                  f"({ones[(c, False)]['interconnect'][0] / ones[(c, False)]['numpy'][0]:.1f}× "
                  f"the NumPy direct loop, "
                  f"{ones[(c, False)]['interconnect'][0] / ones[(c, False)]['numba'][0]:.0f}× "
                  "the compiled loop)"
                  for c in PAIR
              ) + "."]  # fmt: skip
    lines += ["", "### Per goal", ""] + verdicts(ones, batch, first, cmds)
    return "\n".join(lines) + "\n"


def met(value, goal):
    return "met" if value <= goal else f"missed by {value / goal:.2f}×"


def verdicts(ones, batch, first, cmds):
    """The goals, met or missed, from the figures above (nothing typed in)."""
    plain = {c: ones[(c, False)]["numba"][0] for c in PAIR}
    checked = {c: ones[(c, True)]["numba"][0] for c in PAIR}
    worst = max(plain.values())
    worst_checked = max(checked.values())
    mc = {c: batch[c]["numba"] for c in PAIR}
    direct = cmds["compare --engine direct, compiled loop"][0]
    return [
        f"- **One 60 s run ≤ 50 ms: {met(worst, 0.05)}** without the checks (slowest of the "
        f"pair {ms(worst)}), **{met(worst_checked, 0.05)} with them** "
        f"({', '.join(f'{c} {ms(v)}' for c, v in checked.items())}). The checks' cost is "
        "stated above: the sampled-stability check linearises the python-control loop at about "
        "21 samples (NumPy), the integration check re-runs the plant at a finer step.",
        "- **Monte Carlo ≤ 0.5 µs per run-step: "
        + ", ".join(f"{c} {v:.3f} µs, {met(v, 0.5)}" for c, v in mc.items())
        + "** (wall, both cores; the compiled loop is per run, its chunks one per core). "
        "Why: in one process the kernel itself costs "
        + ", ".join(f"{c} {batch[c]['split'][0]:.2f} µs" for c in PAIR)
        + " per run-step, "
        + ", ".join(f"{100 * batch[c]['split'][1]:.0f} %" for c in PAIR)
        + " of the batch; the rest is the metrics, the validation of the cases and the Python "
        "around the kernel, and with the pool each worker's start and numba load. The fuzzy "
        "kernel's extra cost over backstepping is the two FLCs (28 exponentials per sample). "
        'The batch engine\'s default stays NumPy (`kernel="numpy"`: a tuning or the bench '
        "ranks on bit-exact numbers whatever is installed); `wmrctl montecarlo --kernel auto` "
        'or `run_batches(..., kernel="auto")` takes the compiled loop.',
        f"- **A fresh `compare` ≤ 3 s: missed** ({ms(direct)} with `--engine direct` and the "
        f"compiled loop; the first call of a process with a warm numba cache costs "
        f"{ms(first['warm'][0])}, with a cold one {ms(first['cold'][0])}, the compile). What "
        "remains is not the runs: python-control's import (the checks build its loop), the "
        "three figures' drawing (constrained layout) and the other imports.",
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--write", action="store_true")
    args = ap.parse_args(argv)
    start, loads = uptime(), {}
    ones, n = one_runs(args.repeat)
    loads["one run"] = load()
    batch = batches(args.runs, max(1, args.repeat // 2))
    loads["batch"] = load()
    first = first_calls(max(1, args.repeat // 2))
    loads["first call"] = load()
    cmds = commands(max(1, args.repeat // 2))
    loads["commands"] = load()
    text = markdown(args, start, uptime(), ones, n, batch, first, cmds, loads)
    print(text)
    if args.write:
        put_section(ROOT / "reports" / "benchmarks.md", "compiled-loop", text)


if __name__ == "__main__":
    main()
