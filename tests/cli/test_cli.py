"""The ``wmrctl`` command: outputs of simulate/compare/scenario and every bad input."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from wmrctl.cli.main import main
from wmrctl.controllers.scenarios import parse_scenario
from wmrctl.core.metrics import COLUMNS
from wmrctl.engines.simulate import TIMESERIES_COLUMNS

from ..helpers import one_line_error

SHORT = 'name = "short"\n[simulation]\nduration = 3.0\n'


@pytest.fixture()
def short_file(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def test_compare_writes_every_file(tmp_path, short_file, capsys):
    """compare writes both time series, a two-row metrics.csv, the as-run scenario and PNGs."""
    out = tmp_path / "cmp"
    assert main(["compare", str(short_file), "--out", str(out), "--engine", "direct"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {
        "timeseries_fuzzy.csv",
        "timeseries_backstepping.csv",
        "metrics.csv",
        "scenario.toml",
    } <= names
    assert any(n.endswith(".png") for n in names)
    metrics = pd.read_csv(out / "metrics.csv")
    assert list(metrics["controller"]) == ["fuzzy", "backstepping"]
    assert list(metrics.columns) == ["controller", "status", *COLUMNS]
    assert (metrics["status"] == "ok").all()
    ts = pd.read_csv(out / "timeseries_fuzzy.csv")
    assert list(ts.columns[: len(TIMESERIES_COLUMNS)]) == list(TIMESERIES_COLUMNS)
    assert len(ts) == 301  # k = 0..N with N = 3.0 / 0.01
    # The as-run scenario reproduces the run: it parses back to the scenario that was run.
    assert parse_scenario((out / "scenario.toml").read_text()).simulation.duration == 3.0
    assert "iae_err_x" in capsys.readouterr().out


def test_simulate_writes_one_row(tmp_path, short_file):
    """simulate writes timeseries.csv and a one-row metrics.csv for the chosen controller."""
    out = tmp_path / "sim"
    code = main(["simulate", str(short_file), "--controller", "backstepping", "--out", str(out)])
    assert code == 0
    metrics = pd.read_csv(out / "metrics.csv")
    assert list(metrics["controller"]) == ["backstepping"]
    assert (out / "timeseries.csv").exists() and (out / "scenario.toml").exists()


def test_scenario_prints_a_loadable_builtin(capsys, paper):
    """``wmrctl scenario`` prints TOML that parses back to the built-in scenario."""
    assert main(["scenario"]) == 0
    assert parse_scenario(capsys.readouterr().out) == paper


BAD = [
    ("[foo]\nx = 1\n", "foo"),
    ("[simulation]\nbogus = 1\n", "bogus"),
    ("[simulation]\ndt = 'fast'\n", "dt"),
    ("[simulation]\ndt = -0.01\n", "dt"),
    ("[simulation]\nduration = 60.005\n", "duration"),
    ("[plant]\nuncertainty = nan\n", "uncertainty"),
    ("[backstepping]\nkx = inf\n", "kx"),
    ("[reference]\nkind = 'spiral'\n", "spiral"),
    ("[simulation\n", "invalid TOML"),
]


@pytest.mark.parametrize(("text", "needle"), BAD, ids=[b[1] for b in BAD])
def test_bad_scenarios_give_one_clear_line_and_no_files(tmp_path, text, needle):
    """A malformed scenario exits 2 with one stderr line naming file and key; nothing is written."""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "compare", str(path), "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "bad.toml" in lines[0] and needle in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_missing_file_is_a_clear_error(tmp_path, capsys):
    """A scenario path that does not exist is reported by name, exit code 2."""
    code = main(["compare", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "nope.toml" in err and len(err.splitlines()) == 1


def test_diverging_run_is_reported(tmp_path):
    """A run that blows up gets status = diverged in metrics.csv and exit code 3."""
    path = tmp_path / "wild.toml"
    path.write_text(
        "[simulation]\nduration = 20.0\ndt = 0.5\n"
        "[backstepping]\nkx = 30.0\nky = 400.0\nktheta = 60.0\n"
    )
    out = tmp_path / "o"
    code = main(
        [
            "simulate",
            str(path),
            "--controller",
            "backstepping",
            "--out",
            str(out),
            "--engine",
            "direct",
        ]
    )
    assert code == 3
    metrics = pd.read_csv(out / "metrics.csv")
    assert metrics.loc[0, "status"] == "diverged"


# --------------------------------------------------------------------------------------------------
# Controllers by name from the registry, and plug-ins

# A plug-in as a user writes it: one plain file, a stateless proportional law on the posture
# error (v = v_r cos e_theta + k e_x, w = w_r + v_r k_y e_y + k e_theta), exponentially stable
# about zero error for k, k_y > 0 and v_r > 0 (Samson 1993, the linear law of Klancar 2017).
PLUGIN = '''
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import Command, Controller, Presentation, Tunable
from wmrctl.scenario import Section, key


@dataclass(frozen=True)
class PConfig(Section):
    """Gains of the test law."""

    k: float = key(2.0, "1/s", "gain on e_x and e_theta")
    ky: float = key(8.0, "1/m^2", "gain on e_y, times v_r")


def law(step):
    g, r = step.gains, step.reference
    v = r.v * np.cos(step.e_theta) + g["k"] * step.e_x
    w = r.w + r.v * g["ky"] * step.e_y + g["k"] * step.e_theta
    return Command(v, w)


CONTROLLER = Controller(
    name="ptest", config=PConfig, law=law,
    presentation=Presentation(label="proportional (test plug-in)"),
    tunables=(Tunable("k", "k", 0.1, 10.0), Tunable("ky", "ky", 0.5, 50.0)),
)
'''


@pytest.fixture()
def plugin_file(tmp_path):
    """The test plug-in as a file; its controller is unregistered again after the test."""
    from wmrctl.registry import controller_names, unregister_controller

    path = tmp_path / "ptest_law.py"
    path.write_text(PLUGIN)
    yield path
    if "ptest" in controller_names():
        unregister_controller("ptest")


@pytest.mark.parametrize("where", ["before", "after"])
def test_plugin_controller_runs_in_compare_beside_the_pair(
    tmp_path, short_file, plugin_file, where
):
    """--plugin (before or after the command name) registers a file's controller; compare
    --controllers then runs it beside the paper's pair, in the order given, and it tracks
    (a stable law ends closer to the reference than it started: 0.5 m initial offset)."""
    out = tmp_path / "cmp"
    names = "backstepping,ptest,fuzzy"
    common = ["compare", str(short_file), "--out", str(out), "--engine", "direct"]
    plugin = ["--plugin", str(plugin_file)]
    argv = [*plugin, *common] if where == "before" else [*common, *plugin]
    assert main([*argv, "--controllers", names]) == 0
    metrics = pd.read_csv(out / "metrics.csv")
    assert list(metrics["controller"]) == names.split(",")
    ts = pd.read_csv(out / "timeseries_ptest.csv")
    err = np.hypot(ts["err_x"], ts["err_y"]).to_numpy()
    assert err[-1] < 0.5 * err[0]
    # The as-run scenario carries the plug-in's section, with its gains.
    assert "[ptest]" in (out / "scenario.toml").read_text()


def test_controllers_all_runs_every_registered_one(tmp_path, short_file, plugin_file):
    """--controllers all is every registered controller, built-ins and the plug-in, in
    registration order."""
    from wmrctl.registry import controller_names

    out = tmp_path / "all"
    argv = ["compare", str(short_file), "--out", str(out), "--engine", "direct"]
    assert main([*argv, "--plugin", str(plugin_file), "--controllers", "all"]) == 0
    assert list(pd.read_csv(out / "metrics.csv")["controller"]) == list(controller_names())
    assert "ptest" in controller_names()


def test_simulate_takes_a_plugin_controller(tmp_path, short_file, plugin_file):
    """simulate --controller accepts a controller registered by --plugin."""
    out = tmp_path / "sim"
    argv = ["simulate", str(short_file), "--controller", "ptest", "--out", str(out)]
    assert main([*argv, "--engine", "direct", "--plugin", str(plugin_file)]) == 0
    assert list(pd.read_csv(out / "metrics.csv")["controller"]) == ["ptest"]


UNKNOWN = [
    (["compare", "--controllers", "fuzzy,pid"], "--controllers"),
    (["compare", "--controllers", "fuzzy,,backstepping"], "--controllers"),
    (["simulate", "--controller", "pid"], "--controller"),
    (["montecarlo", "--controllers", "pid"], "--controllers"),
    (["animate", "--controllers", "pid"], "--controllers"),
    (["report", "--controllers", "pid"], "--controllers"),
    (["linearize", "--controllers", "pid"], "--controllers"),
    (["tune", "--controller", "pid"], "--controller"),
]


@pytest.mark.parametrize(("argv", "option"), UNKNOWN, ids=[" ".join(a) for a, _ in UNKNOWN])
def test_unknown_controller_is_one_line_naming_the_registered(tmp_path, capsys, argv, option):
    """An unknown controller name, in any command, is one line naming the option and every
    registered controller, exit 2, nothing written (names are checked at run time from the
    registry, not frozen in the parser)."""
    from wmrctl.registry import controller_names

    out = tmp_path / ("o.gif" if argv[0] == "animate" else "o")
    assert main([*argv, "--out", str(out)]) == 2
    err = one_line_error(capsys, option, *controller_names())
    assert "pid" in err or "empty" in err
    assert not out.exists()


BROKEN = [
    ("missing", None, "no such file"),
    ("syntax", "def law(:\n", "SyntaxError"),
    ("raises", "import numpy\nraise RuntimeError('no robot here')\n", "no robot here"),
    ("empty", "X = 1\n", "defines no"),
    (
        "contract",
        "from wmrctl import Controller\nfrom wmrctl.scenario import Section\n"
        "Controller(name='Bad Name', config=Section, law=print)\n",
        "Bad Name",
    ),
]


@pytest.mark.parametrize(("name", "text", "needle"), BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_plugin_is_one_line_exit_2(tmp_path, capsys, name, text, needle):
    """A plug-in that is missing, does not import, defines no Controller or breaks the contract
    is one line naming the file and the problem, exit 2, and the command does not run."""
    path = tmp_path / f"{name}.py"
    if text is not None:
        path.write_text(text)
    out = tmp_path / "o"
    assert main(["--plugin", str(path), "compare", "--out", str(out)]) == 2
    one_line_error(capsys, f"{name}.py", needle)
    assert not out.exists()


def test_plugin_module_name_that_does_not_import(tmp_path, capsys):
    """--plugin with a module name that cannot be imported is one line, exit 2."""
    assert main(["scenario", "--plugin", "wmrctl_no_such_plugin_module"]) == 2
    one_line_error(capsys, "wmrctl_no_such_plugin_module")


def test_scenario_prints_a_plugin_section(plugin_file, capsys):
    """``wmrctl scenario --plugin`` prints the plug-in's section with its defaults, and the
    printed TOML sets them back (the section is validated like a built-in one)."""
    assert main(["scenario", "--plugin", str(plugin_file)]) == 0
    text = capsys.readouterr().out
    assert "[ptest]" in text
    assert parse_scenario(text).controller_config("ptest").ky == 8.0


def test_run_controllers_any_number_in_order(paper, plugin_file):
    """run_controllers runs any number of controllers (here three, more than the two cores of
    the pool) and returns them in the order asked, equal to the runs one by one."""
    from wmrctl.cli import common
    from wmrctl.registry import load_plugin
    from wmrctl.scenario import with_overrides

    load_plugin(plugin_file)
    scenario = with_overrides(paper, {"simulation.duration": 1.0})
    names = ["ptest", "fuzzy", "backstepping", "ptest"]
    pooled = common.run_controllers(scenario, names, "direct", workers=2)
    alone = common.run_controllers(scenario, names, "direct", parallel=False)
    assert [r.controller for r in pooled] == names
    for a, b in zip(pooled, alone, strict=True):
        pd.testing.assert_frame_equal(a.timeseries, b.timeseries)


# --------------------------------------------------------------------------------------------------
# The package surface


def test_python_dash_m_wmrctl_runs_the_command_line(tmp_path):
    """``python -m wmrctl`` is the command line: --help exits 0 and lists every command, and a
    plug-in given before the command name is used by the command."""
    from wmrctl.cli.main import build_parser

    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "--help"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    _, runners = build_parser()
    assert set(runners) == {
        "simulate", "compare", "scenario", "report", "animate", "linearize", "montecarlo", "tune",
        "sweep", "bench",
    }  # fmt: skip
    for name in runners:
        assert name in proc.stdout
    path = tmp_path / "ptest_law.py"
    path.write_text(PLUGIN)
    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "--plugin", str(path), "scenario"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "[ptest]" in proc.stdout


def test_public_names_of_the_package():
    """Every public name of ``wmrctl`` resolves (lazily) to the object of its defining module,
    and the removed CONTROLLERS tuple is gone (names come from the registry)."""
    import wmrctl
    from wmrctl import registry
    from wmrctl.controllers import spec
    from wmrctl.controllers.scenarios import load_scenario
    from wmrctl.engines import simulate as sim

    for name in wmrctl.__all__:
        assert getattr(wmrctl, name) is not None, name
    assert wmrctl.simulate is sim.simulate and wmrctl.load_scenario is load_scenario
    assert wmrctl.register_controller is registry.register_controller
    assert wmrctl.Controller is spec.Controller
    assert issubclass(wmrctl.UnknownControllerError, ValueError)
    with pytest.raises(AttributeError):
        wmrctl.CONTROLLERS  # noqa: B018


def test_help_texts_mirror_the_library_defaults():
    """The values the parser shows or offers without importing the library (so that --help is
    fast) equal the library's own: the engines, the plant models, the scenario template's
    kinds and tune's defaults."""
    from wmrctl.analysis import tuning
    from wmrctl.analysis.objective import Objective
    from wmrctl.cli import common, compare, scenario, tune
    from wmrctl.controllers.builtin import PAPER_PAIR
    from wmrctl.engines.simulate import ENGINES
    from wmrctl.scenario import PLANT_MODELS

    assert common.ENGINES == tuple(ENGINES)
    assert common.PAPER_PAIR == PAPER_PAIR
    assert compare.PLANT_MODELS == tuple(PLANT_MODELS)
    assert scenario.HELP_KINDS == scenario.library_kinds()
    objective = Objective()
    assert tune.HELP_DEFAULTS == {
        "DEFAULT_POPULATION": tuning.DEFAULT_POPULATION,
        "MIN_POPULATION": tuning.MIN_POPULATION,
        "DEFAULT_TRAINING_RUNS": tuning.DEFAULT_TRAINING_RUNS,
        "effort_weight": objective.effort_weight,
        "limit_weight": objective.limit_weight,
    }


def test_report_shows_every_registered_controller_with_the_pair_first(plugin_file):
    """The report's controllers: every registered one by default; with --controllers, the
    paper's pair is always included (the report's claims are about its two roles), first."""
    from argparse import Namespace

    from wmrctl.cli.report import report_controllers
    from wmrctl.registry import controller_names, default_controllers, load_plugin

    load_plugin(plugin_file)
    pair = default_controllers()
    everything = report_controllers(Namespace(controllers=None))
    assert everything[:2] == pair and set(everything) == set(controller_names())
    assert report_controllers(Namespace(controllers="ptest")) == (*pair, "ptest")
    assert report_controllers(Namespace(controllers=f"ptest,{pair[1]}")) == (*pair, "ptest")


def test_spawned_workers_load_the_plugins_again(paper, plugin_file):
    """Worker processes that are spawned (macOS, Windows; Linux's default from Python 3.14 is
    forkserver) start with the built-ins only: run_controllers has them load every registered
    plug-in again (a scenario carries each one's section), so that a plug-in runs there and
    gives the numbers of a run in this process."""
    from wmrctl.cli import common
    from wmrctl.registry import load_plugin
    from wmrctl.scenario import with_overrides

    load_plugin(plugin_file)
    # Every registered plug-in (a scenario holds the section of each), the built-ins never.
    assert str(plugin_file.resolve()) in common.plugin_sources()
    assert not any("wmrctl/controllers" in s for s in common.plugin_sources())
    scenario = with_overrides(paper, {"simulation.duration": 0.5})
    names = ["ptest", "backstepping"]
    spawned = common.run_controllers(scenario, names, "direct", workers=2, start_method="spawn")
    alone = common.run_controllers(scenario, names, "direct", parallel=False)
    for a, b in zip(spawned, alone, strict=True):
        pd.testing.assert_frame_equal(a.timeseries, b.timeseries)


# --------------------------------------------------------------------------------------------------
# wmrctl scenario: a template for any reference, disturbance or plant kind


def _template(capsys, *options):
    assert main(["scenario", *options]) == 0
    return capsys.readouterr().out


def test_scenario_prints_a_template_for_every_kind(capsys, paper):
    """For every reference kind x disturbance kind x plant model of the scenario package, the
    printed template parses back to a scenario of exactly those kinds, each switched section
    holding that kind's defaults (nothing of the built-in lemniscate or sinusoid carried over),
    every key of it written with its unit in the comment, and everything else unchanged."""
    import dataclasses
    import itertools

    from wmrctl.scenario import DISTURBANCE_KINDS, PLANT_MODELS, REFERENCE_KINDS

    for ref, dist, plant in itertools.product(REFERENCE_KINDS, DISTURBANCE_KINDS, PLANT_MODELS):
        text = _template(capsys, "--reference", ref, "--disturbance", dist, "--plant", plant)
        sc = parse_scenario(text)
        assert sc.reference == REFERENCE_KINDS[ref]() or ref == paper.reference.kind
        assert sc.disturbance == DISTURBANCE_KINDS[dist]() or dist == paper.disturbance.kind
        assert sc.plant.model == plant and sc.simulation == paper.simulation
        assert sc.gains == paper.gains and sc.mujoco == paper.mujoco
        for name in ("reference", "disturbance"):
            body = text.split(f"\n[{name}]\n", 1)[1].split("\n[", 1)[0].splitlines()
            for f in dataclasses.fields(getattr(sc, name)):
                (line,) = [ln for ln in body if ln.startswith(f"{f.name} = ")]
                unit = f.metadata["unit"]
                assert f"# {unit} / " in line if unit else "# " in line, line


def test_scenario_template_from_a_file_keeps_the_kind_it_has(tmp_path, capsys):
    """A kind the file already has keeps the file's values; another kind starts from its own
    defaults (the file's circle radius is not a key of a line, and is not carried over)."""
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\n[reference]\nkind = "circle"\nradius = 2.5\n')
    same = parse_scenario(_template(capsys, str(path), "--reference", "circle"))
    assert same.reference.radius == 2.5 and same.name == "mine"
    line = parse_scenario(_template(capsys, str(path), "--reference", "line"))
    assert line.reference.kind == "line" and not hasattr(line.reference, "radius")


@pytest.mark.parametrize(
    ("option", "value", "what"),
    [("--reference", "spiral", "kinds"), ("--disturbance", "gust", "kinds"),
     ("--plant", "gazebo", "models"), ("--reference", "Circle", "kinds")],
)  # fmt: skip
def test_scenario_unknown_kind_is_one_line_listing_the_kinds(capsys, option, value, what):
    """An unknown kind for any of the template options (a case change included) is one line
    naming the option, the value and every valid one, exit 2, nothing on stdout."""
    from wmrctl.cli.scenario import library_kinds

    assert main(["scenario", option, value]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip()
    assert len(err.splitlines()) == 1 and option in err and repr(value) in err and what in err
    for kind in library_kinds()[option.lstrip("-")]:
        assert kind in err


def test_scenario_template_that_breaks_the_file_is_one_line(tmp_path, capsys):
    """A template the file cannot take is bad input in one line: --plant mujoco on a file whose
    dt is no whole number of MuJoCo timesteps names [mujoco] timestep, exit 2."""
    path = tmp_path / "coarse.toml"
    path.write_text("[simulation]\ndt = 0.0105\nduration = 1.05\n")
    assert main(["scenario", str(path), "--plant", "mujoco"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "timestep" in err and "--plant" in err


def test_scenario_prints_unset_keys_with_their_units(capsys):
    """Keys without a default value ([robot] v_max, w_max: no saturation) are printed commented
    out with their unit, so that setting one is one edit; the text still parses to the same
    scenario."""
    text = _template(capsys)
    assert "# v_max = (not set)  # m/s / " in text and "# w_max = (not set)  # rad/s / " in text
    assert parse_scenario(text).robot.v_max is None


# --------------------------------------------------------------------------------------------------
# --help: every option says what it does and its default


def _options():
    from wmrctl.cli.main import build_parser

    parser, _ = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                yield name, p, action


def test_every_option_has_help_and_states_its_default():
    """Every option of every command has a help text, and every option that has a default (not
    a flag, not a repeatable list) states it in --help: the words "default" appear in its
    formatted help line."""
    for name, p, action in _options():
        assert action.help, f"{name} {action.option_strings[0]}: no help text"
        if action.default not in (None, False, []) and action.nargs != 0:
            formatted = p._get_formatter()._expand_help(action)
            assert "default" in formatted, f"{name} {action.option_strings[0]}: {formatted}"


def test_simulate_controller_help_names_the_default_it_runs(tmp_path, short_file):
    """``simulate --help`` names the default controller from the registry (the paper's
    proposed controller), and simulate without --controller runs exactly that one."""
    from wmrctl.registry import paper_roles

    proposed = paper_roles()["proposed"]
    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "simulate", "--help"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    assert (
        f"--controller NAME the controller to run, any registered name (default: {proposed},"
        in text
    )
    out = tmp_path / "sim"
    assert main(["simulate", str(short_file), "--out", str(out), "--engine", "direct"]) == 0
    assert list(pd.read_csv(out / "metrics.csv")["controller"]) == [proposed]


# --------------------------------------------------------------------------------------------------
# Figures of simulate and compare: commands.png for both, the plant named on every one


@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_every_figure_names_its_plant_and_commands_show_the_limits(
    tmp_path, monkeypatch, command, plant
):
    """simulate and compare both write path.png, errors.png and commands.png; the title of each
    names the plant it shows (kinematic or MuJoCo), and commands.png draws the [robot] limits
    as horizontal lines at +-v_max and +-w_max."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    from wmrctl.reporting import plots

    path = tmp_path / "lim.toml"
    path.write_text(
        f'[simulation]\nduration = 1.0\n[plant]\nmodel = "{plant}"\n'
        "[robot]\nv_max = 0.4\nw_max = 1.5\n"
    )
    saved = {}
    real_save = plots.save

    def keep(fig, target, dpi=120):
        title = fig.get_suptitle() + " " + " ".join(ax.get_title() for ax in fig.axes)
        limits = [
            sorted({round(y, 9) for line in ax.get_lines() for y in line.get_ydata()
                    if len(set(line.get_ydata())) == 1 and len(line.get_ydata()) == 2})
            for ax in fig.axes
        ]  # fmt: skip
        saved[target.name] = (title, limits)
        real_save(fig, target, dpi)

    monkeypatch.setattr(plots, "save", keep)
    out = tmp_path / "o"
    argv = [command, str(path), "--out", str(out), "--engine", "direct"]
    if command == "simulate":
        argv += ["--controller", "backstepping"]
    assert main(argv) == 0
    assert {"path.png", "errors.png", "commands.png"} <= set(saved)
    name = {"kinematic": "kinematic plant", "mujoco": "MuJoCo physics plant"}[plant]
    for png in ("path.png", "errors.png", "commands.png"):
        assert name in saved[png][0], (png, saved[png][0])
        assert (out / png).stat().st_size > 0
    _, (v_lines, w_lines) = saved["commands.png"]
    assert v_lines == [-0.4, 0.4] and w_lines == [-1.5, 1.5]


def test_a_warning_on_the_command_line_is_one_line(monkeypatch, capsys):
    """A warning raised while a command runs (e.g. a Dask scheduler whose workers run several
    threads) prints as one line, ``wmrctl: warning: <message>``, without Python's file, line
    number and source line; the command still succeeds, and Python's own display is restored."""
    import warnings

    from wmrctl.cli import common

    real = common.load

    def load(path):
        warnings.warn("workers run 2 threads each", UserWarning, stacklevel=1)
        return real(path)

    monkeypatch.setattr(common, "load", load)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        before = warnings.showwarning
        assert main(["scenario"]) == 0
        assert warnings.showwarning is before
    err = capsys.readouterr().err.strip()
    assert err == "wmrctl: warning: workers run 2 threads each"
