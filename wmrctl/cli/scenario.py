"""The ``scenario`` subcommand of ``wmrctl``: print a scenario as TOML, every default filled in.

``wmrctl scenario [SCENARIO] [--reference KIND] [--disturbance KIND] [--sensor KIND]
[--plant MODEL]`` prints the scenario (default: the built-in one) with its reference,
disturbance, pose sensor or plant switched to another kind: a template with every key of that
kind, its default and its unit in a comment, ready to edit (a kind's keys differ: a circle has a
``radius``, a lemniscate an ``amplitude``). A kind the scenario already has keeps its values. An
unknown kind is one line listing the kinds, exit code 2.

Imports neither python-control nor matplotlib (tests/test_layers.py): reading, checking and
writing a scenario is the NumPy core's business. Controllers loaded with ``--plugin`` get their
sections printed too.
"""

from __future__ import annotations

import sys

from . import common

#: First line of what ``wmrctl scenario`` prints: a scenario to edit and run, not one that ran
#: (the files beside a run's results say "as run").
HEADER = "# wmrctl scenario, every default filled in. Units and meanings in the comments."

#: The kinds ``--help`` lists, without importing the scenario package at parser build (every
#: ``wmrctl`` run builds this parser). Run time checks against the scenario package's own tables
#: (:data:`wmrctl.scenario.REFERENCE_KINDS`, ...); tests/cli/test_cli.py checks that they agree.
HELP_KINDS = {
    "reference": ("lemniscate", "circle", "line", "waypoints"),
    "disturbance": ("none", "sinusoid", "step", "noise"),
    "sensor": ("none", "noise"),
    "plant": ("kinematic", "mujoco"),
}

#: option -> (scenario key it sets, what a value of it is called).
_OPTIONS = {
    "reference": ("reference.kind", "kind"),
    "disturbance": ("disturbance.kind", "kind"),
    "sensor": ("sensor.kind", "kind"),
    "plant": ("plant.model", "model"),
}

#: How each option's values change the printed sections.
_EFFECT = {
    "reference": "with that kind's keys and defaults",
    "disturbance": "with that kind's keys and defaults",
    "sensor": "with that kind's keys and defaults",
    "plant": "(the [mujoco] section is printed either way)",
}


def library_kinds():
    """``{option: names}`` from the scenario package: what ``--reference`` etc. accept."""
    from ..scenario import DISTURBANCE_KINDS, PLANT_MODELS, REFERENCE_KINDS, SENSOR_KINDS

    return {
        "reference": tuple(REFERENCE_KINDS),
        "disturbance": tuple(DISTURBANCE_KINDS),
        "sensor": tuple(SENSOR_KINDS),
        "plant": tuple(PLANT_MODELS),
    }


def overrides(args):
    """The scenario keys the options set, each value checked (a one-line error naming the
    option and every valid value; not argparse's two-line usage error)."""
    kinds = library_kinds()
    out = {}
    for option, (dotted, what) in _OPTIONS.items():
        value = getattr(args, option)
        if value is None:
            continue
        if value not in kinds[option]:
            from ..scenario.suggest import suggest

            valid = ", ".join(kinds[option])
            raise common.CommandError(
                f"--{option}: unknown {what} {value!r} ({what}s: {valid})"
                f"{suggest(value, kinds[option])}"
            )
        out[dotted] = value
    return out


def cmd_scenario(sub):
    """Add the ``scenario`` command to ``sub`` (the subcommands of the ``wmrctl`` parser)."""
    p = sub.add_parser(
        "scenario",
        help="print a scenario as TOML, every default filled in; a template for any reference, "
        "disturbance, sensor or plant kind",
    )
    p.add_argument("scenario", nargs="?", help="scenario TOML file (default: the built-in one)")
    for option, (dotted, what) in _OPTIONS.items():
        p.add_argument(
            f"--{option}", metavar=what.upper(),
            help=f"switch [{dotted.split('.')[0]}] {what} to {' | '.join(HELP_KINDS[option])} "
            f"{_EFFECT[option]} (default: the scenario's own)",
        )  # fmt: skip

    def run(args):
        from ..scenario import scenario_to_toml, with_overrides

        changes = overrides(args)  # bad options first: before reading the file
        if not changes:
            sys.stdout.write(scenario_to_toml(common.load(args.scenario), header=HEADER))
            return common.EXIT_OK
        from ..controllers.scenarios import load_scenario
        from ..engines.checks import preflight

        scenario = load_scenario(args.scenario)
        # with_overrides starts a section whose kind changes from the new kind's defaults, and
        # validates the result like a file (a MuJoCo timestep that does not divide dt is one
        # line); the preflight then checks the template's reference as a run would.
        options = ", ".join(f"--{o}" for o in _OPTIONS if getattr(args, o) is not None)
        scenario = with_overrides(scenario, changes, source=options)
        preflight(scenario, source=options)
        switched = ", ".join(f'{k} = "{v}"' for k, v in changes.items())
        sys.stdout.write(f"# template: {switched}; edit the values below\n")
        sys.stdout.write(scenario_to_toml(scenario, header=HEADER))
        return common.EXIT_OK

    return run


COMMANDS = (cmd_scenario,)
