"""The unicycle plant of eq. (1): continuous Jacobian and the sampled (ZOH) integration."""

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wmrctl.core.disturbance import Sinusoid
from wmrctl.core.plant import unicycle_jacobian, unicycle_rhs, unicycle_step
from wmrctl.engines.direct import run_loop
from wmrctl.systems.blocks import continuous_plant_block


def test_uncertainty_scales_the_realised_velocity():
    """With ΔS = Δ·S the robot moves (1 + Δ) times as fast as commanded, in both v and w."""
    qdot = unicycle_rhs([0.0, 0.0, 0.3], [0.5, 0.2], 0.1)
    np.testing.assert_allclose(qdot, [0.55 * np.cos(0.3), 0.55 * np.sin(0.3), 0.22])


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, 3.1])
def test_control_linearize_matches_the_analytic_jacobian(theta):
    """``control.linearize`` of the continuous plant equals the analytic Jacobian of eq. (1)."""
    sys = continuous_plant_block({"plant_uncertainty": 0.1})
    x0, u0 = np.array([0.4, -0.2, theta]), np.array([0.6, -0.3, 0.0, 0.0, 0.0])
    lin = ct.linearize(sys, x0, u0)
    A, B = unicycle_jacobian(x0, u0[:2], 0.1)
    np.testing.assert_allclose(lin.A, A, atol=1e-6)
    np.testing.assert_allclose(lin.B[:, :2], B, atol=1e-6)
    np.testing.assert_allclose(lin.B[:, 2:], np.eye(3), atol=1e-9)


def test_sampled_plant_agrees_with_solve_ivp_along_a_closed_loop_run(short):
    """The RK4 ZOH samples equal a tight ``solve_ivp`` with the same held commands (≤ 1e-9).

    The commands of a fuzzy-controlled run of the paper scenario (Δ = 0.1, sinusoidal d(t)) are
    replayed open loop, sample by sample, through DOP853 at rtol = atol = 1e-12, the disturbance
    evaluated continuously; the whole trajectory stays within 1e-9 of the sampled one.
    """
    sc = short
    run = run_loop(sc, "fuzzy")
    s = run.signals
    d = Sinusoid(
        *(
            np.asarray(getattr(sc.disturbance, k), float)
            for k in ("amplitude", "frequency", "phase")
        )
    )
    u = np.c_[s["v"], s["w"]]
    q = np.array(sc.simulation.initial_pose, float)
    dt = sc.simulation.dt
    worst = 0.0
    for k in range(sc.n_samples):
        sol = solve_ivp(
            lambda t, x, k=k: unicycle_rhs(x, u[k], sc.plant.uncertainty, d(t)),
            (run.time[k], run.time[k] + dt), q, method="DOP853", rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        q = sol.y[:, -1]
        worst = max(
            worst, float(np.max(np.abs(q - [s["x"][k + 1], s["y"][k + 1], s["theta"][k + 1]])))
        )
    assert worst < 1e-9


def test_zoh_step_is_exact_for_a_held_command_without_disturbance():
    """With u held and d = 0 the unicycle moves on an exact circular arc of radius v/w."""
    v, w, dt = 0.5, 0.8, 0.01
    q = unicycle_step(0.0, np.zeros(3), np.array([v, w]), dt, 0.0, None, substeps=4)
    exact = [v / w * np.sin(w * dt), v / w * (1 - np.cos(w * dt)), w * dt]
    np.testing.assert_allclose(q, exact, atol=1e-15)


def test_step_broadcasts_over_runs():
    """One RK4 step of R runs equals R single steps (the batch and the block share the physics)."""
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 3))
    u = rng.normal(size=(5, 2))
    delta = rng.uniform(-0.2, 0.2, size=5)
    d = Sinusoid(rng.normal(size=(5, 3)) * 0.05, np.full((5, 3), 0.2), rng.normal(size=(5, 3)))
    batch = unicycle_step(1.0, q, u, 0.01, delta, d, 4)
    for i in range(5):
        di = Sinusoid(d.amplitude[i], d.frequency[i], d.phase[i])
        np.testing.assert_allclose(
            batch[i], unicycle_step(1.0, q[i], u[i], 0.01, delta[i], di, 4), atol=1e-15
        )
