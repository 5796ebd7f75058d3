"""The ``bench`` subcommand of ``wmrctl``.

``wmrctl bench [--suite NAME|FILE] [--controllers all|a,b] [--budget N] [--seed S] [--no-tune]
[--bootstrap B] [--scheduler ...] [--workers W] --out DIR [--force]``: tune every controller on
the suite's training family by the same procedure and budget, score it on the held-out
families (:mod:`wmrctl.bench`), and write the leaderboard (:mod:`wmrctl.reporting.bench`) into
a staged folder (all of it appears, or nothing). A tqdm progress bar runs on stderr when stderr
is a terminal; the terminal gets the leaderboard table and the wall time (never written to a
file: the files are the same bytes for the same inputs, on every backend).

A format-2 suite (``wmr-track-v2``, :mod:`wmrctl.bench.suite_v2`) runs the v2 procedure
(:func:`wmrctl.bench.procedure_v2.run_bench_v2`: every track, controller and optimiser seed);
there ``--controllers`` defaults to the suite's list, ``--budget`` and ``--population``
override the suite's ``[tuning]`` (default: the suite's), ``--seeds 0,1,2`` its optimiser seeds
and ``--seed`` is the bootstrap's seed. ``--estimate`` prints the run-steps, memory and the
estimated wall time of the bench and exits without running it (no ``--out`` needed).

Exit codes are :mod:`wmrctl.cli.common`'s: 2 for bad input (one line: an unknown suite or
controller, a budget below the population, a suite that does not validate).
"""

from __future__ import annotations

import sys

from . import common

# The defaults of wmrctl.bench, shown in --help without importing it (it imports the engines).
# tests/bench/test_bench.py checks that they agree.
HELP_DEFAULTS = {
    "suite": "wmr-track-v1", "budget": 400, "bootstrap": 1000, "population": 20,
    "min_population": 5,
}  # fmt: skip


def cmd_bench(sub):
    """Add the ``bench`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    d = HELP_DEFAULTS
    p = sub.add_parser(
        "bench",
        help="benchmark controllers: tune each on the suite's training family with the same "
        "budget, score it on held-out families, rank with bootstrap intervals",
    )
    p.add_argument(
        "--suite", default=d["suite"], metavar="NAME|FILE",
        help=f"a shipped suite's name or a suite TOML file (default {d['suite']})",
    )  # fmt: skip
    common.add_controllers(
        p, default="a format-2 suite's own list; a format-1 suite: the six of wmr-track-v1"
    )
    p.add_argument(
        "--budget", default=None, metavar="N",
        help=f"candidate evaluations per controller, >= the population (default {d['budget']}; "
        "a format-2 suite: its [tuning] caps)",
    )  # fmt: skip
    p.add_argument(
        "--seed", default="0", metavar="S",
        help="seed of the optimiser and of the bootstrap (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--population", default=None, metavar="P",
        help=f"candidates per generation, the same for every controller, >= {d['min_population']} "
        f"(default {d['population']}; a format-2 suite: its [tuning] population)",
    )  # fmt: skip
    p.add_argument(
        "--seeds", default=None, metavar="S,S,...",
        help="a format-2 suite's optimiser seeds (default: its [tuning] seeds)",
    )  # fmt: skip
    p.add_argument(
        "--estimate", action="store_true",
        help="print the bench's run-steps, memory and estimated wall time, and exit",
    )  # fmt: skip
    p.add_argument(
        "--no-tune", action="store_true",
        help="score the gains the suite's scenarios give (the controllers' defaults), untuned",
    )  # fmt: skip
    p.add_argument(
        "--bootstrap", default=str(d["bootstrap"]), metavar="B",
        help=f"bootstrap resamples of the intervals (default {d['bootstrap']})",
    )  # fmt: skip
    p.add_argument("--out", default=None, help="output folder (required unless --estimate)")
    common.add_force(p)
    common.add_workers(p, help="worker processes (default: one per core for a big bench)")

    def run(args):
        from ..bench import SuiteError, load_suite

        try:
            suite = load_suite(args.suite)
        except SuiteError as exc:
            raise common.CommandError(str(exc)) from None
        if getattr(suite, "format", 1) == 2:
            return _run_v2(args, suite)
        if args.seeds is not None:
            raise common.CommandError("--seeds: only for a format-2 suite (wmr-track-v2)")
        if args.estimate:
            raise common.CommandError("--estimate: only for a format-2 suite (wmr-track-v2)")
        if args.out is None:
            raise common.CommandError("--out: required (the output folder)")
        args.population = str(d["population"]) if args.population is None else args.population
        args.budget = str(d["budget"]) if args.budget is None else args.budget
        from ..bench.suite import V1_CONTROLLERS

        names = common.controllers(args, default=lambda: list(V1_CONTROLLERS))
        population = common.integer(
            "--population", args.population, HELP_DEFAULTS["min_population"]
        )
        budget = common.integer("--budget", args.budget, population,
                                f"the population size ({population})")  # fmt: skip
        seed = common.integer("--seed", args.seed, 0)
        resamples = common.integer("--bootstrap", args.bootstrap, 1)
        execution = common.execution(args)
        import time

        from tqdm import tqdm

        from ..bench import run_bench
        from ..bench.procedure import estimate, total_run_samples
        from ..output import staged_folder
        from ..reporting.bench import write_bench
        from ..reporting.bench_leaderboard import format_leaderboard

        common.check_budget(estimate(
            suite, names, budget, population, resamples, not args.no_tune,
            common.planned_workers(execution.workers),
        ))  # fmt: skip
        start = time.perf_counter()
        total = total_run_samples(suite, names, budget, not args.no_tune)
        with tqdm(
            total=total, unit="run-step", unit_scale=True, file=sys.stderr, leave=False,
            disable=not sys.stderr.isatty(), desc=f"bench {suite.name}",
        ) as bar:  # fmt: skip
            result = run_bench(
                suite, names, budget, seed, tune_gains=not args.no_tune, population=population,
                bootstrap=resamples, execution=execution.with_progress(bar.update),
            )  # fmt: skip
        with staged_folder(args.out, args.force) as stage:
            write_bench(result, stage)
        wall = time.perf_counter() - start
        print(f"suite {suite.name} version {suite.version}: {len(result.families)} held-out "
              f"families, {len(names)} controllers, budget {budget}, seed {seed}"
              + ("" if not args.no_tune else ", not tuned"))  # fmt: skip
        for family, why in result.skipped.items():
            print(f"skipped family {family}: {why}")
        print(format_leaderboard(result))
        same = result.scores.indistinguishable()
        if same:
            print("not distinguishable: " + "; ".join(f"{a} ~ {b}" for a, b, _, _ in same))
        print(f"wall time {wall:.1f} s")
        print(f"wrote {args.out}/ (leaderboard.md, leaderboard.csv, families.csv, pairs.csv, "
              "runs.csv, tuned/, ranking.png, suite.toml, bench.toml)")  # fmt: skip
        # A diverged run is a scored outcome of the bench (its penalty); a run the checks of
        # `wmrctl simulate` find unstable or inaccurate is no result: exit 3 and say why.
        counts = {c: {s: n for s, n in by.items() if s != "diverged"}
                  for c, by in result.status_counts().items()}  # fmt: skip
        runs = len(result.runs) // max(1, len(names))
        return common.finish_statuses(counts, runs, "status in runs.csv", result.messages)

    return run


def _seeds(text):
    try:
        seeds = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise common.CommandError(
            f"--seeds: expected integers separated by commas, got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise common.CommandError(f"--seeds: expected distinct integers >= 0, got {text!r}")
    return seeds


def _run_v2(args, suite):
    """``wmrctl bench`` on a format-2 suite."""
    import time

    from tqdm import tqdm

    from ..bench.procedure_v2 import (
        estimate_v2,
        run_bench_v2,
        time_model_v2,
        total_run_samples_v2,
    )

    names = common.controllers(args, default=lambda: suite.controllers)
    seeds = _seeds(args.seeds) if args.seeds is not None else None
    population = None
    if args.population is not None:
        population = common.integer(
            "--population", args.population, HELP_DEFAULTS["min_population"]
        )
    budget = None
    if args.budget is not None:
        budget = common.integer(
            "--budget", args.budget, population or HELP_DEFAULTS["min_population"]
        )
    seed = common.integer("--seed", args.seed, 0)
    resamples = common.integer("--bootstrap", args.bootstrap, 1)
    execution = common.execution(args)
    workers = common.planned_workers(execution.workers)
    est = estimate_v2(suite, names, seeds, budget, resamples, not args.no_tune, workers)
    if args.estimate:
        from ..engines.budget import format_bytes

        tuning, scoring, mujoco = total_run_samples_v2(suite, names, seeds, budget,
                                                       not args.no_tune)  # fmt: skip
        import os

        cores = max(1, min(workers, os.cpu_count() or 1))
        model = time_model_v2(suite, names, seeds, budget, not args.no_tune)
        tune_s = sum(model["tuning"].values())
        cpu = tune_s + model["scoring"] + model["stability"] + model["mujoco"]
        # The tunings are the largest tasks: the wall time is at least the longest of them.
        longest = max(model["tuning"].values(), default=0.0)
        seconds = max(cpu / cores, longest)
        print(f"{est.what}")
        print(f"run-steps: tuning {tuning:.3g} (at the caps), scoring {scoring:.3g}, MuJoCo "
              f"{mujoco:.3g}")  # fmt: skip
        print(f"CPU time: tuning {tune_s / 60:.1f} min (at the caps), scoring "
              f"{model['scoring'] / 60:.1f} min, stability checks {model['stability'] / 60:.1f} "
              f"min ({model['checks']} checks), MuJoCo {model['mujoco'] / 60:.1f} min")  # fmt: skip
        print(f"memory: {format_bytes(est.bytes)}")
        print(f"estimated wall time: {seconds / 60:.1f} min on {cores} worker(s) (measured unit "
              "costs, wmrctl.bench.procedure_v2; an upper bound: a tuning that converges "
              "stops before its cap)")  # fmt: skip
        return 0
    if args.out is None:
        raise common.CommandError("--out: required (the output folder)")
    common.check_budget(est)
    from ..output import staged_folder
    from ..reporting.bench_leaderboard_v2 import format_leaderboard_v2
    from ..reporting.bench_v2 import write_bench_v2

    start = time.perf_counter()
    total = sum(total_run_samples_v2(suite, names, seeds, budget, not args.no_tune))
    try:
        with tqdm(
            total=total, unit="run-step", unit_scale=True, file=sys.stderr, leave=False,
            disable=not sys.stderr.isatty(), desc=f"bench {suite.name}",
        ) as bar:  # fmt: skip
            result = run_bench_v2(
                suite, names, seeds=seeds, budget=budget, population=population,
                tune_gains=not args.no_tune, bootstrap=resamples, bootstrap_seed=seed,
                execution=execution.with_progress(bar.update),
            )  # fmt: skip
    except ValueError as exc:
        raise common.CommandError(str(exc).splitlines()[0]) from None
    with staged_folder(args.out, args.force) as stage:
        write_bench_v2(result, stage)
    wall = time.perf_counter() - start
    print(f"suite {suite.name} version {suite.version}: {len(suite.tracks)} tracks, "
          f"{len(names)} controllers, optimiser seeds {list(result.seeds)}"
          + ("" if not args.no_tune else ", not tuned"))  # fmt: skip
    for (track, family), why in result.skipped.items():
        print(f"skipped family {track}/{family}: {why}")
    for t in suite.tracks:
        print(f"track {t.name}" + (" (headline)" if t is suite.headline else ""))
        print(format_leaderboard_v2(result, t.name))
        same = result.scores.indistinguishable(t.name)
        if same:
            print("not distinguishable: " + "; ".join(f"{a} ~ {b}" for a, b, _, _ in same))
    print(f"wall time {wall:.1f} s (tuning {result.timings['tuning']:.1f} s, scoring "
          f"{result.timings['scoring']:.1f} s)")  # fmt: skip
    spent = {(t, c): tk.seconds for (t, c, _), tk in result.tuned.items() if tk.seconds}
    if spent:  # where the tuning time goes (each task: every seed of one track and controller)
        print("tuning time per track and controller (s, every seed): " + ", ".join(
            f"{t}/{c} {x:.0f}" for (t, c), x in sorted(spent.items(), key=lambda kv: -kv[1])
        ))  # fmt: skip
    print(f"wrote {args.out}/ (leaderboard.md, leaderboard.csv, families.csv, pairs.csv, "
          "seeds.csv, runs.csv, tuning.csv, history/, tuned/, ranking-TRACK.png, suite.toml, "
          "bench.toml)")  # fmt: skip
    counts = {c: {s: n for s, n in by.items() if s != "diverged"}
              for c, by in result.status_counts().items()}  # fmt: skip
    runs = len(result.runs) // max(1, len(names))
    return common.finish_statuses(counts, runs, "status in runs.csv", result.messages)


COMMANDS = (cmd_bench,)
