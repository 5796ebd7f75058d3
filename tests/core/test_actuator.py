"""The actuator of :mod:`wmrctl.core.actuator`: the closed-form first-order lag with a rate
limit, and the plant step it drives."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wmrctl.core.actuator import Actuator, actuated_step, applied, make_actuator
from wmrctl.core.plant import unicycle_rhs, unicycle_step, unicycle_step_varying

DT, SUBSTEPS = 0.01, 4


def chained(actuator, u0, u_sent, samples):
    """The applied command at the sample times of a run whose sent command is held at
    ``u_sent``, advanced sample by sample as every engine advances it (the last stage)."""
    out = [np.asarray(u0, dtype=float)]
    for _ in range(samples):
        out.append(actuator.stages(out[-1], u_sent, DT, SUBSTEPS)[-1])
    return np.array(out)


@pytest.mark.parametrize("tau", [0.02, 0.05, 0.3])
def test_a_step_of_the_sent_command_gives_the_exponential_response(tau):
    """Without a rate limit a step of the sent command from 0 to 1 at t = 0 makes the applied
    command 1 - exp(-t/tau) (the first-order lag's step response), at the sample times of a
    run advanced sample by sample and within a sample, on both channels, to 1e-12."""
    act = Actuator(np.array([tau, 2 * tau]), np.array([np.inf, np.inf]))
    n = 200
    u = chained(act, [0.0, 0.0], [1.0, 1.0], n)
    t = np.arange(n + 1) * DT
    np.testing.assert_allclose(u[:, 0], 1 - np.exp(-t / tau), rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[:, 1], 1 - np.exp(-t / (2 * tau)), rtol=0, atol=1e-12)
    s = np.linspace(0, DT, 7)
    inside = act.at(u[3], [1.0, 1.0], s)[:, 0]
    np.testing.assert_allclose(inside, 1 - np.exp(-(3 * DT + s) / tau), rtol=0, atol=1e-12)


@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_the_rate_limit_bounds_the_slope_of_the_applied_command(tau):
    """With a rate limit a, |du_a/dt| <= a everywhere (finite differences on a fine grid, to
    rounding), the slope is exactly a while the limit holds (a straight line), and the command
    then settles on the sent one (the lag's exponential, or at once without a lag)."""
    a = np.array([0.8, 4.0])
    act = Actuator(np.array([tau, tau]), a)
    u0, sent = np.array([0.1, -1.0]), np.array([1.1, 2.0])
    s = np.linspace(0.0, 3.0, 30001)
    u = act.at(u0, sent, s)
    slope = np.abs(np.diff(u, axis=0)) / np.diff(s)[:, None]
    assert np.all(slope <= a * (1 + 1e-9))
    # While |e| > a·tau the limit holds: a straight line of slope a.
    np.testing.assert_allclose(u[:100], u0 + np.outer(s[:100], a), rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[-1], sent, rtol=0, atol=1e-6)
    # Sample by sample, as the engines advance it, the slope bound holds too.
    run = chained(act, u0, sent, 300)
    assert np.all(np.abs(np.diff(run, axis=0)) <= a * DT * (1 + 1e-9))


def test_no_lag_and_no_limit_is_the_sent_command_exactly():
    """tau = 0 without a rate limit: the applied command is the sent one, bit for bit, at every
    time of the sample; with a lag or a limit it starts at its state bit for bit (s = 0)."""
    rng = np.random.default_rng(1)
    u0, sent = rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    s = np.linspace(0.0, DT, 9)
    out = applied(u0, sent, s, np.zeros(2), np.full(2, np.inf))
    assert np.array_equal(out, np.broadcast_to(sent, out.shape))
    for tau, rate in [(0.05, np.inf), (0.0, 2.0), (0.05, 2.0)]:
        start = applied(u0, sent, 0.0, np.full(2, tau), np.full(2, rate))
        assert np.array_equal(start, u0)


def test_per_run_parameters_broadcast_over_runs():
    """Parameters of shape (R, 2) give run r the response of its own parameters (to rounding:
    a run without a rate limit alone takes the exponential's shorter form)."""
    tau = np.array([[0.0, 0.1], [0.05, 0.0], [0.2, 0.3]])
    rate = np.array([[np.inf, 1.0], [2.0, np.inf], [np.inf, np.inf]])
    u0, sent = np.zeros((3, 2)), np.ones((3, 2))
    s = np.array([0.0, 0.004, 0.01])
    both = applied(u0, sent, s, tau, rate)
    assert both.shape == (3, 3, 2)
    for r in range(3):
        one = applied(u0[r], sent[r], s, tau[r], rate[r])
        np.testing.assert_allclose(both[:, r], one, rtol=0, atol=1e-15)


def test_the_varying_plant_step_is_the_held_one_for_a_constant_command():
    """unicycle_step_varying with the same command at every stage is unicycle_step (the same
    RK4) to rounding, with a disturbance and several runs."""
    rng = np.random.default_rng(2)
    q, u = rng.normal(size=(4, 3)), rng.normal(size=(4, 2))

    def d(t):
        t = np.asarray(t)
        return np.stack([0.02 * np.sin(t), 0.01 * np.cos(2 * t), 0.05 * np.sin(3 * t)], -1)

    held = unicycle_step(0.3, q, u, 0.05, 0.1, d, 3)
    stages = np.broadcast_to(u, (7, 4, 2))
    np.testing.assert_allclose(
        unicycle_step_varying(0.3, q, stages, 0.05, 0.1, d, 3), held, rtol=0, atol=1e-14
    )


@pytest.mark.parametrize(
    ("tau", "rate"), [((0.05, 0.03), (np.inf, np.inf)), ((0.02, 0.0), (3.0, 20.0))]
)
def test_the_actuated_step_integrates_plant_and_actuator_together(tau, rate):
    """One actuated sample equals solve_ivp (DOP853, rtol 1e-12) of eq. (1) driven by the
    applied command's course over the sample, to 1e-9 (the plant's RK4 error with an input that
    varies within the sample), and returns the actuator's state at the end of the sample."""
    act = Actuator(np.array(tau), np.array(rate))
    q, u0, sent = np.array([0.1, -0.2, 0.4]), np.array([0.3, -0.5]), np.array([0.35, 0.5])
    q1, u1 = actuated_step(0.0, q, u0, sent, DT, act, 0.1, None, SUBSTEPS)
    sol = solve_ivp(
        lambda t, y: unicycle_rhs(y, act.at(u0, sent, t), 0.1),
        (0.0, DT), q, method="DOP853", rtol=1e-12, atol=1e-14,
    )  # fmt: skip
    np.testing.assert_allclose(q1, sol.y[:, -1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(u1, act.at(u0, sent, DT), rtol=0, atol=1e-15)


def test_make_actuator_of_a_section():
    """kind none is no actuator; first_order without rate_limit has an infinite one."""
    from types import SimpleNamespace

    assert make_actuator(SimpleNamespace(kind="none")) is None
    act = make_actuator(
        SimpleNamespace(kind="first_order", time_constant=(0.1, 0.2), rate_limit=None)
    )
    np.testing.assert_array_equal(act.time_constant, [0.1, 0.2])
    assert np.all(np.isinf(act.rate_limit)) and not act.passthrough
    with pytest.raises(ValueError, match="unknown actuator kind"):
        make_actuator(SimpleNamespace(kind="second_order"))
