"""Cost of the execution layer (issue 12): the local backend against Dask, scaling, a big sweep.

Groups (``--groups``, all by default), each printed with its own wall time and the machine's
1-minute load average before and after (the machine is shared by several sessions: a load
above the core count means the measurements got less than the whole machine):

chunk
    Where a chunk's time goes. The same chunk (``--chunk-runs`` runs of the built-in scenario,
    60 s at dt = 0.01 s, each of the paper's controllers) timed *inside* the task (wall time,
    the thread's CPU time, minor page faults) in this process (allocator tuned), in a worker of
    the local process pool and in a Dask ``LocalCluster`` worker (one thread), alternated,
    median of ``--repeat``; the layer's own cost per task (the caller's wall time minus the
    task's); the caller's serial work per run (case validation, engine inputs, pickling); and
    two chunks at once in one Dask worker of two threads against two workers of one thread.
overhead
    ``--runs`` runs × 2 controllers (the built-in ``[montecarlo]`` cases) through
    :func:`wmrctl.engines.batch.run_batches` on the local backend (a pool of one process per
    core) and on a warm ``LocalCluster`` of as many workers, alternated, median of
    ``--repeat``. The cluster's start-up is measured apart (paid once per command).
scaling
    A ``--scaling-runs`` study on a LocalCluster of 1 and of 2 workers, and on the local
    backend in-process and with a pool of 2, alternated, median of ``--scaling-repeat``; from
    the measured per-chunk cost, the caller's serial work per run and Dask's documented
    scheduler overhead of ~1 ms per task, the projected time of 10⁶ runs on N workers.
sweep
    ``wmrctl sweep`` of a ``--sweep-grid`` × ``--sweep-grid`` grid (``plant.uncertainty`` ×
    ``disturbance.amplitude[x]``) × 2 controllers, runs of 60 s, end to end through the command
    line on a fresh LocalCluster of 2 workers (``--scheduler tcp://...``): wall time, the peak
    resident memory (``VmHWM``) of each worker process (read in the worker, ``Client.run``) and
    of the command's process.

Everything in the report comes from this run. Writes ``reports/benchmark_execution.md`` and
the ``execution`` section of ``reports/benchmarks.md``.

Run: ``python benchmarks/bench_execution.py`` (the full set, about 20-30 min on 2 idle cores),
``--quick`` (scaled down, about 3 min: a check that the script works, not numbers to quote).
"""

from __future__ import annotations

import argparse
import logging
import os
import pickle
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc
import warnings
from pathlib import Path

import distributed
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _sections import put_section  # noqa: E402

from wmrctl import load_scenario  # noqa: E402
from wmrctl.analysis.montecarlo import configure, sample_cases  # noqa: E402
from wmrctl.engines import batch  # noqa: E402
from wmrctl.engines.batch import run_batches  # noqa: E402
from wmrctl.engines.execution import (  # noqa: E402
    DEFAULT_CHUNK_SIZE,
    DaskExecutor,
    Execution,
    LocalExecutor,
    Task,
    ThreadedWorkersWarning,
)
from wmrctl.engines.memory import prefer_heap_memory  # noqa: E402
from wmrctl.registry import default_controllers  # noqa: E402

TASK_OVERHEAD_S = 1e-3  # Dask's documented scheduler cost per task
GROUPS = ("chunk", "overhead", "scaling", "sweep")
LOADS = {}
SPANS = {}


def load():
    return os.getloadavg()[0]


def log(text):
    print(text, flush=True)


def cluster(n, threads=1):
    """A LocalCluster of ``n`` process workers and its start-up time (workers connected)."""
    start = time.perf_counter()
    c = distributed.LocalCluster(
        n_workers=n, threads_per_worker=threads, processes=True, dashboard_address=":0",
        silence_logs=logging.ERROR,
    )  # fmt: skip
    with distributed.Client(c) as client:
        client.wait_for_workers(n, timeout=120)
    return c, time.perf_counter() - start


def wall(fn, *args, **kwargs):
    start = time.perf_counter()
    fn(*args, **kwargs)
    return time.perf_counter() - start


# ----------------------------------------------------------------------------------------------
# chunk: inside a task


def timed_chunk(args):
    """``batch._run_chunk(*args)`` measured where it runs (pickled by value to Dask workers)."""
    from wmrctl.engines import batch as b
    from wmrctl.engines import memory

    r0 = resource.getrusage(resource.RUSAGE_SELF)
    t0, c0 = time.perf_counter(), time.thread_time()
    b._run_chunk(*args)
    t1, c1 = time.perf_counter(), time.thread_time()
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    return {
        "wall": t1 - t0,
        "cpu": c1 - c0,
        "minflt": r1.ru_minflt - r0.ru_minflt,
        "tuned": memory._HEAP_TUNED,
        "thread": threading.current_thread().name,
    }


def _nothing():
    return None


def chunk_inputs(base, n):
    sc = configure(base, n, 1)
    cases = sample_cases(sc)
    t0 = time.perf_counter()
    runs = batch._case_scenarios(sc, cases, n)
    t1 = time.perf_counter()
    inputs = {c: batch._engine_inputs(sc, runs, c) for c in default_controllers()}
    t2 = time.perf_counter()
    payload = {c: pickle.dumps((sc, c, inputs[c], ())) for c in inputs}
    t3 = time.perf_counter()
    del runs
    # The memory the caller holds per run while it gathers the engine inputs (the validated
    # scenarios of every run), measured apart: tracing slows the code down.
    tracemalloc.start()
    held = batch._case_scenarios(sc, cases, n)
    per_run_kb = tracemalloc.get_traced_memory()[0] / n / 1e3
    tracemalloc.stop()
    del held
    prep = {
        "validate_ms": 1e3 * (t1 - t0) / n,
        "inputs_ms": 1e3 * (t2 - t1) / n / len(inputs),
        "pickle_ms": 1e3 * (t3 - t2) / len(inputs),
        "payload_kb": statistics.mean(len(p) for p in payload.values()) / 1e3,
        "held_kb": per_run_kb,
    }
    return sc, inputs, prep


def bench_chunk(base, args):
    n = args.chunk_runs
    sc, inputs, prep = chunk_inputs(base, n)
    steps = n * sc.n_samples
    names = list(inputs)
    task = {c: Task(timed_chunk, ((sc, c, inputs[c], ()),), runs=n, label=c) for c in names}
    filler = Task(_nothing, (), label="idle")  # makes LocalExecutor(2) start its pool
    pool = LocalExecutor(2)
    c1, _ = cluster(1)
    rows = {}
    try:
        with DaskExecutor(c1.scheduler_address) as dex:
            dex.run([task[names[-1]]])  # warm: imports in the worker
            prefer_heap_memory()  # this process too, as the command line does
            places = (
                ("in-process", lambda t: [timed_chunk(*t.args)]),
                ("local pool worker", lambda t: pool.run([t, filler])[:1]),
                ("Dask worker (1 thread)", lambda t: dex.run([t])),
            )
            for rep in range(args.repeat):
                for c in names:
                    for place, run in places:
                        start = time.perf_counter()
                        (res,) = run(task[c])
                        res["outside"] = time.perf_counter() - start
                        rows.setdefault((place, c), []).append(res)
                log(f"  chunk: repeat {rep + 1}/{args.repeat} done, load {load():.2f}")
    finally:
        c1.close()
    table = []
    for (place, c), rs in rows.items():
        med = {k: statistics.median(r[k] for r in rs) for k in ("wall", "cpu", "minflt")}
        over = statistics.median(r["outside"] - r["wall"] for r in rs)
        table.append(
            (place, c, med["wall"] / steps * 1e6, med["cpu"] / steps * 1e6, med["minflt"],
             over, all(r["tuned"] for r in rs), rs[0]["thread"])
        )  # fmt: skip

    # Two chunks at once: one worker of two threads (they share the GIL) or two workers.
    both = [task[names[0]], task[names[0]]]
    concurrent = {}
    for label, nw, nt in (("1 worker × 2 threads", 1, 2), ("2 workers × 1 thread", 2, 1)):
        c, _ = cluster(nw, nt)
        try:
            with DaskExecutor(c.scheduler_address) as dex, warnings.catch_warnings():
                # Two threads on purpose here: the warning is what this measures.
                warnings.simplefilter("ignore", ThreadedWorkersWarning)
                dex.run([task[names[-1]]] * (nw * nt))  # warm
                start = time.perf_counter()
                res = dex.run(both)
                concurrent[label] = (time.perf_counter() - start, [r["wall"] for r in res])
        finally:
            c.close()
    return {"n": n, "steps": steps, "prep": prep, "table": table, "concurrent": concurrent}


# ----------------------------------------------------------------------------------------------
# overhead, scaling


def bench_overhead(base, args):
    cores = os.cpu_count() or 1
    names = list(default_controllers())
    sc = configure(base, args.runs, 1)
    cases = sample_cases(sc)
    c, startup = cluster(cores)
    local, dask = [], []
    try:
        with DaskExecutor(c.scheduler_address) as dex:
            run_batches(
                sc, names, cases, execution=Execution(executor=dex)
            )  # warm the workers (imports)
            for _ in range(args.repeat):
                local.append(
                    wall(
                        run_batches,
                        sc,
                        names,
                        cases,
                        execution=Execution(executor=LocalExecutor(cores)),
                    )
                )
                dask.append(wall(run_batches, sc, names, cases, execution=Execution(executor=dex)))
                log(
                    f"  overhead: local {local[-1]:.2f} s, dask {dask[-1]:.2f} s, load {load():.2f}"
                )
    finally:
        c.close()
    return {"cores": cores, "names": names, "local": local, "dask": dask, "startup": startup}


def bench_scaling(base, args):
    names = list(default_controllers())
    n = args.scaling_runs
    sc = configure(base, n, 1)
    cases = sample_cases(sc)
    t0 = time.perf_counter()
    runs = batch._case_scenarios(sc, cases, n)
    for name in names:
        batch._engine_inputs(sc, runs, name)
    prep = time.perf_counter() - t0  # serial, in the caller, on every backend
    del runs
    clusters = {w: cluster(w)[0] for w in (1, 2)}
    times = {key: [] for key in ("dask 1", "dask 2", "local 1", "local 2")}
    try:
        executors = {w: DaskExecutor(c.scheduler_address) for w, c in clusters.items()}
        small = configure(base, 20, 1)
        for ex in executors.values():
            run_batches(small, names, sample_cases(small), execution=Execution(executor=ex))  # warm
        prefer_heap_memory()  # in-process runs: tuned as the command line does
        for _ in range(args.scaling_repeat):
            for key, ex in (
                ("dask 1", executors[1]),
                ("dask 2", executors[2]),
                ("local 1", LocalExecutor(1)),
                ("local 2", LocalExecutor(2)),
            ):
                times[key].append(
                    wall(run_batches, sc, names, cases, execution=Execution(executor=ex))
                )
                log(f"  scaling: {key} {times[key][-1]:.1f} s, load {load():.2f}")
        for ex in executors.values():
            ex.close()
    finally:
        for c in clusters.values():
            c.close()
    med = {k: statistics.median(v) for k, v in times.items()}
    size = min(n, DEFAULT_CHUNK_SIZE)
    chunks = len(names) * -(-n // size)
    per_run_step = (med["dask 1"] - prep) / (len(names) * n * sc.n_samples)
    per_chunk = per_run_step * DEFAULT_CHUNK_SIZE * sc.n_samples
    # The smallest chunk of these runs whose cost makes Dask's 1 ms per task < 1 % of it.
    min_chunk = int(np.ceil(TASK_OVERHEAD_S / 0.01 / (per_run_step * sc.n_samples)))
    prep_per_run = prep / n
    runs6 = 10**6
    chunks6 = len(names) * runs6 / DEFAULT_CHUNK_SIZE
    proj = {}
    for w in (1, 2, 8, 32, 128, 512):
        compute = chunks6 * (per_chunk + TASK_OVERHEAD_S) / w
        proj[w] = (compute, prep_per_run * runs6)
    return {
        "n": n, "names": names, "times": times, "med": med, "prep": prep, "chunks": chunks,
        "size": size, "per_chunk": per_chunk, "per_run_step": per_run_step,
        "min_chunk": min_chunk, "proj": proj,
    }  # fmt: skip


# ----------------------------------------------------------------------------------------------
# sweep, end to end through the command line

_CLI = """
import sys
from wmrctl.cli.main import main
try:
    code = main(sys.argv[2:])
finally:
    with open("/proc/self/status") as status, open(sys.argv[1], "w") as f:
        f.write(next(line for line in status if line.startswith("VmHWM:")).split()[1])
sys.exit(code)
"""


def _peak_rss_kib():
    """The process's peak resident memory in KiB (VmHWM: getrusage's ru_maxrss would carry the
    parent's peak over fork + exec on Linux, and the workers are started by a big process)."""
    with open("/proc/self/status") as status:
        return int(next(line for line in status if line.startswith("VmHWM:")).split()[1])


def bench_sweep(args):
    g = args.sweep_grid
    c, startup = cluster(2)
    try:
        with distributed.Client(c) as client:
            before = client.run(_peak_rss_kib)
            with tempfile.TemporaryDirectory() as tmp:
                rss_file = Path(tmp) / "rss"
                cmd = [
                    sys.executable, "-c", _CLI, str(rss_file),
                    "sweep", f"--grid=plant.uncertainty=-0.3:0.3:{g}",
                    f"--grid=disturbance.amplitude[x]=0:0.08:{g}",
                    "--controllers", "fuzzy,backstepping", "--seeds", "0",
                    "--scheduler", c.scheduler_address, "--out", str(Path(tmp) / "sweep"),
                ]  # fmt: skip
                start = time.perf_counter()
                done = subprocess.run(cmd, capture_output=True, text=True, check=False)
                elapsed = time.perf_counter() - start
                if done.returncode != 0:
                    raise SystemExit(f"wmrctl sweep failed ({done.returncode}): {done.stderr}")
                files = sorted(p.name for p in (Path(tmp) / "sweep").iterdir())
                cli_rss = int(rss_file.read_text())
            after = client.run(_peak_rss_kib)
    finally:
        c.close()
    return {
        "grid": g, "runs": 2 * g * g, "elapsed": elapsed, "files": files, "cli_rss": cli_rss,
        "workers": [(after[w], before[w]) for w in sorted(after)], "startup": startup,
    }  # fmt: skip


# ----------------------------------------------------------------------------------------------
# report


def _load_text(name):
    a, b = LOADS[name]
    return f"load {a:.2f} → {b:.2f}, group took {SPANS[name]:.0f} s"


def report(res, args, k):
    cores = os.cpu_count() or 1
    names = list(default_controllers())
    quick = " (QUICK CHECK RUN: scaled down, not numbers to quote)" if args.quick else ""
    if not args.quick and _options():
        quick = " (options differ from the defaults: see the command below)"
    lines = [
        f"# Execution layer: local backend vs Dask (issue 12){quick}",
        "",
        f"Measured by `python benchmarks/bench_execution.py{_options()}` "
        f"on {cores} cores (a shared virtual machine: other sessions run on it, so the 1-minute "
        f"load average is given per group; above {cores} the measurements got less than a "
        f"whole core per process). Built-in scenario: {k} samples per run (60 s at "
        f"dt = 0.01 s), the paper's controllers ({', '.join(names)}), chunks of "
        f"{DEFAULT_CHUNK_SIZE} runs; Python {sys.version.split()[0]}, distributed "
        f"{distributed.__version__}.",
        "",
    ]
    summary = []
    if "chunk" in res:
        r = res["chunk"]
        p = r["prep"]
        lines += [
            f"## Where a chunk's time goes ({_load_text('chunk')})",
            "",
            f"One chunk of {r['n']} runs × {k} samples, timed inside the task, median of "
            f"{args.repeat} (alternated). *outside − inside*: the layer's own cost per task as "
            "the caller sees it (for the pool it includes starting two processes).",
            "",
            "| where | controller | µs per run-step (wall) | µs per run-step (thread CPU) | "
            "minor page faults | outside − inside [s] | allocator tuned | thread |",
            "|---|---|---:|---:|---:|---:|---|---|",
            *[
                f"| {pl} | {c} | {w:.2f} | {cpu:.2f} | {flt:,.0f} | {o:.3f} | {t} | {th} |"
                for pl, c, w, cpu, flt, o, t, th in sorted(r["table"], key=lambda x: (x[1], x[0]))
            ],
            "",
            f"The caller's serial work per run, on every backend: case validation "
            f"{p['validate_ms']:.3f} ms, engine inputs {p['inputs_ms']:.3f} ms per controller; "
            f"a chunk's arguments pickle to {p['payload_kb']:.0f} kB in {p['pickle_ms']:.1f} ms. "
            f"The validated scenarios the caller holds meanwhile: {p['held_kb']:.1f} kB per run "
            f"({p['held_kb'] * 1e3 * 1e6 / 1e9:.1f} GB for 10⁶ runs).",
            "",
            "Two chunks of the first controller at once (wall time of the pair; each chunk's own):",
            "",
            "| Dask workers | pair [s] | each chunk [s] |",
            "|---|---:|---|",
            *[
                f"| {lab} | {tot:.2f} | {', '.join(f'{x:.2f}' for x in each)} |"
                for lab, (tot, each) in r["concurrent"].items()
            ],
            "",
            *_chunk_findings(r),
        ]
    if "overhead" in res:
        r = res["overhead"]
        tl, td = statistics.median(r["local"]), statistics.median(r["dask"])
        ratio = td / tl
        lines += [
            f"## Overhead: {args.runs} runs × {len(names)} controllers ({_load_text('overhead')})",
            "",
            f"`run_batches` wall time, alternated local / dask, median of {args.repeat}:",
            "",
            "| backend | median [s] | every run [s] |",
            "|---|---:|---|",
            f"| local (process pool, {r['cores']} workers) | {tl:.2f} | "
            f"{', '.join(f'{x:.2f}' for x in r['local'])} |",
            f"| dask (LocalCluster, {r['cores']} workers, warm) | {td:.2f} | "
            f"{', '.join(f'{x:.2f}' for x in r['dask'])} |",
            "",
            f"Dask / local: {ratio:.3f} (target: within 1.15: "
            f"{'met' if ratio <= 1.15 else 'NOT met'}). Starting the LocalCluster costs "
            f"{r['startup']:.1f} s once per command (not included above).",
            "",
        ]
        summary.append(
            f"| Dask within 15 % of local ({args.runs} runs × {len(names)}) | "
            f"dask / local = {ratio:.3f} | {'met' if ratio <= 1.15 else 'not met'} |"
        )
    if "scaling" in res:
        r = res["scaling"]
        m = r["med"]
        sd = m["dask 1"] / m["dask 2"]
        sl = m["local 1"] / m["local 2"]
        lines += [
            f"## Scaling: {r['n']} runs × {len(names)} controllers ({_load_text('scaling')})",
            "",
            f"`run_batches` wall time, the four alternated, median of {args.scaling_repeat}:",
            "",
            "| backend | workers | median [s] | every run [s] |",
            "|---|---:|---:|---|",
            *[
                f"| {key.split()[0]}{' (in-process)' if key == 'local 1' else ''} | "
                f"{key.split()[1]} | {m[key]:.1f} | "
                f"{', '.join(f'{x:.1f}' for x in r['times'][key])} |"
                for key in ("dask 1", "dask 2", "local 1", "local 2")
            ],
            "",
            f"Speed-up 1 → 2 workers: Dask {sd:.2f}×, local {sl:.2f}× (target ≥ 1.8×: "
            f"{'met' if sd >= 1.8 else 'NOT met'}). The caller's serial work (case validation "
            f"and engine inputs of {r['n']} runs) took {r['prep']:.1f} s of every run above.",
            "",
            f"Dask, 1 worker, the caller's serial work taken out: "
            f"{r['per_run_step'] * 1e6:.2f} µs per run-step ({r['chunks']} chunks of "
            f"{r['size']} runs), so a chunk of {DEFAULT_CHUNK_SIZE} runs of 60 s costs "
            f"{r['per_chunk']:.2f} s and Dask's ~1 ms per task is "
            f"{100 * TASK_OVERHEAD_S / r['per_chunk']:.3f} % of it; it stays under 1 % for "
            f"chunks of {r['min_chunk']} runs of 60 s and more.",
            "",
            f"Projected time of 10⁶ runs × {len(names)} controllers on N workers like these: "
            "compute = chunks × (per-chunk cost + 1 ms) / N, plus the caller's serial work "
            "(today one process validates every case before the first task):",
            "",
            "| workers | compute | serial caller work | total |",
            "|---:|---:|---:|---:|",
            *[
                f"| {w} | {_hms(cmp)} | {_hms(ser)} | {_hms(cmp + ser)} |"
                for w, (cmp, ser) in r["proj"].items()
            ],
            "",
        ]
        summary.append(
            f"| 1 → 2 workers ≥ 1.8× ({r['n']} runs × {len(names)}) | Dask {sd:.2f}×, "
            f"local {sl:.2f}× | {'met' if sd >= 1.8 else 'not met'} |"
        )
    if "sweep" in res:
        r = res["sweep"]
        lines += [
            f"## Sweep: {r['grid']} × {r['grid']} grid × {len(names)} controllers "
            f"({_load_text('sweep')})",
            "",
            f"`wmrctl sweep --grid plant.uncertainty=-0.3:0.3:{r['grid']} "
            f"--grid disturbance.amplitude[x]=0:0.08:{r['grid']} --controllers "
            f"{','.join(names)} --scheduler tcp://...` on a LocalCluster of 2 workers "
            f"(started in {r['startup']:.1f} s, not included): {r['runs']:,} runs of 60 s end to "
            f"end (cases, runs, tables, maps, staged output: {', '.join(r['files'])}) in "
            f"{_hms(r['elapsed'])}.",
            "",
            "| process | peak resident memory [MB] |",
            "|---|---:|",
            *[
                f"| Dask worker {i + 1} | {after / 1024:.1f} "
                f"(before the sweep {before / 1024:.1f}) |"
                for i, (after, before) in enumerate(r["workers"])
            ],
            f"| the `wmrctl sweep` process | {r['cli_rss'] / 1024:.1f} |",
            "",
        ]
        summary.append(
            f"| {r['grid']} × {r['grid']} sweep × {len(names)} ({r['runs']:,} runs of 60 s) | "
            f"{_hms(r['elapsed'])}, peak worker memory "
            f"{max(a for a, _ in r['workers']) / 1024:.0f} MB | measured |"
        )
    return lines, summary


def _chunk_findings(r):
    """What the chunk table says, in numbers taken from it."""
    cell = {(pl, c): (w, cpu, flt, tuned) for pl, c, w, cpu, flt, _, tuned, _ in r["table"]}
    names = sorted({c for _, c in cell})
    dask, pool = "Dask worker (1 thread)", "local pool worker"
    ratios = ", ".join(f"{c} {cell[(dask, c)][1] / cell[(pool, c)][1]:.2f}" for c in names)
    faults = ", ".join(f"{c} {cell[(dask, c)][2]:,.0f} vs {cell[(pool, c)][2]:,.0f}" for c in names)
    tuned = all(v[3] for v in cell.values())
    (t_threads, _), (t_procs, _) = r["concurrent"].values()
    return [
        "Findings: a chunk's CPU time per run-step in a Dask worker against a local pool worker: "
        f"{ratios} (Dask / pool); the allocator tuning (`prefer_heap_memory`, the first step of "
        f"every task) is {'applied in every worker' if tuned else 'NOT applied everywhere'}, "
        f"minor page faults per chunk, Dask vs pool: {faults}. Two chunks in two "
        f"threads of one worker took {t_threads / t_procs:.2f}× as long as in two one-thread "
        "workers: the chunks hold the GIL, hence one thread per worker process (the "
        "LocalCluster's setting; DaskExecutor warns about threaded workers of a scheduler). "
        "The µs per run-step here are per process; `reports/benchmarks.md`'s study on both "
        "cores divides the wall time by the run-steps of two processes (half of this).",
        "",
    ]


def _options():
    # The options of this run as given (--out is where, not what).
    argv, shown = sys.argv[1:], []
    skip = False
    for a in argv:
        if skip:
            skip = False
        elif a == "--out":
            skip = True
        elif not a.startswith("--out="):
            shown.append(a)
    return "".join(" " + a for a in shown)


def _hms(s):
    return f"{s / 3600:.2f} h" if s >= 3600 else f"{s / 60:.1f} min" if s >= 120 else f"{s:.1f} s"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", default=",".join(GROUPS), help=f"subset of {','.join(GROUPS)}")
    ap.add_argument("--quick", action="store_true", help="scaled down: a check run")
    ap.add_argument("--chunk-runs", type=int, default=None, help="runs of the chunk group")
    ap.add_argument("--runs", type=int, default=None, help="runs of the overhead group")
    ap.add_argument("--scaling-runs", type=int, default=None, help="runs of the scaling group")
    ap.add_argument("--repeat", type=int, default=None, help="repeats (chunk, overhead)")
    ap.add_argument("--scaling-repeat", type=int, default=None, help="repeats (scaling)")
    ap.add_argument("--sweep-grid", type=int, default=None, help="points per sweep axis")
    ap.add_argument("--out", default=str(HERE.parent / "reports"))
    args = ap.parse_args()
    defaults = (
        {"chunk_runs": 200, "runs": 200, "scaling_runs": 2000, "repeat": 2,
         "scaling_repeat": 1, "sweep_grid": 10}
        if args.quick else
        {"chunk_runs": DEFAULT_CHUNK_SIZE, "runs": 1000, "scaling_runs": 10_000, "repeat": 3,
         "scaling_repeat": 2, "sweep_grid": 100}
    )  # fmt: skip
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    groups = [g.strip() for g in args.groups.split(",") if g.strip()]
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        ap.error(f"--groups: unknown group(s) {unknown}; known: {', '.join(GROUPS)}")
    # The clusters' own INFO lines (workers closing) are not results; LocalCluster's
    # silence_logs is undone when the first cluster closes, so set it once for the run.
    logging.getLogger("distributed").setLevel(logging.ERROR)
    base = load_scenario()
    res = {}
    for name in GROUPS:
        if name not in groups:
            continue
        log(f"{name}: start, load {load():.2f}")
        before, start = load(), time.perf_counter()
        if name == "chunk":
            res[name] = bench_chunk(base, args)
        elif name == "overhead":
            res[name] = bench_overhead(base, args)
        elif name == "scaling":
            res[name] = bench_scaling(base, args)
        else:
            res[name] = bench_sweep(args)
        SPANS[name] = time.perf_counter() - start
        LOADS[name] = (before, load())
        log(f"{name}: took {SPANS[name]:.0f} s, load {LOADS[name][0]:.2f} → {LOADS[name][1]:.2f}")
    lines, summary = report(res, args, base.n_samples)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "benchmark_execution.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    section = [
        "## Execution layer: local backend vs Dask (issue 12)",
        "",
        f"Generated by `python benchmarks/bench_execution.py{_options()}`; the details (where "
        "a chunk's time goes, every repeat, the load average per group, the projection to "
        "10⁶ runs) are in [`benchmark_execution.md`](benchmark_execution.md).",
        "",
        "| target | measured | |",
        "| --- | --- | --- |",
        *summary,
        "",
    ]
    put_section(out / "benchmarks.md", "execution", "\n".join(section))
    log("\n".join(lines))
    log(f"wrote {path} and the execution section of {out / 'benchmarks.md'}")


if __name__ == "__main__":
    main()
