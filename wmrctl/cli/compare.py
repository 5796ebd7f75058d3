"""The ``simulate`` and ``compare`` subcommands of ``wmrctl``.

* ``wmrctl simulate [SCENARIO] --controller NAME --out DIR``: one registered controller;
  ``timeseries.csv``, a one-row ``metrics.csv``, ``scenario.toml`` and the figures.
* ``wmrctl compare [SCENARIO] --out DIR [--controllers a,b,c | all]``: the paper's pair by
  default, any registered controllers on request; ``timeseries_<name>.csv`` per controller, one
  row per controller in ``metrics.csv``. On the MuJoCo plant (``--plant mujoco``) the kinematic
  plant is run too and shown beside it (``plants.csv``, ``plants.png``).

A controller whose own code fails (:class:`wmrctl.registry.UserCodeError`) is one line each and
exit code 4 (:data:`~wmrctl.cli.common.EXIT_USER_CODE`); nothing is written, unless
``--keep-going`` asks for the controllers that ran (``compare``).

Exit codes are :mod:`wmrctl.cli.common`'s.
"""

from __future__ import annotations

from . import common

#: Plant models of ``--plant`` (the names of :data:`wmrctl.scenario.PLANT_MODELS`; checked by
#: tests/cli/test_cli.py, so that ``--help`` need not import the scenario package).
PLANT_MODELS = ("kinematic", "mujoco")


def cmd_simulate(sub):
    """Add the ``simulate`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser("simulate", help="simulate one controller on a scenario")
    common.add_run_options(p)
    common.add_controller(p)
    common.add_quiet(p)

    def run(args):
        from ..output import staged_folder

        say = common.progress(args.quiet)
        controller = common.controller(args)
        scenario = common.load(args.scenario)
        (result,) = common.run_controllers(scenario, [controller], args.engine, progress=say)
        if say:
            say("writing files and figures")
        with staged_folder(args.out, args.force) as stage:
            table = common.write_run_files(stage, scenario, [result], suffix_by_controller=False)
        if say:
            say.done()
        print(common.summary(table))
        print(f"wrote {args.out}/")
        return common.finish([result])

    return run


def cmd_compare(sub):
    """Add the ``compare`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "compare", help="simulate several controllers (default: the paper's pair) and compare them"
    )
    common.add_run_options(p)
    common.add_controllers(p)
    common.add_workers(p, help="worker processes (default: one per run, at most one per core)")
    p.add_argument(
        "--plant", choices=PLANT_MODELS, default=None,
        help="override the scenario's [plant] model; with mujoco the kinematic plant is run too "
        "and shown side by side (plants.csv, plants.png)",
    )  # fmt: skip
    common.add_quiet(p)
    p.add_argument(
        "--keep-going", action="store_true",
        help="when a controller's own code fails (exit 4), still write the controllers that ran "
        "(default: write nothing)",
    )  # fmt: skip

    def run(args):
        from ..output import staged_folder

        say = common.progress(args.quiet)
        names = common.controllers(args)
        scenario = common.load(args.scenario)
        if args.plant is not None:
            from ..scenario import with_overrides

            scenario = with_overrides(scenario, {"plant.model": args.plant}, source="--plant")
        if scenario.plant.model == "mujoco":
            return _compare_plants(args, scenario, names, say)
        results, failed = _run_kept(scenario, names, args.engine, say)
        if failed and not (args.keep_going and results):
            return _failed(failed, False, getattr(args, "debug", False))
        if say:
            say("writing files and figures")
        with staged_folder(args.out, args.force) as stage:
            table = common.write_run_files(stage, scenario, results, suffix_by_controller=True)
        if say:
            say.done()
        print(f"scenario: {scenario.name}")
        print(common.summary(table))
        print(f"wrote {args.out}/")
        code = common.finish(results)
        return _failed(failed, True, getattr(args, "debug", False)) if failed else code

    return run


def _simulate_kept(scenario, controller, engine):
    """One controller's simulation, or the :class:`UserCodeError` of its code (a value, so that
    one controller's failure does not throw away the others' runs)."""
    from ..registry import UserCodeError

    try:
        return common._simulate_one(scenario, controller, engine)
    except UserCodeError as exc:
        return exc.in_task(f"{controller} run 0")


def _run_kept(scenario, names, engine, say=None):
    """The results of the controllers that ran, and the failures of the others' code."""
    from ..registry import UserCodeError

    outcomes = common.run_controllers(
        scenario, names, engine, progress=say, simulate=_simulate_kept
    )
    failed = [o for o in outcomes if isinstance(o, UserCodeError)]
    return [o for o in outcomes if not isinstance(o, UserCodeError)], failed


def _failed(failed, kept, debug):
    """One line per controller whose code failed (``--debug``: with its traceback); exit 4."""
    for exc in failed:
        common.warn(f"wmrctl: error: {exc}")
        if debug and exc.traceback:
            common.warn(exc.traceback.rstrip())
    if not kept:
        common.warn("wmrctl: nothing written (--keep-going writes the controllers that ran)")
    return common.EXIT_USER_CODE


def _compare_plants(args, scenario, names, say=None):
    """compare on the MuJoCo plant, and on the kinematic plant beside it (physics_report)."""
    from ..analysis import physics_report
    from ..core.csvfile import write_csv
    from ..output import staged_folder
    from ..reporting import physics
    from ..systems.mujoco_plant import MujocoPlant

    MujocoPlant(scenario)  # fail now, in one line, without mujoco or with a bad [mujoco] timestep
    if say:
        say("MuJoCo plant")
    results = common.run_controllers(scenario, names, args.engine, progress=say)
    kinematic = physics_report.plant_scenario(scenario, "kinematic")
    if say:
        say("kinematic plant")
    reference = common.run_controllers(kinematic, names, args.engine, progress=say)
    if say:
        say("writing files and figures")
    with staged_folder(args.out, args.force) as stage:
        common.write_run_files(stage, scenario, results, suffix_by_controller=True)
        for r in reference:
            path = stage / f"timeseries_{r.controller}_kinematic.csv"
            write_csv(r.timeseries, path, float_format="%.10g")
        table = physics.write_comparison(stage, results + reference)
    if say:
        say.done()
    print(f"scenario: {scenario.name} (MuJoCo plant, kinematic plant beside it)")
    print(physics.summary(table))
    print(f"wrote {args.out}/")
    for r in reference:
        if not r.ok:
            common.warn(f"wmrctl: {r.controller} (kinematic plant): {r.message}")
    code = common.finish(results)
    return common.EXIT_DIVERGED if not all(r.ok for r in reference) else code


COMMANDS = (cmd_simulate, cmd_compare)
