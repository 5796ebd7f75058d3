"""Posture error (eq. 4) and its dynamics (eq. 5, the derivative of eq. 4)."""

import numpy as np

from wmrctl.core.plant import unicycle_step
from wmrctl.core.posture import error_dynamics, posture_error, wrap_angle
from wmrctl.core.trajectory import make_reference
from wmrctl.engines.direct import run_loop

from ..conftest import nominal


def test_wrap_angle_interval():
    """Angles wrap to (−π, π]: π stays π, −π becomes π, 3π/2 becomes −π/2."""
    np.testing.assert_allclose(
        wrap_angle(np.array([np.pi, -np.pi, 1.5 * np.pi])), [np.pi, np.pi, -np.pi / 2]
    )


def test_posture_error_is_the_reference_offset_in_the_robot_frame():
    """A robot at the origin facing +y sees a reference 1 m ahead on +y as e_x = 1, e_y = 0."""
    e = posture_error([0.0, 1.0, np.pi / 2], [0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(e, [1.0, 0.0, 0.0], atol=1e-15)
    e = posture_error([1.0, 0.0, 0.0], [0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(e, [0.0, -1.0, -np.pi / 2], atol=1e-15)


def test_eq5_matches_finite_differences_of_eq4_along_a_run(short):
    """Along a closed-loop run of the nominal plant, d/dt of eq. (4) equals eq. (5).

    At mid-sample times t_m of a fuzzy-controlled run the command u_k is held, so the robot pose
    at t_m ± h follows from integrating eq. (1) with u_k; the central difference of the posture
    error agrees with eq. (5) evaluated at t_m to O(h²).
    """
    sc = nominal(short)
    run = run_loop(sc, "fuzzy")
    ref = make_reference(sc.reference, sc.simulation.duration)
    sig, dt, h = run.signals, sc.simulation.dt, 1e-5
    worst = 0.0
    for k in range(0, sc.n_samples, 37):
        q_k = np.array([sig["x"][k], sig["y"][k], sig["theta"][k]])
        u_k = np.array([sig["v"][k], sig["w"][k]])
        t_k = run.time[k]
        tm = t_k + dt / 2

        def e_at(t, q_k=q_k, u_k=u_k, t_k=t_k):
            q = unicycle_step(t_k, q_k, u_k, t - t_k, 0.0, None, substeps=8)
            r = ref(t)
            return posture_error([r.x, r.y, r.theta], q)

        fd = (e_at(tm + h) - e_at(tm - h)) / (2 * h)
        r = ref(tm)
        analytic = error_dynamics(e_at(tm), u_k, r.v, r.w)
        worst = max(worst, float(np.max(np.abs(fd - analytic))))
    assert worst < 1e-6
