"""Plug-ins that misbehave: told where and when, never a traceback, a hang or a silent success.

The controllers of ``tests/plugins/misbehaving.py`` are loaded through the public path (as
``--plugin`` loads them) for this module only and unregistered after it, so that the rest of the
suite sees the registry it expects.
"""

from pathlib import Path

import numpy as np
import pytest

import wmrctl
from wmrctl.cli.common import EXIT_BAD_INPUT, EXIT_USER_CODE
from wmrctl.cli.main import main
from wmrctl.engines.batch import run_batch
from wmrctl.registry import (
    PluginError,
    UserCodeError,
    unregister_controller,
)
from wmrctl.scenario import with_overrides

from ..helpers import one_line_error, plugin_registered, python_sigint

PLUGIN = Path(__file__).parents[1] / "plugins" / "misbehaving.py"
SCENARIO = "[simulation]\nduration = 0.5\n"


@pytest.fixture(scope="module", autouse=True)
def misbehaving():
    """The misbehaving controllers, registered for this module only."""
    with plugin_registered(PLUGIN) as module:
        yield module


@pytest.fixture(scope="module")
def paper(misbehaving):
    """The built-in scenario, with the misbehaving controllers' sections: this module's own (the
    session's ``paper`` must not hold sections of controllers unregistered after it)."""
    return wmrctl.load_scenario()


@pytest.fixture(scope="module")
def tiny(paper):
    """The paper scenario cut to 0.5 s: the late controllers misbehave from 0.2 s."""
    return with_overrides(paper, {"simulation.duration": 0.5})


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "sc.toml"
    path.write_text(SCENARIO, encoding="utf-8")
    return str(path)


def _late_laws():
    import importlib.util

    spec = importlib.util.spec_from_file_location("misbehaving_names", PLUGIN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return list(mod.LATE_LAWS)


LATE = _late_laws()


@pytest.mark.parametrize("engine", ["direct", "interconnect"])
@pytest.mark.parametrize("name", LATE)
def test_a_law_that_fails_after_the_first_sample_is_one_line(
    capsys, tmp_path, scenario_file, name, engine
):
    """simulate: a law that raises, returns a string, None, a complex number or a new shape,
    drops its signal, calls sys.exit(0) or raises KeyboardInterrupt at t = 0.2 s is exit 4 and
    one line naming the controller, the run and the sample time; nothing is written (was: a
    ChunkError traceback, or exit 0 having written nothing for sys.exit)."""
    out = tmp_path / "o"
    argv = ["--plugin", str(PLUGIN), "simulate", scenario_file, "--controller", name]
    code = main([*argv, "--out", str(out), "--engine", engine])
    assert code == EXIT_USER_CODE
    err = one_line_error(capsys, f"controller {name!r}", "run 0", "t = 0.2 s")
    assert "misbehaving.py:" in err
    assert not out.exists()


def test_animate_fails_in_one_line_too(capsys, tmp_path, scenario_file):
    """animate (as linearize and report: the same simulations) gives the same line, exit 4,
    and no GIF."""
    argv = ["--plugin", str(PLUGIN), "animate", scenario_file, "--controllers", "none_late"]
    assert main([*argv, "--out", str(tmp_path / "a.gif")]) == EXIT_USER_CODE
    one_line_error(capsys, "'none_late'", "t = 0.2 s", "NoneType")
    assert not (tmp_path / "a.gif").exists()


def test_the_line_names_the_users_file_and_line_and_debug_adds_the_traceback(
    capsys, tmp_path, scenario_file
):
    """The one line gives file:line of the raise in the user's code; --debug prints the
    traceback after it (the traceback text crosses the worker-process boundary)."""
    import linecache

    argv = ["--plugin", str(PLUGIN), "simulate", scenario_file, "--controller", "raises_late"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == EXIT_USER_CODE
    err = one_line_error(capsys, "ZeroDivisionError")
    line = int(err.rsplit("misbehaving.py:", 1)[1].rstrip(")"))
    assert "the line a failure must name" in linecache.getline(str(PLUGIN), line)
    assert main(["--debug", *argv, "--out", str(tmp_path / "o")]) == EXIT_USER_CODE
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "1.0 / 0.0" in err


@pytest.mark.parametrize("name", ["drops_late", "complex_late", "exits_late"])
def test_the_batch_engine_checks_every_sample(capsys, tmp_path, scenario_file, name):
    """montecarlo: a law that drops a declared signal, turns complex or exits late is exit 4
    and one line naming the runs (was: silently accepted, or a hung pool for sys.exit)."""
    argv = ["--plugin", str(PLUGIN), "montecarlo", scenario_file, "--controllers", name]
    code = main([*argv, "--runs", "3", "--out", str(tmp_path / "o")])
    assert code == EXIT_USER_CODE
    one_line_error(capsys, f"controller {name!r}", "runs 0-2", "t = 0.2 s")
    assert not (tmp_path / "o").exists()


def test_compare_writes_nothing_unless_keep_going(capsys, tmp_path, scenario_file):
    """compare: a failing controller is one line each and exit 4; nothing is written, and with
    --keep-going the controllers that ran are written (was: exit 2, every result thrown
    away). The runs go to worker processes, where sys.exit must not kill or hang the pool."""
    argv = ["--plugin", str(PLUGIN), "compare", scenario_file, "--engine", "direct"]
    argv += ["--controllers", "backstepping,exits_late,raises_late"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == EXIT_USER_CODE
    err = capsys.readouterr().err
    assert "'exits_late'" in err and "'raises_late'" in err and "Traceback" not in err
    assert not (tmp_path / "a").exists()
    assert main([*argv, "--out", str(tmp_path / "b"), "--keep-going"]) == EXIT_USER_CODE
    assert (tmp_path / "b" / "timeseries_backstepping.csv").is_file()
    assert not (tmp_path / "b" / "timeseries_raises_late.csv").exists()


def test_a_keyboard_interrupt_of_the_law_is_its_failure_in_a_python_session_an_interrupt(tiny):
    """In a Python session (Python's own Ctrl-C handler) a KeyboardInterrupt may be Ctrl-C, so
    it propagates; SystemExit is always the controller's failure, never an exit."""
    with python_sigint(), pytest.raises(KeyboardInterrupt):
        wmrctl.simulate(tiny, "interrupts_late", engine="direct", checks=False)
    with pytest.raises(UserCodeError, match="SystemExit"):
        wmrctl.simulate(tiny, "exits_late", engine="direct", checks=False)


def test_a_law_that_mixes_runs_is_refused_at_first_use(capsys, tmp_path, scenario_file):
    """A law that uses run 0's gain for every run (np.ravel(g[k])[0]) is refused before any
    run: the first-use check runs two runs of different gains against each alone (was:
    a sweep cell got another cell's numbers)."""
    argv = ["--plugin", str(PLUGIN), "simulate", scenario_file, "--controller", "mixes_runs"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    one_line_error(capsys, "'mixes_runs'", "run 1 of a batch of two runs", "alone")


@pytest.mark.parametrize("name", ["writes_g", "writes_e"])
def test_a_law_cannot_write_into_its_inputs(tiny, name):
    """The law gets read-only views of g, e, q, z on every engine: writing into them is one
    line naming the controller (was: the engines disagreed silently)."""
    for call in (
        lambda: wmrctl.simulate(tiny, name, engine="direct", checks=False),
        lambda: wmrctl.simulate(tiny, name, engine="interconnect", checks=False),
        lambda: run_batch(tiny, name, n_runs=2),
        lambda: wmrctl.stepped_controller(tiny, name).step(0.0, (0.0, 0.0, 0.0)),
    ):
        with pytest.raises(UserCodeError, match="read-only") as err:
            call()
        assert "\n" not in str(err.value) and name in str(err.value)


def test_the_engines_inputs_are_not_changed_by_a_law(tiny):
    """The read-only views cost the engine nothing in numbers: a batch of two equal runs still
    equals the run alone to 1e-9 (the guarded calls change no value)."""
    alone = wmrctl.simulate(tiny, "backstepping", engine="direct", checks=False).timeseries
    batch = run_batch(tiny, "backstepping", n_runs=2, record=["x", "w"])
    for col in ("x", "w"):
        assert np.max(np.abs(batch.signals[col][:, 1] - alone[col].to_numpy())) < 1e-9


def test_math_on_a_batch_says_the_law_was_called_on_a_batch(tiny):
    """math.cos on a batch: the line says the law was called with e of shape (2, 3) and must
    broadcast over runs, and where to read (was: only "only 0-dimensional arrays ...")."""
    with pytest.raises(UserCodeError) as err:
        wmrctl.simulate(tiny, "math_cos", engine="direct", checks=False)
    text = str(err.value)
    assert "error of shape (2, 3)" in text and "broadcast over runs" in text
    assert "docs/adding-a-controller.md" in text and "misbehaving.py:" in text


def test_a_law_that_reads_the_pose_as_the_error_is_refused_at_first_use(tiny):
    """The pose where the error is meant (``pose_as_error``): the first-use check runs the law
    again in a world frame shifted by a fixed (dx, dy), the command changes, and the plug-in is
    refused in one line saying to read step.error, not step.pose (was: wrong numbers)."""
    with pytest.raises(PluginError, match="reads step.error, not step.pose") as err:
        wmrctl.simulate(tiny, "pose_as_error", engine="direct", checks=False)
    assert "\n" not in str(err.value) and "'pose_as_error'" in str(err.value)
    assert "uses_world_position=True" in str(err.value)


def test_user_code_error_survives_pickling():
    """The error crosses process boundaries (pool, Dask) with its fields and its line."""
    import pickle

    exc = UserCodeError("c", "the law raised X", 0.25, "f.py:3", "tb", raised="X")
    back = pickle.loads(pickle.dumps(exc.in_task("c runs 0-9")))
    assert str(back) == str(exc) and "runs 0-9" in str(back) and back.traceback == "tb"


def test_plugin_error_is_still_bad_input():
    """A contract breach found before any run stays a PluginError (exit 2), not exit 4."""
    assert issubclass(PluginError, ValueError) and not issubclass(UserCodeError, ValueError)


# ----------------------------------------------------------------------------------------------
# Names, sections, signs and plug-in imports


def test_a_section_of_a_plugin_not_loaded_says_so(capsys, tmp_path):
    """`unknown section [prop]` (a plug-in's section, --plugin forgotten) hints that a plug-in
    may define it; a typo of a known section gets "did you mean" instead."""
    path = tmp_path / "s.toml"
    path.write_text("[prop]\nk = 1\n", encoding="utf-8")
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    one_line_error(capsys, "unknown section [prop]", "plug-in", "--plugin")
    path.write_text("[fuzy]\nkv = 1\n", encoding="utf-8")
    assert main(["simulate", str(path), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    one_line_error(capsys, "unknown section [fuzy]", "did you mean 'fuzzy'?")


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--controller", "fuzy"], "did you mean 'fuzzy'?"),
        (["simulate", "--controller", "Fuzzy"], "did you mean 'fuzzy'?"),
        (["compare", "--controllers", "fuzzy,backsteping"], "did you mean 'backstepping'?"),
        (["scenario", "--reference", "Circle"], "did you mean 'circle'?"),
    ],
)
def test_did_you_mean_for_names_and_kinds(capsys, tmp_path, argv, needle):
    """A misspelt or wrongly-cased controller name or kind: one line with the closest name."""
    if argv[0] != "scenario":
        argv = [*argv, "--out", str(tmp_path / "o")]
    assert main(argv) == EXIT_BAD_INPUT
    one_line_error(capsys, needle)


def test_did_you_mean_for_keys_and_kinds_in_a_file(paper):
    """A misspelt key or kind in a scenario names the closest one; a far one gets no guess."""
    with pytest.raises(wmrctl.ScenarioError, match=r"kvv: unknown key .*did you mean 'kv'\?"):
        wmrctl.parse_scenario("[fuzzy]\nkvv = 1.0\n")
    with pytest.raises(wmrctl.ScenarioError, match=r"did you mean 'circle'\?"):
        wmrctl.parse_scenario('[reference]\nkind = "circel"\n')
    with pytest.raises(wmrctl.ScenarioError) as err:
        wmrctl.parse_scenario("[fuzzy]\nzzzzzz = 1.0\n")
    assert "did you mean" not in str(err.value)


@pytest.mark.parametrize(
    "override", [{"fuzzy.kv": -1.0}, {"fuzzy.kw": -0.5}, {"fuzzy.gamma": [0.5, -0.1]}]
)
def test_fuzzy_gains_have_a_physical_sign(paper, override):
    """[fuzzy] kv, kw and gamma are refused below 0 (a negative output gain is positive
    feedback); every other built-in gain was already bounded (was: accepted silently)."""
    (dotted,) = override
    with pytest.raises(wmrctl.ScenarioError, match=rf"\[fuzzy\] {dotted.split('.')[1]}: .*>= 0"):
        with_overrides(paper, override)


def test_every_builtin_gain_has_a_lower_bound():
    """No built-in controller key that is a gain accepts every real number: each has a bound
    (its sign), so a negative gain is one line, not a run of positive feedback."""
    import dataclasses

    from wmrctl.registry import controllers

    for spec in controllers():
        if not spec.config.__module__.startswith("wmrctl."):
            continue
        for f in dataclasses.fields(spec.config):
            if f.name in {k for k, _ in spec._gains.values()}:
                value = getattr(spec.config(), f.name)
                bad = tuple(-1.0 for _ in value) if isinstance(value, tuple) else -1.0
                with pytest.raises(wmrctl.ScenarioError, match=f.name):
                    spec.config(**{f.name: bad})


def test_a_controller_named_all_is_refused():
    """`--controllers all` selects every controller, so no controller may be named `all`."""
    from wmrctl.controllers import Controller, get_controller

    b = get_controller("backstepping")
    with pytest.raises(PluginError, match="reserved"):
        Controller(name="all", config=b.config, law=b.law)


def test_replacing_a_builtin_warns():
    """register_controller(..., replace=True) over a built-in is allowed, never silent."""
    from wmrctl.controllers import Controller, get_controller
    from wmrctl.registry import register_controller

    original = get_controller("backstepping")
    clone = Controller(name="backstepping", config=original.config, law=original.law)
    try:
        with pytest.warns(UserWarning, match="replaces the built-in"):
            register_controller(clone, replace=True)
    finally:
        register_controller(original, replace=True)
    assert get_controller("backstepping") is original


def test_a_plugin_that_prints_at_import_keeps_stdout_clean(capsys, tmp_path):
    """A plug-in's import-time print goes to stderr: `wmrctl --plugin p.py scenario > f.toml`
    writes valid TOML (was: the print landed in the file)."""
    import tomllib

    plugin = tmp_path / "noisy_plugin.py"
    plugin.write_text(
        "print('hello from the plug-in')\n"
        "from wmrctl.controllers import Controller, get_controller\n"
        "b = get_controller('backstepping')\n"
        "CONTROLLER = Controller(name='noisy_test', config=b.config, law=b.law)\n",
        encoding="utf-8",
    )
    try:
        assert main(["--plugin", str(plugin), "scenario"]) == 0
        out, err = capsys.readouterr()
        assert "hello" in err and "hello" not in out
        assert "noisy_test" in tomllib.loads(out)
    finally:
        unregister_controller("noisy_test")
