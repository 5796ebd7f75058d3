"""The controller interface v2 (issue 19): the typed step, the named command, the v1 adapter,
the smaller Controller, Linearization.static and the public schema checks."""

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

import wmrctl
from wmrctl.controllers import (
    AnalysisHooks,
    Command,
    Controller,
    Linearization,
    PluginError,
    Presentation,
    get_controller,
    register_controller,
    unregister_controller,
)
from wmrctl.controllers.backstepping import BacksteppingConfig, backstepping
from wmrctl.controllers.guarded import make_step
from wmrctl.core.trajectory import ReferenceSample
from wmrctl.registry import UserCodeError
from wmrctl.scenario import ScenarioError, Section, between, ge, gt, key, le, with_overrides


def _v1_law(t, e, r, q, z, g, s):
    v, w = backstepping(e, r[3], r[4], g["kx"], g["ky"], g["ktheta"])
    return v, w, {}


def _v2_law(step):
    g, r = step.gains, step.reference
    return Command(*backstepping(step.error, r.v, r.w, g["kx"], g["ky"], g["ktheta"]))


@dataclass(frozen=True)
class _Gains(Section):
    """A gain and a state for the tests."""

    k: float = key(1.0, "1/s", "gain on e_x", ge(0))


def _registered(spec, duration=0.3):
    register_controller(spec)
    return with_overrides(wmrctl.load_scenario(), {"simulation.duration": duration})


def test_a_law_gets_every_field_of_the_step_by_name():
    """The step names t, dt, the error (and e_x, e_y, e_theta), the reference sample's fields,
    the pose, the state columns by name, the gains and the setup; it is immutable."""
    spec = Controller(
        name="fields_test", config=_Gains, law=_v2_law, states=("a", "b"),
        update=lambda step, sent: step.state.array,
    )  # fmt: skip
    r = np.array([1.0, 2.0, 0.5, 0.4, 0.1])
    q = np.array([[1.1, 1.9, 0.4], [0.9, 2.1, 0.6]])
    z = np.array([[1.0, 2.0], [3.0, 4.0]])
    step = make_step(spec, 0.25, 0.01, np.ones((2, 3)) * [0.1, 0.2, 0.3], r, q, z, {"k": 1.0}, "s")
    assert (step.t, step.dt, step.setup, step.gains["k"]) == (0.25, 0.01, "s", 1.0)
    assert isinstance(step.reference, ReferenceSample)
    assert (step.reference.x, step.reference.y, step.reference.theta) == (1.0, 2.0, 0.5)
    assert (step.reference.v, step.reference.w) == (0.4, 0.1)
    np.testing.assert_array_equal(step.e_x, [0.1, 0.1])
    np.testing.assert_array_equal(step.e_theta, [0.3, 0.3])
    np.testing.assert_array_equal(step.pose, q)
    np.testing.assert_array_equal(step.state["b"], [2.0, 4.0])
    np.testing.assert_array_equal(step.state.span("a", "b"), z)
    np.testing.assert_array_equal(step.state.array, z)
    with pytest.raises(AttributeError):
        step.t = 1.0
    with pytest.raises(ValueError, match="read-only"):
        step.pose[0, 0] = 5.0
    with pytest.raises(KeyError, match="no state 'c'"):
        step.state["c"]


@pytest.mark.usefixtures("numpy_loop")
def test_a_v1_plugin_runs_with_one_warning_and_the_same_numbers():
    """A v1 law and v1 keywords: one FutureWarning naming each change, and the run equals the
    built-in backstepping (the same law in v2) to the last bit."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        spec = Controller(
            name="v1_backstepping", label="v1 copy", config=BacksteppingConfig, law=_v1_law,
            prefix="v1bs", style={"color": "k"}, reference="a citation",
            linearization=get_controller("backstepping").analysis.linearization,
        )  # fmt: skip
    assert len(caught) == 1 and caught[0].category is FutureWarning
    text = str(caught[0].message)
    for needle in ("law(step)", "label=", "presentation=Presentation(citation=", "analysis="):
        assert needle in text, text
    assert spec.label == "v1 copy" and spec.style == {"color": "k"}
    assert spec.presentation.citation == "a citation" and spec.analysis.linearization is not None
    try:
        sc = _registered(spec)
        mine = wmrctl.simulate(sc, "v1_backstepping", engine="direct", checks=False).timeseries
        built_in = wmrctl.simulate(sc, "backstepping", engine="direct", checks=False).timeseries
        for col in ("x", "y", "theta", "v_cmd", "w_cmd"):
            np.testing.assert_array_equal(mine[col].to_numpy(), built_in[col].to_numpy())
    finally:
        unregister_controller("v1_backstepping")


def test_the_v2_controller_warns_nothing_and_refuses_unknown_keywords():
    """A v2 controller is built without a warning; a keyword of neither version is refused."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        spec = Controller(name="quiet", config=_Gains, law=_v2_law)
    assert spec.label == "quiet" and spec.presentation == Presentation(label="quiet")
    assert spec.analysis == AnalysisHooks()
    with pytest.raises(PluginError, match=r"unknown keyword\(s\) \['colour'\]"):
        Controller(name="quiet", config=_Gains, law=_v2_law, colour="red")


def _states_law(step):
    return Command(step.reference.v + step.gains["k"] * step.e_x, step.reference.w)


def test_an_update_may_return_its_states_by_name_and_must_name_them_all():
    """update -> {name: column} is stacked in the order of ``states``; a missing name is one
    line naming it."""
    good = Controller(
        name="by_name", config=_Gains, law=_states_law, states=("a", "b"),
        update=lambda step, sent: {"b": step.state["b"] + 1.0, "a": sent.v},
    )  # fmt: skip
    bad = Controller(
        name="by_name_bad", config=_Gains, law=_states_law, states=("a", "b"),
        update=lambda step, sent: {"a": sent.v},
    )  # fmt: skip
    register_controller(good)
    try:
        with pytest.raises(PluginError, match=r"missing \['b'\]"):
            _registered(bad)
            wmrctl.simulate(wmrctl.load_scenario(), "by_name_bad", engine="direct")
        sc = with_overrides(wmrctl.load_scenario(), {"simulation.duration": 0.1})
        res = wmrctl.stepped_controller(sc, "by_name")
        res.step(0.0, (0.0, 0.0, 0.0))
        res.step(sc.simulation.dt, (0.0, 0.0, 0.0))
        assert res.state["b"] == 2.0
    finally:
        unregister_controller("by_name")
        if "by_name_bad" in wmrctl.controller_names():
            unregister_controller("by_name_bad")


def test_a_v2_law_that_returns_a_plain_tuple_is_refused_in_one_line():
    """The v2 law returns a Command; a bare (v, w, logged) tuple is named, not guessed."""
    spec = Controller(
        name="plain_tuple", config=_Gains, law=lambda step: (step.reference.v, step.reference.w, {})
    )
    try:
        with pytest.raises(PluginError, match=r"plain tuple, expected Command\(v, w, logged\)"):
            wmrctl.simulate(_registered(spec), "plain_tuple", engine="direct", checks=False)
    finally:
        unregister_controller("plain_tuple")


def test_linearization_static_is_the_stateless_form():
    """Linearization.static(D): D as given, H (..., 2, 0), F (..., 0, 0), G (..., 0, 3)."""
    D = np.arange(24.0).reshape(4, 2, 3)
    lin = Linearization.static(D)
    assert lin.H.shape == (4, 2, 0) and lin.F.shape == (4, 0, 0) and lin.G.shape == (4, 0, 3)
    np.testing.assert_array_equal(lin.D, D)
    assert lin.states == () and lin.F_c is None


def test_the_public_checks_bound_a_key_and_say_so():
    """gt, ge, le, between: the text shown in errors and TOML comments, and a value outside is
    one ScenarioError line naming the key."""
    assert [c.text for c in (gt(0), ge(1), le(100), between(1e-6, 1e6))] == [
        "> 0",
        ">= 1",
        "<= 100",
        "within [1e-06, 1e+06]",
    ]

    @dataclass(frozen=True)
    class Bounded(Section):
        """Bounded keys."""

        tau: float = key(0.1, "s", "time constant", ge(0))
        zeta: float = key(0.7, "", "damping", between(0.1, 2.0))

    with pytest.raises(ScenarioError, match=r"tau: must be >= 0, got -0.01") as err:
        Bounded(tau=-0.01)
    assert "\n" not in str(err.value)
    with pytest.raises(ScenarioError, match=r"zeta: must be within \[0.1, 2\]"):
        dataclasses.replace(Bounded(), zeta=3.0)


def test_the_example_plugin_bounds_its_own_time_constant():
    """examples/my_controller.py refuses tau < 0 (tau = -dt divided by zero) in one line."""
    from pathlib import Path

    from ..helpers import plugin_registered

    example = Path(__file__).parents[2] / "examples" / "my_controller.py"
    with plugin_registered(example):
        with pytest.raises(ScenarioError, match=r"\[samson\] tau: must be >= 0"):
            with_overrides(wmrctl.load_scenario(), {"samson.tau": -0.01})


def _world_law(step):
    # Uses the absolute position on purpose (a law for a map-fixed field, say).
    return Command(step.reference.v + 0.0 * step.pose[..., 0], step.reference.w + step.pose[..., 1])


def test_a_law_that_uses_the_world_position_on_purpose_opts_out_of_the_shift_check():
    """uses_world_position=True: the first-use check does not shift the world frame; without
    it the same law is refused."""
    free = Controller(name="world_free", config=_Gains, law=_world_law, uses_world_position=True)
    strict = Controller(name="world_strict", config=_Gains, law=_world_law)
    try:
        sc = _registered(free)
        wmrctl.simulate(sc, "world_free", engine="direct", checks=False)
        register_controller(strict)
        with pytest.raises(PluginError, match="reads step.error, not step.pose"):
            wmrctl.simulate(wmrctl.load_scenario(), "world_strict", engine="direct", checks=False)
    finally:
        for name in ("world_free", "world_strict"):
            if name in wmrctl.controller_names():
                unregister_controller(name)


def test_a_user_failure_in_a_v1_law_names_the_users_line_not_the_adapter():
    """The adapter is wmrctl's: a v1 law's failure still names the user's file and line."""

    def broken(t, e, r, q, z, g, s):
        return 1.0 / 0.0

    with pytest.warns(FutureWarning):
        spec = Controller(name="v1_broken", config=_Gains, law=broken)
    try:
        with pytest.raises(UserCodeError, match="ZeroDivisionError") as err:
            wmrctl.simulate(_registered(spec), "v1_broken", engine="direct", checks=False)
        assert "test_interface_v2.py:" in str(err.value) and "v1.py" not in str(err.value)
    finally:
        unregister_controller("v1_broken")
