"""The ``tune`` subcommand of ``wmrctl``.

``wmrctl tune [SCENARIO] --controller NAME --budget N --seed S --out DIR``: tune one registered
controller's tunable parameters (its ``Controller.tunables``) by differential evolution on the Monte
Carlo training set of the scenario (:mod:`wmrctl.analysis.tuning`: the objective, the bounds and how
the budget is counted). Writes (:mod:`wmrctl.reporting.tuning`) ``tuned.toml``, ``history.csv`` and
``convergence.png`` into a staged folder (all of it appears, or nothing) and prints the result. A
tqdm progress bar runs on stderr when stderr is a terminal.

Exit codes are :mod:`wmrctl.cli.common`'s: 2 for bad input (one line: an unknown controller, a
budget below the population size, a malformed scenario), 3 when the tuned gains still diverge
on some training case (the files are still written; see ``diverged`` in ``history.csv``).
"""

from __future__ import annotations

import sys

from . import common

# The defaults of wmrctl.analysis.tuning, shown in --help without importing it (it imports the
# engines, hence python-control). Only the help text uses these: at run time an absent option
# takes tuning's own value. tests/cli/test_cli.py checks that they agree.
HELP_DEFAULTS = {
    "DEFAULT_POPULATION": 20,
    "MIN_POPULATION": 5,
    "DEFAULT_TRAINING_RUNS": 8,
    "effort_weight": 1.0,
    "limit_weight": 10.0,
}


def cmd_tune(sub):
    """Add the ``tune`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    d = HELP_DEFAULTS
    p = sub.add_parser(
        "tune",
        help="tune one controller's gains by differential evolution on a Monte Carlo training "
        "set (the same objective and budget for every controller)",
    )
    common.add_scenario(p)
    # Options are checked in run() so that every bad value is one line and exit code 2.
    common.add_controller(p, required=True)
    p.add_argument(
        "--budget", default="200", metavar="N",
        help="candidate parameter sets to evaluate, >= the population size (default 200)",
    )  # fmt: skip
    p.add_argument("--seed", default="0", metavar="S", help="optimiser seed (default 0)")
    p.add_argument(
        "--population", metavar="P",
        help=f"candidates per generation, >= {d['MIN_POPULATION']} "
        f"(default {d['DEFAULT_POPULATION']})",
    )  # fmt: skip
    p.add_argument(
        "--training-runs", metavar="M",
        help=f"Monte Carlo training cases (default {d['DEFAULT_TRAINING_RUNS']})",
    )  # fmt: skip
    p.add_argument(
        "--training-seed", metavar="T", help="seed of the training set (default: [montecarlo] seed)"
    )
    p.add_argument(
        "--effort-weight", metavar="W",
        help=f"weight of the effort term U [m·s] (default {d['effort_weight']:g})",
    )  # fmt: skip
    p.add_argument(
        "--limit-weight", metavar="W",
        help=f"weight of the limit-excess term S [m·s] (default {d['limit_weight']:g})",
    )  # fmt: skip
    common.add_out(p)
    common.add_force(p)
    common.add_workers(p, help="worker processes of the batch engine")

    def run(args):
        # The controller first: an unknown name is reported before the library is imported.
        controller = common.controller(args, required=True)
        from tqdm import tqdm

        from ..analysis import objective as objectives
        from ..analysis import tuning
        from ..output import staged_folder
        from ..reporting import tuning as tuning_report

        defaults = objectives.Objective()
        population = common.integer(
            "--population",
            args.population if args.population is not None else tuning.DEFAULT_POPULATION,
            tuning.MIN_POPULATION,
        )
        budget = common.integer(
            "--budget", args.budget, population, f"the population size ({population})"
        )
        seed = common.integer("--seed", args.seed, 0)
        training_runs = common.integer(
            "--training-runs",
            args.training_runs if args.training_runs is not None else tuning.DEFAULT_TRAINING_RUNS,
            1,
        )
        training_seed = (
            None
            if args.training_seed is None
            else common.integer("--training-seed", args.training_seed, 0)
        )
        execution = common.execution(args)
        objective = objectives.Objective(
            defaults.effort_weight
            if args.effort_weight is None
            else common.weight("--effort-weight", args.effort_weight),
            defaults.limit_weight
            if args.limit_weight is None
            else common.weight("--limit-weight", args.limit_weight),
        )
        scenario = common.load(args.scenario)
        from ..engines.budget import Estimate, batch_estimate

        samples = scenario.n_samples
        # A generation's runs are in memory at once (six signals kept for the costs); every
        # candidate's runs are simulated.
        generation = batch_estimate(
            "", population * training_runs, samples, 1, common.planned_workers(execution.workers), 6
        )
        common.check_budget(Estimate(
            f"tune {controller}: {budget} candidates x {training_runs} training runs x "
            f"{samples} samples", float(budget) * training_runs * samples, generation.bytes,
        ))  # fmt: skip
        total = budget * training_runs * scenario.n_samples
        # The bar is for a person watching: on stderr, and only when stderr is a terminal.
        with tqdm(
            total=total, unit="run-step", unit_scale=True, file=sys.stderr, leave=False,
            disable=not sys.stderr.isatty(), desc=f"tune {controller}",
        ) as bar:  # fmt: skip

            def progress(done, best):
                if best is not None:
                    bar.set_postfix_str(f"best J {best:.4g}", refresh=False)
                bar.update(done)

            result = tuning.tune(
                scenario, controller, budget, seed, population=population,
                training_runs=training_runs, training_seed=training_seed, objective=objective,
                execution=execution, progress=progress,
            )  # fmt: skip
        with staged_folder(args.out, args.force) as stage:
            tuning_report.write_tuning(result, stage)
        print(tuning_report.format_tuning(result))
        print(f"wrote {args.out}/ (tuned.toml, history.csv, convergence.png)")
        best = result.history.loc[result.history["objective"].idxmin()]
        if best["diverged"]:
            common.warn(
                f"wmrctl: {controller}: the tuned gains diverge on {int(best['diverged'])} "
                f"of {training_runs} training cases (see history.csv)"
            )
            return common.EXIT_DIVERGED
        # The tuned gains on the training cases with the checks of `wmrctl simulate`.
        checked = {s: n for s, n in result.status_counts.items() if s != "diverged"}
        return common.finish_statuses(
            {f"{controller} (tuned)": checked}, training_runs, "tuned.toml: simulate it",
            {f"{controller} (tuned)": result.messages},
        )  # fmt: skip

    return run


COMMANDS = (cmd_tune,)
