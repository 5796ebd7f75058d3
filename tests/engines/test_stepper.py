"""The controller step API: ``wmrctl.stepped_controller(scenario, name)``, ``reset()``, ``step``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wmrctl
from wmrctl.controllers import get_controller
from wmrctl.core.disturbance import make_disturbance
from wmrctl.core.plant import unicycle_step
from wmrctl.engines.stepper import SteppedController
from wmrctl.scenario import with_overrides

VARIANTS = {
    # The paper scenario: Δ = 0.1 and a sinusoidal disturbance.
    "paper": {},
    "literal-saturated": {
        "fuzzy.velocity_error": "literal",
        "robot.v_max": 0.4,
        "robot.w_max": 1.5,
    },
}


def replay(ctrl, timeseries):
    """Step ``ctrl`` along the logged poses of a run; return its commands and signals."""
    ctrl.reset()
    commands, signals = [], []
    for t, x, y, theta in timeseries[["time", "x", "y", "theta"]].itertuples(index=False):
        commands.append(ctrl.step(t, (x, y, theta)))
        signals.append(ctrl.signals)
    return np.array(commands), signals


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_stepping_along_a_simulated_run_reproduces_its_commands_exactly(paper, controller, variant):
    """Fed the poses of a python-control run, the step object sends the same (v, w), bit for bit.

    It calls the block functions on the same values in the same order and keeps the same
    discrete state (the feed-forward's previous pose, command and output; ∫e_x), so every
    command and every intermediate signal (v_cmd before saturation, v_ff, v_fb, ...) equals the
    simulated one exactly, over 4 s with disturbance, Δ, saturation and both eq. (9) modes.
    """
    sc = with_overrides(paper, {"simulation.duration": 4.0, **VARIANTS[variant]})
    ts = wmrctl.simulate(sc, controller, engine="interconnect").timeseries
    commands, signals = replay(wmrctl.stepped_controller(sc, controller), ts)
    np.testing.assert_array_equal(commands, ts[["v", "w"]].to_numpy())
    for name in ("v_cmd", "w_cmd", "e_x", "e_y", "e_theta", *get_controller(controller).signals):
        np.testing.assert_array_equal([s[name] for s in signals], ts[name].to_numpy(), name)


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_stepping_along_a_mujoco_run_reproduces_its_commands_exactly(paper, controller):
    """The same on the MuJoCo plant (its pose output, continuous θ, is what the loop saw)."""
    pytest.importorskip("mujoco")
    sc = with_overrides(paper, {"simulation.duration": 2.0, "plant.model": "mujoco"})
    ts = wmrctl.simulate(sc, controller, engine="interconnect").timeseries
    commands, _ = replay(wmrctl.stepped_controller(sc, controller), ts)
    np.testing.assert_array_equal(commands, ts[["v", "w"]].to_numpy())


def test_closing_a_loop_with_the_step_object_reproduces_the_simulation(paper):
    """A hand-written loop (the README's example, on the kinematic plant) is the simulated loop.

    step -> hold (v, w) over dt with the plant's own ZOH step (eq. 1, RK4, Δ and d(t)) -> step:
    the poses equal those of simulate() exactly, 3 s of the paper scenario.
    """
    sc = with_overrides(paper, {"simulation.duration": 3.0})
    ts = wmrctl.simulate(sc, "fuzzy", engine="interconnect").timeseries
    ctrl = wmrctl.stepped_controller(sc, "fuzzy")
    source = make_disturbance(sc.disturbance)
    q, poses = np.array(sc.simulation.initial_pose, dtype=float), []
    for t in sc.times:
        poses.append(q)
        v, w = ctrl.step(t, q)
        q = unicycle_step(t, q, np.array([v, w]), ctrl.dt, sc.plant.uncertainty, source, 4)
    np.testing.assert_array_equal(np.array(poses), ts[["x", "y", "theta"]].to_numpy())


def test_reset_starts_again_and_the_heading_branch_does_not_matter(paper):
    """reset() forgets the state; a heading 2π off (a wrapped θ) gives the same commands.

    Every law sees θ only through a wrapped e_θ, a wrapped Δθ, or sin and cos, so θ and θ + 2π
    are the same robot: the commands agree to rounding (1e-9).
    """
    sc = with_overrides(paper, {"simulation.duration": 2.0})
    ts = wmrctl.simulate(sc, "fuzzy", engine="direct").timeseries
    ctrl = wmrctl.stepped_controller(sc, "fuzzy")
    first, _ = replay(ctrl, ts)
    again, _ = replay(ctrl, ts)  # replay() calls reset() first
    np.testing.assert_array_equal(first, again)
    turned = ts.assign(theta=ts["theta"] + 2.0 * math.pi)
    shifted, _ = replay(ctrl, turned)
    np.testing.assert_allclose(shifted, first, rtol=0, atol=1e-9)


def test_bad_use_is_refused_with_a_clear_error(paper):
    """Time must increase; the pose must be three finite numbers; names and params must exist."""
    ctrl = wmrctl.stepped_controller(paper, "backstepping")
    assert isinstance(ctrl, SteppedController) and ctrl.dt == paper.simulation.dt
    ctrl.step(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="t must increase"):
        ctrl.step(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="three finite numbers"):
        ctrl.step(0.01, (0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="three finite numbers"):
        ctrl.step(0.01, (0.0, 0.0))
    ctrl.step(0.01, (0.0, 0.0, 0.0))  # a refused call leaves the state usable
    with pytest.raises(ValueError, match="unknown controller"):
        wmrctl.stepped_controller(paper, "pid")
    with pytest.raises(ValueError, match="unknown block parameter"):
        wmrctl.stepped_controller(paper, "fuzzy", params={"fuzzy_gain": 1.0})
    with pytest.raises(ValueError, match="must be a scalar"):
        wmrctl.stepped_controller(paper, "fuzzy", params={"fuzzy_kv": [1.0, 2.0]})


def test_old_name_controller_warns_once_and_gives_the_same_commands(paper):
    """``wmrctl.controller`` (the v1 name, easy to confuse with ``wmrctl.Controller``) still
    works for one release: a FutureWarning, then the same step object as
    ``wmrctl.stepped_controller``."""
    import warnings

    from wmrctl.engines import stepper

    stepper._WARNED = False
    with pytest.warns(FutureWarning, match="stepped_controller"):
        old = wmrctl.controller(paper, "backstepping")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wmrctl.controller(paper, "backstepping")  # once only
    new = wmrctl.stepped_controller(paper, "backstepping")
    assert old.step(0.0, (0.1, -0.2, 0.3)) == new.step(0.0, (0.1, -0.2, 0.3))


def test_a_laws_diagnostics_are_logged_when_asked_as_the_direct_engine_logs_them(paper):
    """``diagnostics=True`` adds the law's diagnostics (the fuzzy controller's ``own_excess_v/w``,
    what objective v2 charges for its own saturation) to the step's signals, with the values
    the direct engine records for the same run; without it the signals are those of before. The
    MuJoCo loop logs them when asked (the bench's MuJoCo scoring under objective v2 needs them)."""
    from wmrctl.engines.direct import run_loop

    sc = with_overrides(paper, {"simulation.duration": 2.0, "fuzzy.kv": 0.05})
    direct = run_loop(sc, "fuzzy", record=("x", "y", "theta", "own_excess_v", "own_excess_w"))
    plain = SteppedController(sc, "fuzzy")
    asked = SteppedController(sc, "fuzzy", diagnostics=True)
    excess = []
    for k, t in enumerate(sc.times):
        pose = tuple(float(direct.signals[n][k]) for n in ("x", "y", "theta"))
        plain.step(t, pose)
        asked.step(t, pose)
        assert "own_excess_v" not in plain.signals
        excess.append((asked.signals["own_excess_v"], asked.signals["own_excess_w"]))
    excess = np.array(excess)
    recorded = np.stack([direct.signals["own_excess_v"], direct.signals["own_excess_w"]], -1)
    np.testing.assert_allclose(excess, recorded.reshape(excess.shape), rtol=1e-12, atol=1e-15)
    assert excess[:, 0].max() > 0  # kv = 0.05 m/s: the FLC saturates at the start
    pytest.importorskip("mujoco")
    from wmrctl.engines.mujoco import run_loop as mujoco_loop

    mj = with_overrides(sc, {"plant.model": "mujoco", "simulation.duration": 0.5})
    assert "own_excess_v" in mujoco_loop(mj, "fuzzy", diagnostics=True).signals
    assert "own_excess_v" not in mujoco_loop(mj, "fuzzy").signals
