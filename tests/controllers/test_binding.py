"""One binding of (scenario, controller, overrides): ``wmrctl.controllers.binding.bind``."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest

import wmrctl
from wmrctl.analysis import linearize as L
from wmrctl.controllers.binding import Binding, bind
from wmrctl.controllers.params import UnknownParameterError
from wmrctl.core import trajectory
from wmrctl.engines.batch import run_batch
from wmrctl.engines.direct import run_loop
from wmrctl.engines.stepper import SteppedController
from wmrctl.scenario import with_overrides
from wmrctl.systems.diagram import closed_loop, loop_blocks


@pytest.fixture(scope="module")
def tiny(paper):
    """The paper scenario cut to 1 s (100 samples): enough for every engine, fast."""
    return with_overrides(paper, {"simulation.duration": 1.0})


@pytest.fixture
def reference_calls(monkeypatch):
    """Count every ``make_reference`` call made through any wmrctl module."""
    original = trajectory.make_reference
    calls = []

    def counted(*args, **kwargs):
        calls.append(args)
        return original(*args, **kwargs)

    for name, module in list(sys.modules.items()):
        if name.startswith("wmrctl") and getattr(module, "make_reference", None) is original:
            monkeypatch.setattr(module, "make_reference", counted)
    return calls


def test_bind_gives_what_a_run_needs(tiny):
    """The binding holds the scenario's flat block parameters with the overrides applied, the
    gains the law reads (the controller's own parameters without their prefix), dt, the
    duration and the ``[robot]`` limits; it is frozen and its mappings are read-only."""
    b = bind(tiny, "backstepping", {"bs_kx": 2.5})
    assert isinstance(b, Binding) and b.name == "backstepping"
    assert b.params["bs_kx"] == 2.5 and b.gains["kx"] == 2.5 and b.overrides == {"bs_kx": 2.5}
    assert b.params["plant_uncertainty"] == tiny.plant.uncertainty
    assert (b.dt, b.duration) == (tiny.simulation.dt, tiny.simulation.duration)
    assert b.v_max == (np.inf if tiny.robot.v_max is None else tiny.robot.v_max)
    assert b.config is tiny.controller_config(b.spec)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.dt = 1.0
    with pytest.raises(TypeError):
        b.params["bs_kx"] = 1.0
    with pytest.raises(TypeError):
        b.gains["kx"] = 1.0


@pytest.mark.parametrize(
    "run",
    [
        pytest.param(lambda sc: wmrctl.simulate(sc, "fuzzy", engine="direct", checks=False),
                     id="simulate-direct"),
        pytest.param(lambda sc: wmrctl.simulate(sc, "fuzzy", engine="interconnect", checks=False),
                     id="simulate-interconnect"),
        pytest.param(lambda sc: wmrctl.stepped_controller(sc, "fuzzy"), id="stepped_controller"),
        pytest.param(lambda sc: run_loop(sc, "fuzzy"), id="run_loop"),
        pytest.param(lambda sc: closed_loop(sc, "fuzzy"), id="closed_loop"),
    ],
)  # fmt: skip
def test_the_reference_is_built_once_per_run(tiny, reference_calls, run):
    """One run builds the scenario's reference once, whatever the engine (the python-control
    loop built it twice: for the loop and again for its initial state)."""
    run(tiny)
    assert len(reference_calls) == 1


def test_a_batch_builds_the_reference_once_per_chunk_and_for_its_bounds(tiny, reference_calls):
    """A batch's chunk (its runs, stepped together) builds the reference once, for its loop and
    its metrics (it was twice); the batch once more for every run's divergence bound (3 in
    all before)."""
    run_batch(tiny, "backstepping", {"backstepping.kx": [0.5, 1.0, 2.0]}, checks=False)
    assert len(reference_calls) == 2


@pytest.mark.parametrize(
    "entry",
    [
        pytest.param(lambda sc, p: bind(sc, "fuzzy", p), id="bind"),
        pytest.param(lambda sc, p: wmrctl.simulate(sc, "fuzzy", params=p), id="simulate"),
        pytest.param(lambda sc, p: wmrctl.simulate(sc, "fuzzy", engine="direct", params=p),
                     id="simulate-direct"),
        pytest.param(lambda sc, p: wmrctl.stepped_controller(sc, "fuzzy", p), id="stepper"),
        pytest.param(lambda sc, p: run_loop(sc, "fuzzy", p), id="run_loop"),
        pytest.param(lambda sc, p: loop_blocks(sc, "fuzzy", p), id="loop_blocks"),
        pytest.param(lambda sc, p: L.numeric_linearization(sc, "fuzzy", 0.5, params=p),
                     id="linearize"),
    ],
)  # fmt: skip
def test_an_unknown_override_is_one_line_naming_the_key(tiny, entry):
    """A key of another controller (``bs_kx`` for fuzzy) is one line naming it and the
    controller's own parameters, the same line from every entry point (the linearisation
    ignored it silently before)."""
    with pytest.raises(UnknownParameterError) as info:
        entry(tiny, {"bs_kx": 1.0})
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("unknown block parameter(s) for controller 'fuzzy': bs_kx (")
    assert "fuzzy_kv" in message


def test_engines_given_the_same_binding_agree(tiny):
    """One binding (an override included) drives the direct loop, the step API and the
    python-control loop: the step API fed the direct loop's poses sends its commands bit for
    bit, the interconnected loop gives the same run (to 1e-9: another integration order of the
    same block functions), and the direct loop given the binding equals the direct loop given
    the scenario and the override, bit for bit."""
    params = {"fuzzy_kv": 1.7}
    b = bind(tiny, "fuzzy", params)
    direct = run_loop(tiny, "fuzzy", binding=b).signals
    again = run_loop(tiny, "fuzzy", params).signals
    for name, values in direct.items():
        np.testing.assert_array_equal(values, again[name], name)
    ctrl = SteppedController(tiny, "fuzzy", binding=b)
    commands = [
        ctrl.step(t, (x, y, th))
        for t, x, y, th in zip(tiny.times, direct["x"], direct["y"], direct["theta"], strict=True)
    ]
    np.testing.assert_array_equal(np.array(commands), np.stack([direct["v"], direct["w"]], 1))
    import control as ct

    from wmrctl.systems.diagram import initial_state

    loop = closed_loop(tiny, "fuzzy", binding=b)
    x0 = initial_state(tiny, "fuzzy", loop, binding=b)
    resp = ct.input_output_response(loop, tiny.times, X0=x0, params=b.overrides)
    names = list(loop.output_labels)
    for name in ("x", "y", "theta", "v", "w"):
        np.testing.assert_allclose(resp.outputs[names.index(name)], direct[name], atol=1e-9)
