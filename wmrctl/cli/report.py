"""The ``report``, ``animate`` and ``linearize`` subcommands of ``wmrctl``.

Exit codes and error handling are :mod:`wmrctl.cli.common`'s: bad input is one line and exit 2,
a run that is not a result (diverged, unstable, inaccurate) still writes its files and exits 3.

* ``wmrctl report [SCENARIO] --out DIR`` (``--out`` required): every registered controller
  (or ``--controllers``; the paper's pair is always included, since the report's claims are
  about its two roles) simulated, the claims judged (:func:`wmrctl.analysis.claims.judge`),
  the studies run (:func:`wmrctl.analysis.studies.run_all`) and the runs repeated on the other
  plant (:func:`wmrctl.analysis.physics_report.compare_plants`); then
  :func:`wmrctl.reporting.report.write_report` writes the results into a staged folder (all
  of it appears, or nothing). ``--quick`` cuts the runs to
  :data:`wmrctl.reporting.report.QUICK_DURATION_S` seconds and coarsens the studies (for tests;
  every file is still written, and the verdicts are provisional). ``--bench DIR`` adds the
  claims under equal tuning from a ``wmrctl bench`` result.
* ``wmrctl animate [SCENARIO] --out FILE.gif``: the controllers (default: the paper's pair)
  simulated, then :func:`wmrctl.reporting.animation.animate`.
* ``wmrctl linearize [SCENARIO] --out DIR``: the four studies of :mod:`wmrctl.analysis.studies`
  (default: every registered controller), written by :mod:`wmrctl.reporting.studies`.
"""

from __future__ import annotations

import math
from pathlib import Path

from . import common


def _all_registered():
    from ..registry import controller_names

    return controller_names()


def report_controllers(args):
    """``--controllers`` (default: all registered), the paper's pair first and always present."""
    from ..registry import default_controllers

    pair = default_controllers()
    names = common.controllers(args, default=_all_registered)
    return (*pair, *(n for n in names if n not in pair))


def cmd_report(sub):
    """Add the ``report`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "report", help="the paper-reproduction report: figures, animation, tables, verdicts"
    )
    # Required, as for every command: a default of reports/ made `report --quick --force`
    # overwrite the committed report with provisional short-run results.
    common.add_run_options(p)
    common.add_controllers(p, default="all registered; the paper's pair is always included")
    common.add_quick(p)
    common.add_quiet(p)
    p.add_argument(
        "--no-linearization", dest="linearization", action="store_false",
        help="leave out the four linearisation studies",
    )  # fmt: skip
    p.add_argument(
        "--bench", metavar="DIR",
        help="judge the claims under equal tuning on this `wmrctl bench` result too "
        "(default: none)",
    )  # fmt: skip

    def run(args):
        names = report_controllers(args)
        bench = None
        if args.bench is not None:
            from ..bench.claims import BenchReportError, bench_claims

            # Refused before the simulations, not after them.
            try:
                bench = (Path(args.bench), bench_claims(Path(args.bench)))
            except BenchReportError as exc:
                raise common.CommandError(str(exc)) from None
        from ..analysis.claims import judge
        from ..analysis.physics_report import compare_plants
        from ..output import staged_folder
        from ..reporting.report import provisional_reason, quick_scenario, write_report

        scenario = common.load(args.scenario)
        if args.quick:
            scenario = quick_scenario(scenario)
        say = common.progress(args.quiet)
        results, found = runs_and_studies(scenario, names, args.engine, args, say)
        runs = {r.controller: r for r in results}
        # Everything the report shows is computed here; the writer only draws and writes.
        provisional = provisional_reason(scenario) if args.quick else ""
        verdicts = judge(runs, provisional, bench=bench[1] if bench else None)
        if say:
            say("kinematic vs MuJoCo plant")
        plants = compare_plants(list(runs.values()))
        # merge: reports/ also holds the benchmarks, hardening, bench and stability-map results.
        with staged_folder(args.out, args.force, merge=True) as stage:
            write_report(
                stage, runs, verdicts, quick=args.quick, studies=found, plants=plants,
                bench=bench[0] if bench else None, progress=say,
            )  # fmt: skip
        if say:
            say.done()
        if args.quick:
            print("verdicts of a --quick report (short runs) are provisional:")
        for c in verdicts.claims:
            print(f"{c.claim}: {c.verdict}")
        print(f"wrote {args.out}/ (README.md)")
        return common.finish(results)

    return run


def _studies(scenario, quick):
    """The task of the linearisation studies (module level: a worker unpickles it by name)."""
    from ..analysis import studies

    return studies.run_all(scenario, quick=quick)


def runs_and_studies(scenario, names, engine, args, say=None):
    """The runs of ``names`` and (``args.linearization``) the four linearisation studies.

    The studies do not depend on the runs: with forked local workers (the default on Linux)
    they are one more task beside the runs, started first (the costliest), so that one worker
    computes them while the other takes the runs, instead of after all of them. Each task
    computes what it computed in this process (nothing is shared between them), so every
    number is the same; otherwise (spawned workers, which would import everything again, or
    ``--no-linearization``) the runs go as :func:`wmrctl.cli.common.run_controllers` sends them
    and the
    studies follow in this process.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    names : sequence of str
        The controllers to run.
    engine : {"interconnect", "direct"}
        Engine of the runs (the studies' confirmation runs keep their own default).
    args : argparse.Namespace
        The command's options: ``linearization`` and ``quick``.
    say : Progress, optional
        The command's progress lines (:func:`wmrctl.cli.common.progress`).

    Returns
    -------
    results : list of SimulationResult
        In the order of ``names``.
    studies : wmrctl.analysis.studies.Studies or None
    """
    from ..engines import simulate as _engines  # noqa: F401  (before any worker is forked)
    from ..engines.execution import Task, current_executor

    executor = current_executor()
    if not (args.linearization and common._forks(executor)):
        results = common.run_controllers(scenario, names, engine, progress=say)
        found = None
        if args.linearization:
            from ..analysis import studies

            if say:
                say("linearisation studies")
            found = studies.run_all(scenario, quick=args.quick, progress=say)
        return results, found
    tasks = [Task(_studies, (scenario, args.quick), runs=1, label="linearisation studies",
                  cost=1.0)]  # fmt: skip
    tasks += [Task(common._simulate_one, (scenario, c, engine), runs=1, label=f"{c} run 0")
              for c in names]  # fmt: skip
    step = None
    if say:
        say(
            f"simulating {', '.join(names)} ({engine} engine, "
            f"{scenario.simulation.duration:g} s) and the linearisation studies"
        )
        step = say.counter("tasks", len(tasks))
    found, *results = executor.run(tasks, progress=step, min_cost=0.0)
    return results, found


def cmd_animate(sub):
    """Add the ``animate`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "animate", help="a GIF of the robots (default: the paper's pair) following the reference"
    )
    common.add_scenario(p)
    # dest "gif": one file, not a folder (common.check_outputs checks each as such).
    common.add_out(p, dest="gif", help="output file, FILE.gif")
    common.add_force(p, help="replace an existing file")
    common.add_engine(p)
    common.add_controllers(p)
    p.add_argument("--fps", type=int, default=None, help="frames per second (default 10)")
    p.add_argument(
        "--every", type=int, default=None,
        help="samples per frame (default: at most 150 frames)",
    )  # fmt: skip
    common.add_quiet(p)

    def run(args):
        from ..reporting.animation import DEFAULT_FPS, animate

        path = Path(args.gif)  # checked before the run by common.check_outputs
        for name, value in (("--fps", args.fps), ("--every", args.every)):
            if value is not None and value < 1:
                raise common.CommandError(f"{name}: must be >= 1, got {value}")
        say = common.progress(args.quiet)
        names = common.controllers(args)
        scenario = common.load(args.scenario)
        results = common.run_controllers(scenario, names, args.engine, progress=say)
        if say:
            say("drawing the animation")
        try:
            animate(results, path, fps=args.fps or DEFAULT_FPS, every=args.every)
        except OSError as exc:
            raise common.CommandError(f"--out {path}: cannot write it: {exc.strerror}") from None
        if say:
            say.done()
        print(f"wrote {path}")
        return common.finish(results)

    return run


def cmd_linearize(sub):
    """Add the ``linearize`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "linearize", help="the four linearisation studies (plant, error dynamics, loops, dt)"
    )
    common.add_run_options(p)
    common.add_controllers(p, default="all registered")
    common.add_quick(p)
    common.add_quiet(p)

    def run(args):
        extra = {}
        if args.controllers is not None:
            # Without the option the studies' own default (every registered controller).
            extra["controllers"] = common.controllers(args)
        from ..analysis import studies
        from ..output import staged_folder
        from ..reporting.studies import write_studies

        scenario = common.load(args.scenario)
        if scenario.plant.model != "kinematic":
            raise common.CommandError(
                f"[plant] model = {scenario.plant.model!r}: the linearisation studies are of "
                "the kinematic plant of eq. (1)"
            )
        say = common.progress(args.quiet)
        with staged_folder(args.out, args.force) as stage:
            found = studies.run_all(
                scenario, quick=args.quick, engine=args.engine, progress=say, **extra,
            )  # fmt: skip
            write_studies(stage, found)
        if say:
            say.done()
        for line in boundary_lines(found.sampled):
            print(line)
        print(f"wrote {args.out}/ (README.md)")
        return common.EXIT_OK

    return run


def boundary_lines(sampled):
    """The terminal lines of study 4 (a :class:`wmrctl.analysis.studies.SampledDataStudy`):
    each controller's boundary, then the dt of no design.

    A missing boundary reads "no boundary found up to ... s" (never "dt < nan s"), and a ρ
    that does not exist (no design at the scenario's dt) "n/a".
    """
    from ..reporting.studies import no_design_lines

    out = []
    for name, dt_star in sampled.boundary.items():
        rho = sampled.rho_at_dt[name]
        rho_text = f"{rho:.6f}" if math.isfinite(rho) else "n/a"
        if math.isfinite(dt_star):
            where = f"stable for dt < {dt_star:.4g} s"
        else:
            where = sampled.boundary_missing[name]
        out.append(
            f"{name}: sampled loop, linearised about zero error, {where} "
            f"(rho_max at dt = {sampled.dt:g} s: {rho_text})"
        )
    return out + no_design_lines(sampled.no_design)


COMMANDS = (cmd_report, cmd_animate, cmd_linearize)
