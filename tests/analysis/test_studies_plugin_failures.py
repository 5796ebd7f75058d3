"""Plug-ins failing where only the linearisation studies call them: one line, exit 4.

The controllers of ``tests/plugins/misbehaving_analysis.py`` simulate correctly at the scenario's
dt and initial pose; their setup fails at another dt, their initial state at another pose, their
analytic linearisation always. ``wmrctl linearize`` (and ``report``: the same studies) calls
them through the guarded calls of ``wmrctl/controllers/guarded.py``, as every engine does.
They are registered for this module only.
"""

from pathlib import Path

import pytest

from wmrctl.analysis import linearize as L
from wmrctl.cli.common import EXIT_BAD_INPUT, EXIT_USER_CODE
from wmrctl.cli.main import main
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.registry import (
    PluginError,
    UserCodeError,
    get_controller,
)
from wmrctl.scenario import with_overrides
from wmrctl.systems import stability as S

from ..helpers import one_line_error, plugin_registered

PLUGIN = Path(__file__).parents[1] / "plugins" / "misbehaving_analysis.py"
SCENARIO = "[simulation]\nduration = 2.0\ndt = 0.01\ninitial_pose = [0.0, 0.0, 0.0]\n"


@pytest.fixture(scope="module", autouse=True)
def misbehaving():
    """The misbehaving controllers, registered for this module only."""
    with plugin_registered(PLUGIN) as module:
        yield module


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "sc.toml"
    path.write_text(SCENARIO, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize(
    ("controller", "needles"),
    [
        ("setup_at_dt", ["setup (at dt = ", "raised RuntimeError: no table for dt", ".py:"]),
        ("state_at_start", ["initial_state raised KeyError: 'pose'", ".py:"]),
        ("lin_raises", ["linearization raised TypeError: linearization is broken", ".py:"]),
        ("design_at_dt", ["setup failed at dt = ", "gain design failed"]),
    ],
)
def test_linearize_quick_with_a_plugin_failing_in_the_studies_is_one_line_exit_4(
    controller, needles, scenario_file, tmp_path, capsys
):
    """Issue 18, items 9/10: a plug-in's setup, initial state or linearisation hook failing in
    the linearisation studies is the one-line user-code failure every engine gives (exit 4,
    naming the controller, what failed and the user's file:line), with nothing written (was:
    a traceback); a setup raising ValueError is ``setup failed`` (exit 2), as in the engines."""
    out = tmp_path / "lin"
    argv = ["--plugin", str(PLUGIN), "linearize", scenario_file, "--quick", "--quiet",
            "--controllers", controller, "--out", str(out)]  # fmt: skip
    expected = EXIT_BAD_INPUT if controller == "design_at_dt" else EXIT_USER_CODE
    assert main(argv) == expected
    one_line_error(capsys, f"controller {controller!r}", *needles)
    assert not out.exists()


def test_the_study_calls_raise_user_code_errors_and_a_value_error_setup_is_bad_input():
    """The guarded calls are the studies' own (not only the command line's handler): the
    operating point and the setup at another dt raise :class:`UserCodeError`; a plug-in's setup
    raising ValueError is ``setup failed at dt = ...`` (:class:`PluginError`, exit 2), as
    ``Controller.make_setup`` says it in the engines."""
    sc = with_overrides(load_scenario(), {"simulation.dt": 0.01})
    spec = get_controller("state_at_start")
    with pytest.raises(UserCodeError, match="initial_state raised KeyError"):
        S.tracking_state(spec, sc.controller_config(spec), [0, 0, 0, 1, 0], [1, 1, 0, 1, 0])
    spec = get_controller("setup_at_dt")
    assert L._setup(spec, sc, 0.01) is None
    with pytest.raises(UserCodeError, match=r"setup \(at dt = 0.02 s\) raised RuntimeError"):
        L._setup(spec, sc, 0.02)
    with pytest.raises(PluginError, match=r"setup failed at dt = 0.02 s: gain design failed"):
        L._setup(get_controller("design_at_dt"), sc, 0.02)
