"""The ``montecarlo`` subcommand of ``wmrctl``.

``wmrctl montecarlo [SCENARIO] --runs N --seed S --out DIR [--controllers a,b | all]``: the
controllers (default: the paper's pair) on the cases sampled from the scenario's
``[montecarlo]`` ranges (:mod:`wmrctl.analysis.montecarlo`), simulated by the batch engine;
the files and the printed table are :mod:`wmrctl.reporting.montecarlo`'s.
Writes ``runs.csv``, ``summary.csv``, ``distributions.png`` and ``scenario.toml`` into a staged
folder (all of it appears, or nothing) and prints the summary table. A tqdm progress bar runs on
stderr when stderr is a terminal. Exit codes are :mod:`wmrctl.cli.common`'s: 2 for bad input
(one line), 3 when some runs diverged or the checks of ``wmrctl simulate`` found them unstable
or inaccurate (:mod:`wmrctl.engines.batch_checks`; the files are still written, with their
status, and one line per controller and status says why).
"""

from __future__ import annotations

import sys

from . import common


def cmd_montecarlo(sub):
    """Add the ``montecarlo`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "montecarlo",
        help="Monte Carlo robustness study: controllers on cases sampled from [montecarlo]",
    )
    common.add_scenario(p)
    p.add_argument("--runs", type=int, help="number of cases (default: [montecarlo] runs)")
    p.add_argument("--seed", type=int, help="sampling seed (default: [montecarlo] seed)")
    common.add_controllers(p)
    common.add_out(p)
    common.add_force(p)
    common.add_workers(p)
    common.add_kernel(p)

    def run(args):
        execution = common.execution(args)
        names = common.controllers(args)
        from tqdm import tqdm

        from ..analysis import montecarlo as mc
        from ..engines.budget import batch_estimate
        from ..output import staged_folder
        from ..reporting import montecarlo as mc_report

        scenario = mc.configure(common.load(args.scenario), args.runs, args.seed)
        runs, samples = scenario.montecarlo.runs, scenario.n_samples
        common.check_budget(batch_estimate(
            f"montecarlo: {len(names)} controllers x {runs} runs x {samples} samples", runs,
            samples, len(names), common.planned_workers(execution.workers),
        ))  # fmt: skip
        total = len(names) * runs * samples
        # The bars are for a person watching: on stderr, and only when stderr is a terminal.
        # The first counts the cases validated before any run steps (minutes for 10^6 runs).
        tty = sys.stderr.isatty()
        with tqdm(
            total=runs, unit="run", unit_scale=True, file=sys.stderr, leave=False,
            disable=not tty, desc="validating cases",
        ) as cases, tqdm(
            total=total, unit="run-step", unit_scale=True, file=sys.stderr, leave=False,
            disable=not tty, desc="montecarlo",
        ) as bar:  # fmt: skip

            def prepared(k):
                cases.update(k)
                if cases.n >= runs:
                    bar.reset()  # its clock (rate, time left) starts with the first step

            study = mc.run_study(
                scenario, controllers=names, kernel=args.kernel,
                execution=execution.with_progress(bar.update, prepare=prepared),
            )  # fmt: skip
        with staged_folder(args.out, args.force) as stage:
            mc_report.write_study(study, stage)
        print(mc_report.format_summary(study))
        print(f"simulated in {study.wall_time:.1f} s; wrote {args.out}/")
        return common.finish_statuses(
            study.status_counts, scenario.montecarlo.runs, "status in runs.csv", study.messages
        )

    return run


COMMANDS = (cmd_montecarlo,)
