"""The ``bench`` subcommand of ``wmrctl``.

``wmrctl bench [--suite NAME|FILE] [--controllers all|a,b] [--budget N] [--seed S] [--no-tune]
[--bootstrap B] [--scheduler ...] [--workers W] --out DIR [--force]``: tune every controller on
the suite's training family by the same procedure and budget, score it on the held-out
families (:mod:`wmrctl.bench`), and write the leaderboard (:mod:`wmrctl.reporting.bench`) into
a staged folder (all of it appears, or nothing). A tqdm progress bar runs on stderr when stderr
is a terminal; the terminal gets the leaderboard table and the wall time (never written to a
file: the files are the same bytes for the same inputs, on every backend).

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
    common.add_controllers(p, default="all, every registered controller")
    p.add_argument(
        "--budget", default=str(d["budget"]), metavar="N",
        help=f"candidate evaluations per controller, >= the population (default {d['budget']})",
    )  # fmt: skip
    p.add_argument(
        "--seed", default="0", metavar="S",
        help="seed of the optimiser and of the bootstrap (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--population", default=str(d["population"]), metavar="P",
        help=f"candidates per generation, the same for every controller, >= {d['min_population']} "
        f"(default {d['population']})",
    )  # fmt: skip
    p.add_argument(
        "--no-tune", action="store_true",
        help="score the gains the suite's scenarios give (the controllers' defaults), untuned",
    )  # fmt: skip
    p.add_argument(
        "--bootstrap", default=str(d["bootstrap"]), metavar="B",
        help=f"bootstrap resamples of the intervals (default {d['bootstrap']})",
    )  # fmt: skip
    common.add_out(p)
    common.add_force(p)
    common.add_workers(p, help="worker processes (default: one per core for a big bench)")

    def run(args):
        from .. import registry

        names = common.controllers(args, default=registry.controller_names)
        population = common.integer("--population", args.population, d["min_population"])
        budget = common.integer("--budget", args.budget, population,
                                f"the population size ({population})")  # fmt: skip
        seed = common.integer("--seed", args.seed, 0)
        resamples = common.integer("--bootstrap", args.bootstrap, 1)
        execution = common.execution(args)
        import time

        from tqdm import tqdm

        from ..bench import SuiteError, load_suite, run_bench
        from ..bench.procedure import total_run_samples
        from ..output import staged_folder
        from ..reporting.bench import write_bench
        from ..reporting.bench_leaderboard import format_leaderboard

        try:
            suite = load_suite(args.suite)
        except SuiteError as exc:
            raise common.CommandError(str(exc)) from None
        from ..bench.procedure import estimate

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


COMMANDS = (cmd_bench,)
