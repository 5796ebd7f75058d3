"""The ``tune`` subcommand of ``wmrctl``.

``wmrctl tune [SCENARIO] --controller NAME --budget N --seed S --out DIR``: tune one registered
controller's tunable parameters (its ``Controller.tunables``) by differential evolution on the Monte
Carlo training set of the scenario (:mod:`wmrctl.analysis.tuning`: the objective, the bounds and how
the budget is counted). Writes (:mod:`wmrctl.reporting.tuning`) ``tuned.toml``, ``history.csv`` and
``convergence.png`` into a staged folder (all of it appears, or nothing) and prints the result. A
tqdm progress bar runs on stderr when stderr is a terminal.

Issue 20's options (each off by default, so that a plain ``wmrctl tune`` writes the same bytes
as before): ``--population auto`` (``max(10·D, 20)`` for D tuned parameters), ``--converge``
(stop when the best has stalled and the population has gathered, the budget a cap;
``--convergence WINDOW,REL,SPREAD`` to set the rule), ``--tunables a,b`` (search only these),
``--bound NAME=LOWER:UPPER`` (other search bounds; repeatable), ``--seeds 0,1,2`` (one tuning per
optimiser seed on the same training set: ``seed_<S>/`` folders and ``seeds.csv``). With any of
the first four, ``generations.csv`` (best, median, spread per generation) is written too and
the summary and ``tuned.toml`` say whether the search converged before the cap and which
parameters ended at a bound.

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
    p.add_argument("--seed", metavar="S", help="optimiser seed (default 0)")
    p.add_argument(
        "--seeds", metavar="S1,S2,...",
        help="tune once per optimiser seed, on the same training set (not with --seed): "
        "one folder seed_<S> each and seeds.csv",
    )  # fmt: skip
    p.add_argument(
        "--population", metavar="P",
        help=f"candidates per generation, >= {d['MIN_POPULATION']}, or 'auto' for "
        f"max(10 x parameters, 20) (default {d['DEFAULT_POPULATION']})",
    )  # fmt: skip
    p.add_argument(
        "--converge", action="store_true",
        help="stop when converged (the best improves by < 0.1 %% over 5 generations and the "
        "population median is within 5 %% of the best); --budget is then a cap",
    )  # fmt: skip
    p.add_argument(
        "--convergence", metavar="WINDOW,REL,SPREAD",
        help="--converge with this rule: generations, relative improvement of the best, "
        "(median - best)/|best| of the population (e.g. 5,1e-3,0.05)",
    )  # fmt: skip
    p.add_argument(
        "--tunables", metavar="NAME1,NAME2,...",
        help="tune only these parameters (the others keep the scenario's values)",
    )  # fmt: skip
    p.add_argument(
        "--bound", action="append", metavar="NAME=LOWER:UPPER",
        help="other search bounds for one tuned parameter, in its unit (repeatable)",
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
        tunables = _names(args.tunables)
        try:
            dim = len(tuning.parameters(controller, tunables=tunables))
        except ValueError as exc:
            raise common.CommandError(f"--tunables: {str(exc).split(': ', 1)[-1]}") from None
        if args.population == "auto":
            population = auto_population(dim)
        elif args.population is not None and not args.population.strip().lstrip("-").isdigit():
            raise common.CommandError(
                f"--population: expected an integer >= {tuning.MIN_POPULATION} or 'auto', "
                f"got {args.population!r}"
            )
        else:
            population = common.integer(
                "--population",
                args.population if args.population is not None else tuning.DEFAULT_POPULATION,
                tuning.MIN_POPULATION,
            )
        budget = common.integer(
            "--budget", args.budget, population, f"the population size ({population})"
        )
        if args.seeds is not None and args.seed is not None:
            raise common.CommandError("--seeds: give either --seed or --seeds, not both")
        seeds = (
            [common.integer("--seed", args.seed if args.seed is not None else "0", 0)]
            if args.seeds is None
            else _seeds(args.seeds)
        )
        convergence = _convergence(args.converge, args.convergence)
        bounds = _bounds(args.bound)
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
        if bounds:
            try:
                tuning.parameters(controller, tunables=tunables, bounds=bounds, scenario=scenario)
            except ValueError as exc:
                raise common.CommandError(f"--bound: {exc}") from None
        from ..engines.budget import Estimate, batch_estimate

        samples = scenario.n_samples
        # A generation's runs are in memory at once (six signals kept for the costs); every
        # candidate's runs are simulated.
        generation = batch_estimate(
            "", population * training_runs, samples, 1, common.planned_workers(execution.workers), 6
        )
        common.check_budget(Estimate(
            f"tune {controller}: {len(seeds) * budget} candidates x {training_runs} training "
            f"runs x {samples} samples", float(len(seeds) * budget) * training_runs * samples,
            generation.bytes,
        ))  # fmt: skip
        total = len(seeds) * budget * training_runs * scenario.n_samples
        options = {
            "population": "auto" if args.population == "auto" else population,
            "training_runs": training_runs, "training_seed": training_seed,
            "objective": objective, "execution": execution, "convergence": convergence,
            "tunables": tunables, "bounds": bounds,
        }  # fmt: skip
        # The bar is for a person watching: on stderr, and only when stderr is a terminal.
        with tqdm(
            total=total, unit="run-step", unit_scale=True, file=sys.stderr, leave=False,
            disable=not sys.stderr.isatty(), desc=f"tune {controller}",
        ) as bar:  # fmt: skip

            def progress(done, best):
                if best is not None:
                    bar.set_postfix_str(f"best J {best:.4g}", refresh=False)
                bar.update(done)

            results = [
                tuning.tune(scenario, controller, budget, seed, progress=progress, **options)
                for seed in seeds
            ]
        with staged_folder(args.out, args.force) as stage:
            if args.seeds is None:
                tuning_report.write_tuning(results[0], stage)
            else:
                tuning_report.write_seeds(results, stage)
        for result in results:
            print(tuning_report.format_tuning(result))
        if args.seeds is None:
            names = ", ".join(tuning_report.written_files(results[0]))
            print(f"wrote {args.out}/ ({names})")
        else:
            from ..analysis.tuning_seeds import seed_spread

            print(seed_spread(results).text())
            print(f"wrote {args.out}/ (seeds.csv, seed_<S>/ for seeds {args.seeds})")
        diverging = []
        for result in results:
            best = result.history.loc[result.history["objective"].idxmin()]
            if best["diverged"]:
                where = "" if args.seeds is None else f" (seed {result.settings['seed']})"
                diverging.append(
                    f"wmrctl: {controller}{where}: the tuned gains diverge on "
                    f"{int(best['diverged'])} of {training_runs} training cases (see history.csv)"
                )
        if diverging:
            for line in diverging:
                common.warn(line)
            return common.EXIT_DIVERGED
        # The tuned gains on the training cases with the checks of `wmrctl simulate`.
        counts, messages = {}, {}
        for result in results:
            label = f"{controller} (tuned)" + (
                "" if args.seeds is None else f" seed {result.settings['seed']}"
            )
            counts[label] = {s: n for s, n in result.status_counts.items() if s != "diverged"}
            messages[label] = result.messages
        return common.finish_statuses(counts, training_runs, "tuned.toml: simulate it", messages)

    return run


def _names(text):
    """``--tunables a,b`` as a tuple of names, or None."""
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(","))
    if not all(names):
        raise common.CommandError(f"--tunables: expected NAME1,NAME2,..., got {text!r}")
    return names


def _seeds(text):
    """``--seeds 0,1,2`` as distinct integers >= 0."""
    seeds = [common.integer("--seeds", n.strip(), 0) for n in text.split(",")]
    if len(set(seeds)) != len(seeds):
        raise common.CommandError(f"--seeds: each seed at most once, got {text!r}")
    return seeds


def _convergence(flag, text):
    """``--converge`` / ``--convergence WINDOW,REL,SPREAD`` as a Convergence, or None."""
    from ..analysis.tuning_convergence import Convergence

    if text is None:
        return Convergence() if flag else None
    parts = text.split(",")
    if len(parts) != 3:
        raise common.CommandError(
            f"--convergence: expected WINDOW,REL,SPREAD (e.g. 5,1e-3,0.05), got {text!r}"
        )
    window = common.integer("--convergence (WINDOW)", parts[0].strip(), 1)
    try:
        rel, spread = float(parts[1]), float(parts[2])
        return Convergence(window, rel, spread)
    except ValueError as exc:
        raise common.CommandError(f"--convergence: {exc} (from {text!r})") from None


def _bounds(items):
    """``--bound NAME=LOWER:UPPER`` (repeatable) as ``{name: (lower, upper)}``, or None."""
    if not items:
        return None
    out = {}
    for item in items:
        name, _, pair = item.partition("=")
        lower, _, upper = pair.partition(":")
        try:
            values = (float(lower), float(upper))
        except ValueError:
            raise common.CommandError(
                f"--bound: expected NAME=LOWER:UPPER (e.g. kx=0.1:10), got {item!r}"
            ) from None
        if not name.strip() or name.strip() in out:
            raise common.CommandError(f"--bound: a name, each at most once, got {item!r}")
        out[name.strip()] = values
    return out


def auto_population(dim):
    """``--population auto`` (:func:`wmrctl.analysis.tuning_convergence.auto_population`)."""
    from ..analysis.tuning_convergence import auto_population as rule

    return rule(dim)


COMMANDS = (cmd_tune,)
