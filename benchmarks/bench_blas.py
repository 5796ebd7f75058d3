"""One BLAS thread per worker process (issue 20): the local pool with and without it, side by side.

The full v2 bench ran 16-19 % faster on a Dask ``LocalCluster`` than on the local process pool
(``reports/bench/timing.log``), every task faster, lqr's most. Dask's nanny starts its workers
with ``OPENBLAS_NUM_THREADS=1``; the pool's forked workers kept OpenBLAS's one thread per core,
so two workers ran four BLAS threads on two cores. Since then every worker calls
:func:`wmrctl.engines.blas.single_threaded_blas` at its first task.

Measured here, alternated, median of ``--repeat``, with the machine's 1-minute load average:

probe
    Two processes at once, each ``solve_discrete_are`` on a 5 x 5 model and batched 9 x 9
    ``numpy.linalg.solve``, with OpenBLAS's default threads and with ``OPENBLAS_NUM_THREADS=1``,
    and one process alone both ways (a control: alone, the threads cost nothing).
tuning
    Two of the full v2 bench's tuning tasks (lqr on the ideal track, lqi on the realistic one;
    every optimiser seed in lock-step, as ``wmrctl bench`` runs them) at a ``--budget`` per
    seed, on a local pool of two workers (:class:`LocalExecutor`), with the workers' BLAS
    setting and with it switched off (OpenBLAS's default threads, as before). A digest of
    every seed's tuned values, best objective and generations checks that both give the same
    bytes.

Writes the ``blas`` section of ``reports/benchmarks.md``. Run:
``python benchmarks/bench_blas.py`` (about 4 min on 2 idle cores), ``--quick`` (a check of
the script, about 1 min).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _sections import put_section  # noqa: E402

from wmrctl.bench import procedure_v2 as P  # noqa: E402
from wmrctl.bench.suite import load_suite  # noqa: E402
from wmrctl.engines import execution  # noqa: E402
from wmrctl.engines.execution import LocalExecutor, Task  # noqa: E402

REPORT = HERE.parent / "reports" / "benchmarks.md"

#: (controller, track index) of the tuning tasks: the two whose times differed most between
#: the local pool and Dask (reports/bench/timing.log).
TASKS = (("lqr", 0), ("lqi", 1))

PROBE = """
import time, numpy as np, scipy.linalg as sl
rng = np.random.default_rng(0)
A = np.eye(5) + 0.01 * rng.standard_normal((5, 5)); B = 0.01 * rng.standard_normal((5, 2))
X = rng.standard_normal((200, 9, 9)); y = rng.standard_normal((200, 9, 1))
t = time.perf_counter()
for _ in range({n}):
    sl.solve_discrete_are(A, B, np.eye(5), np.eye(2))
    np.linalg.solve(X, y)
print(time.perf_counter() - t)
"""


def load():
    return os.getloadavg()[0]


def probe(n, processes, one_thread):
    """Wall time of each of ``processes`` probe processes started together (s)."""
    env = dict(os.environ)
    env.pop("OPENBLAS_NUM_THREADS", None)
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    code = PROBE.format(n=n)
    procs = [
        subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(processes)
    ]
    return max(float(p.communicate()[0]) for p in procs)


def tuning_task(controller, track, budget):
    """One controller's lock-step tuning on one track of the v2 suite, every optimiser seed,
    as the bench runs it (a task of the execution layer): (seconds, digest of the results)."""
    suite = load_suite("wmr-track-v2")
    t = suite.tracks[track]
    options = P._tune_options(suite, suite.plan(controller))
    options.pop("population", None)
    population = P._population(suite, None)
    start = time.perf_counter()
    out = P._tune_task(
        t.name, t.training.scenario, controller, budget, suite.tuning.seeds, population,
        P.make_objective(suite.objective), options,
    )  # fmt: skip
    seconds = time.perf_counter() - start
    digest = hashlib.sha256()
    for tuned in out:
        digest.update(np.ascontiguousarray(tuned.values).tobytes())
        digest.update(repr((tuned.best_objective, tuned.generations)).encode())
    return seconds, digest.hexdigest()


def tuning(controllers, budget, one_thread):
    """The tasks on a pool of two workers: (wall s, task s, digests)."""
    original = execution.single_threaded_blas
    if not one_thread:  # the workers are forked: they inherit the switch
        execution.single_threaded_blas = lambda: None
    try:
        tasks = [
            Task(tuning_task, (c, track, budget), label=f"{c} track {track}", cost=1.0)
            for c, track in controllers
        ]
        t = time.perf_counter()
        out = LocalExecutor(workers=2, start_method="fork").run(tasks)
        wall = time.perf_counter() - t
    finally:
        execution.single_threaded_blas = original
    return wall, [s for s, _ in out], [d for _, d in out]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="alternations (median)")
    ap.add_argument("--budget", type=int, default=70, help="candidates per seed of a tuning")
    ap.add_argument("--probe-n", type=int, default=2000, help="iterations of the probe")
    ap.add_argument("--quick", action="store_true", help="scaled down: a check of the script")
    a = ap.parse_args(argv)
    if a.quick:
        a.repeat, a.budget, a.probe_n = 1, 60, 300
    started, load0 = time.perf_counter(), load()

    probes = {key: [] for key in ("2-default", "2-one", "1-default", "1-one")}
    for _ in range(a.repeat):
        for procs in (2, 1):
            for one in (False, True):
                probes[f"{procs}-{'one' if one else 'default'}"].append(
                    probe(a.probe_n, procs, one)
                )
    med = {k: statistics.median(v) for k, v in probes.items()}

    walls = {False: [], True: []}
    tasks = {False: [], True: []}
    digests = set()
    for _ in range(a.repeat):
        for one in (False, True):
            wall, task_s, dig = tuning(TASKS, a.budget, one)
            walls[one].append(wall)
            tasks[one].append(task_s)
            digests.add(tuple(dig))
    same = len(digests) == 1
    w_def, w_one = statistics.median(walls[False]), statistics.median(walls[True])
    per_task = {
        one: [statistics.median(t[i] for t in tasks[one]) for i in range(len(TASKS))]
        for one in walls
    }
    load1 = load()
    names = ", ".join(f"{c} ({('ideal', 'realistic')[track]})" for c, track in TASKS)
    lines = [
        "## One BLAS thread per worker process (`benchmarks/bench_blas.py`)",
        "",
        f"Median of {a.repeat} alternations; 1-minute load average {load0:.2f} before, "
        f"{load1:.2f} after, on {os.cpu_count()} cores"
        + (" (`--quick`: a check of the script, not numbers to quote)" if a.quick else "")
        + ".",
        "",
        f"- Probe (`solve_discrete_are` 5 x 5 and batched 9 x 9 solves, {a.probe_n} "
        "iterations), wall time of the slower process:",
        f"  - two processes at once: {med['2-default']:.2f} s with OpenBLAS's default threads, "
        f"{med['2-one']:.2f} s with one thread ({med['2-default'] / med['2-one']:.2f}x);",
        f"  - one process alone: {med['1-default']:.2f} s and {med['1-one']:.2f} s "
        f"({med['1-default'] / med['1-one']:.2f}x).",
        f"- The v2 bench's tuning tasks ({names}; budget {a.budget} per seed, the suite's "
        "seeds and population) on a local pool of two workers:",
        f"  - wall time {w_def:.1f} s with the workers' default BLAS threads, {w_one:.1f} s with "
        f"one thread each ({w_def / w_one:.2f}x);",
        "  - per task: "
        + ", ".join(
            f"{n} {d:.1f} s against {o:.1f} s"
            for n, d, o in zip(names.split(", "), per_task[False], per_task[True], strict=True)
        )
        + ";",
        f"  - the tuned values' digests are {'identical' if same else 'DIFFERENT'} both ways.",
        "",
        f"This run took {time.perf_counter() - started:.0f} s.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not a.quick:
        put_section(REPORT, "blas", text)
        print(f"wrote the blas section of {REPORT}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
