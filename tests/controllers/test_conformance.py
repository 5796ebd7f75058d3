"""The contract every controller keeps: parametrised over the whole registry.

The built-ins, the test plug-in of ``tests/plugins/integrating.py`` and the example plug-in of
``examples/my_controller.py`` (both loaded through the public path, ``load_plugin``, which is
what ``--plugin`` calls, for this module only: nothing registers at collection time) must all
pass. A controller that passes here works in every engine.
"""

import contextlib
from pathlib import Path

import numpy as np
import pytest

import wmrctl
from wmrctl.controllers import Command, Controller, PluginError, Tunable, get_controller
from wmrctl.controllers.params import UnknownParameterError
from wmrctl.engines.batch import run_batch
from wmrctl.registry import (
    UnknownControllerError,
    controller_names,
    register_controller,
    unregister_controller,
)
from wmrctl.scenario import Section, key, load_scenario, with_overrides

from ..conftest import nominal, on_reference
from ..helpers import plugin_registered

ROOT = Path(__file__).resolve().parents[2]
PLUGINS = (
    Path(__file__).parents[1] / "plugins" / "integrating.py",
    ROOT / "examples" / "my_controller.py",
)
# The plug-ins' names are written out, not read from the registry at collection time (loading
# them there would register them for every module after this one); the first test checks them.
PLUGIN_NAMES = ("integrating_test", "samson")
BUILTIN_NAMES = controller_names()
NAMES = BUILTIN_NAMES + PLUGIN_NAMES

SIGNALS = ("x", "y", "theta", "e_x", "e_y", "e_theta", "v_cmd", "w_cmd", "v", "w")


@pytest.fixture(scope="module", autouse=True)
def plugins():
    """Both plug-ins, registered for this module's tests only."""
    with contextlib.ExitStack() as stack:
        yield [stack.enter_context(plugin_registered(path)) for path in PLUGINS]


@pytest.fixture(scope="module")
def paper(plugins):
    """The built-in scenario loaded with the plug-ins registered, so that it has their sections
    (the session's ``paper`` may have been loaded before, by another module on this worker)."""
    return load_scenario()


@pytest.fixture(scope="module")
def short2(paper):
    """The paper scenario (Δ = 0.1, sinusoidal disturbance, initial offset) cut to 2 s."""
    return with_overrides(paper, {"simulation.duration": 2.0})


def test_the_registry_holds_the_builtins_and_the_plugins():
    """Every built-in and both plug-ins are registered, each once, the paper's pair first, and
    the plug-ins register exactly the names this module is parametrised over."""
    assert NAMES[:2] == ("fuzzy", "backstepping")
    assert controller_names() == NAMES
    assert len(set(NAMES)) == len(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_engines_agree(short2, name):
    """interconnect ≡ direct ≡ batch run ≡ step API to 1e-9, with Δ, d(t) and an initial error.

    The python-control loop is generated from the controller's functions, the other three call
    the one control step: they are the same discrete-time system, so they must agree to rounding.
    """
    spec = get_controller(name)
    ref = wmrctl.simulate(short2, name, engine="interconnect", checks=False).timeseries
    direct = wmrctl.simulate(short2, name, engine="direct", checks=False).timeseries
    cols = list(SIGNALS) + list(spec.signals)
    assert np.max(np.abs(ref[cols].to_numpy() - direct[cols].to_numpy())) < 1e-9

    batch = run_batch(short2, name, n_runs=2, record="all")
    for col in cols:
        for i in range(2):
            assert np.max(np.abs(batch.signals[col][:, i] - ref[col].to_numpy())) < 1e-9, col

    ctrl = wmrctl.stepped_controller(short2, name)
    for k in range(len(ref)):
        row = ref.iloc[k]
        v, w = ctrl.step(row["time"], (row["x"], row["y"], row["theta"]))
        assert abs(v - row["v"]) < 1e-9 and abs(w - row["w"]) < 1e-9
        for col in spec.signals:
            assert abs(ctrl.signals[col] - row[col]) < 1e-9


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("reference", ["circle", "line"])
def test_zero_initial_error_stays_zero(paper, name, reference):
    """Starting on the reference of the nominal plant without disturbance, the error stays < 1e-6.

    On a line and on a circle the held command of a perfect tracker moves the robot exactly along
    the reference over a sample (constant curvature), so any error would be the law's own doing.
    """
    sc = nominal(with_overrides(paper, {"simulation.duration": 8.0, "reference.kind": reference}))
    res = wmrctl.simulate(on_reference(sc), name, engine="direct", checks=False)
    err = res.timeseries[["e_x", "e_y", "e_theta"]].to_numpy()
    assert res.status == "ok"
    assert np.max(np.abs(err)) < 1e-6


def _first_gain(spec):
    section, gain = spec.section, spec.gain_names[0]
    field, index = spec._gains[gain]
    return f"{section}.{field}", index


@pytest.mark.parametrize("name", NAMES)
def test_a_batch_of_gains_equals_the_runs_one_by_one(short2, name):
    """Run i of a batch that varies a gain is the scenario with that gain, simulated alone."""
    spec = get_controller(name)
    dotted, index = _first_gain(spec)
    base = with_overrides(short2, {})
    section, field = dotted.split(".")
    value = getattr(base.controller_config(spec), field)
    if index is None:
        values = [value * 0.8 + 0.01, value * 1.2 + 0.02]
    else:
        values = []
        for f in (0.8, 1.2):
            v = list(value)
            v[index] = v[index] * f + 0.01
            values.append(v)
    batch = run_batch(short2, name, {dotted: values}, record=["x", "y", "v", "w"])
    for i, val in enumerate(values):
        alone = wmrctl.simulate(with_overrides(short2, {dotted: val}), name, engine="direct",
                                checks=False).timeseries  # fmt: skip
        for col in ("x", "y", "v", "w"):
            assert np.max(np.abs(batch.signals[col][:, i] - alone[col].to_numpy())) < 1e-9


@pytest.mark.parametrize("name", NAMES)
def test_unknown_names_and_parameter_keys_are_errors(short2, name):
    """An unknown parameter key, or another controller's, is a one-line error, never ignored."""
    spec = get_controller(name)
    other = next(get_controller(n) for n in NAMES if n != name)
    for bad in ({f"{spec.prefix}_no_such_gain": 1.0}, {other.param_names[0]: 1.0}):
        for engine in ("direct", "interconnect"):
            with pytest.raises(UnknownParameterError) as err:
                wmrctl.simulate(short2, name, engine=engine, params=bad, checks=False)
            assert "\n" not in str(err.value) and next(iter(bad)) in str(err.value)
        with pytest.raises(UnknownParameterError):
            wmrctl.stepped_controller(short2, name, params=bad)


def test_an_unknown_controller_is_one_line_naming_the_known_ones(short2):
    """Every entry point refuses an unknown name with UnknownControllerError (a ValueError)."""
    calls = [
        lambda: wmrctl.simulate(short2, "no_such_law", checks=False),
        lambda: wmrctl.simulate(short2, "no_such_law", engine="direct", checks=False),
        lambda: wmrctl.closed_loop(short2, "no_such_law"),
        lambda: wmrctl.stepped_controller(short2, "no_such_law"),
        lambda: run_batch(short2, "no_such_law", n_runs=1),
    ]
    for call in calls:
        with pytest.raises(UnknownControllerError) as err:
            call()
        assert isinstance(err.value, ValueError)
        assert "\n" not in str(err.value) and "fuzzy" in str(err.value)


def _law(step):
    return Command(step.reference.v + 0 * step.e_x, step.reference.w + 0 * step.e_x)


def test_a_controller_that_breaks_the_contract_is_refused_in_one_line(short2):
    """Bad names, tunables of missing keys, states without update, wrong law outputs: refused.

    At construction (what can be checked statically) or at first use (what the law returns),
    each with a one-line PluginError naming the problem, never wrong numbers.
    """
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Gains(Section):
        """Test gains."""

        k: float = key(1.0, "1/s", "a gain")

    cases = [
        (dict(name="Bad Name"), "lower-case"),
        (dict(tunables=(Tunable("x", "nope", 0.1, 1.0),)), "not a key"),
        (dict(tunables=(Tunable("k", "k", 0.0, 1.0, True),)), "log-scale"),
        (dict(states=("a",)), "needs an update"),
        (dict(config=int), "Section"),
        (dict(signals=("v",)), "common signals"),
    ]
    for change, match in cases:
        kwargs = {**dict(name="broken", config=Gains, law=_law), **change}
        with pytest.raises(PluginError, match=match) as err:
            Controller(**kwargs)
        assert "\n" not in str(err.value)

    def wrong_signals(step):
        return Command(step.reference.v, step.reference.w, {"surprise": 0.0})

    def wrong_shape(step):
        return Command(np.zeros(5), step.reference.w)

    for law, match in ((wrong_signals, "declares signals"), (wrong_shape, "shape")):
        spec = Controller(name="broken_at_use", config=Gains, law=law)
        register_controller(spec)
        try:
            with pytest.raises(PluginError, match=match):
                wmrctl.simulate(short2, "broken_at_use", engine="direct", checks=False)
        finally:
            unregister_controller("broken_at_use")


def test_a_second_registration_of_a_name_or_section_is_refused():
    """Two plug-ins cannot silently shadow each other (or a built-in)."""
    spec = get_controller("backstepping")
    clone = Controller(name="backstepping", config=spec.config, law=spec.law,
                       prefix="bs2")  # fmt: skip
    with pytest.raises(PluginError, match="already registered"):
        register_controller(clone)
    other = Controller(name="other", config=spec.config, law=spec.law,
                       section="backstepping", prefix="oth")  # fmt: skip
    with pytest.raises(PluginError, match="already used"):
        register_controller(other)


@pytest.mark.parametrize("name", NAMES)
def test_its_section_round_trips_through_toml(paper, name):
    """The controller's gains are a TOML section like any other: written, read back, equal."""
    spec = get_controller(name)
    text = wmrctl.scenario_to_toml(paper)
    assert f"[{spec.section}]" in text
    assert wmrctl.parse_scenario(text) == paper
    dotted, index = _first_gain(spec)
    with pytest.raises(wmrctl.ScenarioError, match=spec.section):
        with_overrides(paper, {f"{spec.section}.no_such_key": 1.0})
