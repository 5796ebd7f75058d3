"""The ``simulate`` and ``compare`` subcommands of ``wmrctl``.

* ``wmrctl simulate [SCENARIO] --controller NAME --out DIR``: one registered controller;
  ``timeseries.csv``, a one-row ``metrics.csv``, ``scenario.toml`` and the figures.
* ``wmrctl compare [SCENARIO] --out DIR [--controllers a,b,c | all]``: the paper's pair by
  default, any registered controllers on request; ``timeseries_<name>.csv`` per controller, one
  row per controller in ``metrics.csv``. On the MuJoCo plant (``--plant mujoco``) the kinematic
  plant is run too and shown beside it (``plants.csv``, ``plants.png``).

Exit codes are :mod:`wmrctl.cli.common`'s.
"""

from __future__ import annotations

from . import common

#: Plant models of ``--plant`` (the names of :data:`wmrctl.scenario.PLANT_MODELS`; checked by
#: tests/test_cli.py, so that ``--help`` need not import the scenario package).
PLANT_MODELS = ("kinematic", "mujoco")


def cmd_simulate(sub):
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
        results = common.run_controllers(scenario, names, args.engine, progress=say)
        if say:
            say("writing files and figures")
        with staged_folder(args.out, args.force) as stage:
            table = common.write_run_files(stage, scenario, results, suffix_by_controller=True)
        if say:
            say.done()
        print(f"scenario: {scenario.name}")
        print(common.summary(table))
        print(f"wrote {args.out}/")
        return common.finish(results)

    return run


def _compare_plants(args, scenario, names, say=None):
    """compare on the MuJoCo plant, and on the kinematic plant beside it (physics_report)."""
    from ..analysis import physics_report
    from ..output import staged_folder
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
            r.timeseries.to_csv(path, index=False, float_format="%.10g")
        table = physics_report.write_comparison(stage, results + reference)
    if say:
        say.done()
    print(f"scenario: {scenario.name} (MuJoCo plant, kinematic plant beside it)")
    print(physics_report.summary(table))
    print(f"wrote {args.out}/")
    for r in reference:
        if not r.ok:
            common.warn(f"wmrctl: {r.controller} (kinematic plant): {r.message}")
    code = common.finish(results)
    return common.EXIT_DIVERGED if not all(r.ok for r in reference) else code


COMMANDS = (cmd_simulate, cmd_compare)
