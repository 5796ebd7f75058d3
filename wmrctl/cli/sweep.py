"""The ``sweep`` subcommand of ``wmrctl``.

``wmrctl sweep [SCENARIO] --grid KEY=start:stop:count --grid KEY=a,b,c [--grid ...] --controllers
a,b --seeds N [--metric NAME ...] --out DIR``: robustness maps (:mod:`wmrctl.analysis.sweep`), every
controller (default: the paper's pair) on every point of two or three grids, N runs per point on
cases sampled from ``[montecarlo]`` (none for N = 0 or 1). Writes (:mod:`wmrctl.reporting.sweep`)
``points.csv``, ``summary.csv``, ``map_<metric>.png`` per chosen metric (default ``rmse_ss_pos`` and
``diverged``) and ``scenario.toml`` into a staged folder (all of it appears, or nothing). A tqdm
progress bar runs on stderr when stderr is a terminal. Exit codes are :mod:`wmrctl.cli.common`'s: 2
for bad input (one line), 3 when some runs diverged (they are counted in ``summary.csv``) or the
checks of ``wmrctl simulate`` found them unstable or inaccurate (their ``status`` in
``points.csv``); the files are still written.
"""

from __future__ import annotations

import sys

from . import common


def cmd_sweep(sub):
    """Add the ``sweep`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "sweep", help="robustness maps: controllers on a grid of two or three scenario keys"
    )
    common.add_scenario(p)
    p.add_argument(
        "--grid", action="append", default=[], metavar="KEY=SPEC",
        help="a grid: KEY=start:stop:count, KEY=a,b,c or KEY=log:start:stop:count; KEY a dotted "
        "scenario key, or an element such as disturbance.amplitude[x] (two or three grids)",
    )  # fmt: skip
    p.add_argument(
        "--seeds", metavar="N", default="0",
        help="runs per grid point on cases sampled from [montecarlo] (default 0: none sampled)",
    )  # fmt: skip
    p.add_argument(
        "--metric", action="append", default=None, metavar="NAME",
        help="a metric to summarise and map (repeatable): a metrics.csv column, rmse_ss_pos "
        "(steady-state RMS position error [m]) or diverged (fraction); default rmse_ss_pos and "
        "diverged",
    )  # fmt: skip
    common.add_controllers(p)
    common.add_out(p)
    common.add_force(p)
    common.add_workers(p)
    common.add_kernel(p)

    def run(args):
        execution = common.execution(args)
        seeds = common.integer("--seeds", args.seeds, 0)
        names = common.controllers(args)
        from tqdm import tqdm

        from ..analysis import sweep as sw
        from ..output import staged_folder
        from ..reporting import sweep as sw_report

        scenario = common.load(args.scenario)
        grids = [sw.parse_grid(g) for g in args.grid]
        metrics = sw.check_metrics(args.metric)
        common.check_budget(
            sw.estimate(scenario, grids, names, seeds, common.planned_workers(execution.workers))
        )
        sw.check_grids(scenario, grids, names)
        total = sw.total_run_samples(scenario, grids, names, seeds)
        with tqdm(
            total=total, unit="run-step", unit_scale=True, file=sys.stderr, leave=False,
            disable=not sys.stderr.isatty(), desc="sweep",
        ) as bar:  # fmt: skip
            result = sw.run_sweep(
                scenario, grids, controllers=names, seeds=seeds, metrics=metrics,
                execution=execution.with_progress(bar.update), kernel=args.kernel,
            )  # fmt: skip
        with staged_folder(args.out, args.force) as stage:
            sw_report.write_sweep(result, stage)
        print(sw_report.format_sweep(result))
        print(f"simulated in {result.wall_time:.1f} s; wrote {args.out}/")
        runs = len(result.points) // len(names)
        return common.finish_statuses(
            result.status_counts, runs, "status in points.csv", result.messages
        )

    return run


COMMANDS = (cmd_sweep,)
