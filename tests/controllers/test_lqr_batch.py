"""The LQR gains of a linearisation study, designed in one batch (doubling + Hewer's iteration),
are the gains ``control.dlqr`` gives and solve the discrete Riccati equation."""

import control as ct
import numpy as np
import pytest

from wmrctl.controllers import get_controller
from wmrctl.controllers.lqr import batch_gains, design_speed, zoh
from wmrctl.scenario.schema import NoDesignError

#: The batch against control.dlqr, largest entry difference relative to K's largest entry
#: (both solve the same equation; dlqr itself is accurate to ~1e-13 relative here).
DLQR_RTOL = 1e-10


def random_points(seed):
    """Random stabilisable design points: v_r, w_r, dt and weights in the studied ranges."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(-2.0, 2.0, 15)
    w = rng.uniform(-3.0, 3.0, 15)
    dt = float(np.exp(rng.uniform(np.log(0.005), np.log(1.0))))
    weights = np.exp(rng.uniform(np.log(0.1), np.log(100.0), 5))
    return v, w, dt, weights


@pytest.mark.parametrize("seed", range(4))
def test_the_batch_equals_control_dlqr_at_random_points(seed):
    """At random (v_r, w_r, dt, weights) every gain of the batch equals ``control.dlqr`` of the
    ZOH model at that point to DLQR_RTOL, and solves the discrete Riccati equation: with
    P from the Lyapunov equation of the closed loop, the DARE residual is ~0 and A − B K is
    stable."""
    v, w, dt, weights = random_points(seed)
    K = batch_gains(v, w, weights, dt, 0.05)
    Q, R = np.diag(weights[:3]), np.diag(weights[3:])
    Ad, Bd = zoh(design_speed(v, 0.05), w, dt)
    for i in range(v.size):
        K_ref = np.asarray(ct.dlqr(Ad[i], Bd[i], Q, R)[0])
        scale = np.max(np.abs(K_ref))
        assert np.max(np.abs(K[i] - K_ref)) <= DLQR_RTOL * scale
        acl = Ad[i] - Bd[i] @ K[i]
        assert np.max(np.abs(np.linalg.eigvals(acl))) < 1.0
        S = Q + K[i].T @ R @ K[i]
        P = ct.dlyap(acl.T, 0.5 * (S + S.T))
        residual = (
            Ad[i].T @ P @ Ad[i]
            - P
            + Q
            - Ad[i].T @ P @ Bd[i] @ np.linalg.solve(R + Bd[i].T @ P @ Bd[i], Bd[i].T @ P @ Ad[i])
        )
        assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(P))


def test_repeated_points_get_one_design():
    """A circle asks for the same (v_r, w_r) at every point: the batch gives the same gain at
    each, equal to the one of a single-point call."""
    v, w = np.full(7, 0.3), np.full(7, 0.5)
    weights = np.array([1.0, 10.0, 1.0, 1.0, 1.0])
    K = batch_gains(v, w, weights, 0.05, 0.05)
    one = batch_gains(v[:1], w[:1], weights, 0.05, 0.05)
    assert np.array_equal(K, np.broadcast_to(one, K.shape))


def test_a_point_without_a_stabilising_gain_is_a_no_design_error():
    """Where w_r·dt is a multiple of 2π the ZOH model is not stabilisable: the batch raises the
    NoDesignError of control.dlqr's design (a finding of the dt sweeps), not a wrong gain."""
    weights = np.array([1.0, 10.0, 1.0, 1.0, 1.0])
    with pytest.raises(NoDesignError, match="not stabilisable"):
        batch_gains([0.3, 0.3], [0.5, 2.0 * np.pi], weights, 1.0, 0.05)


def test_the_linearization_is_the_batch(paper):
    """``lqr``'s analytic linearisation at the paper's points is −K of the batch, shaped like
    the points (D (P, 2, 3), no controller states)."""
    spec = get_controller("lqr")
    s = spec.make_setup(paper)
    g = {"q_x": 1.0, "q_y": 10.0, "q_theta": 1.0, "r_v": 1.0, "r_w": 1.0}
    v, w = np.linspace(0.1, 0.5, 5), np.linspace(-1.0, 1.0, 5)
    lin = spec.analysis.linearization(g, s, v, w)
    assert lin.D.shape == (5, 2, 3) and lin.F.shape == (5, 0, 0)
    np.testing.assert_array_equal(lin.D, -batch_gains(v, w, list(g.values()), s.dt, s.v_min))


@pytest.mark.parametrize("seed", range(3))
def test_the_schedules_dlqr_is_control_dlqr_bit_for_bit(seed):
    """``dlqr_arithmetic`` (what the schedules call at their anchors and fallbacks) is
    ``control.dlqr``'s gain (to the last bit with python-control 0.10; 1e-13 stated), for
    lqr's 3-state and lqi's 5-state models at random (v_r, w_r, dt, weights): the same SciPy
    operations in the same order, so replacing the call changed no published number."""
    from wmrctl.controllers.lqi import LQI_MODEL
    from wmrctl.controllers.lqr import LQR_MODEL, dlqr_arithmetic

    v, w, dt, weights = random_points(seed)
    rng = np.random.default_rng(seed)
    for model in (LQR_MODEL, LQI_MODEL):
        nx = model.n_states
        q = np.r_[weights[:3], np.exp(rng.uniform(np.log(0.1), np.log(10.0), nx - 3))]
        Q, R = np.diag(q), np.diag(weights[3:])
        Ad, Bd = model.discretise(design_speed(v, 0.05), w, dt)
        for i in range(v.size):
            K_ref = np.asarray(ct.dlqr(Ad[i], Bd[i], Q, R)[0], dtype=float)
            # Bit for bit with python-control 0.10 (the same SciPy calls); stated as 1e-13 of
            # K's largest entry so that another python-control release may round differently.
            K = dlqr_arithmetic(Ad[i], Bd[i], Q, R)
            assert np.max(np.abs(K - K_ref)) <= 1e-13 * np.max(np.abs(K_ref))


def test_a_given_stabilising_check_is_the_one_hewer_makes():
    """``hewer(..., stabilising=...)`` with the check ``batch_gains`` has made returns the
    same bytes as ``hewer`` making it itself, and a start the caller found not stabilising is
    reported as failed."""
    from wmrctl.controllers.lqr import hewer

    v, w, dt, weights = random_points(1)
    Q, R = np.diag(weights[:3]), np.diag(weights[3:])
    Ad, Bd = zoh(design_speed(v, 0.05), w, dt)
    K0 = batch_gains(v, w, weights, dt, 0.05) * 1.01  # near the solution: stabilising
    stable = np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K0)), axis=-1) < 1.0
    assert stable.all()
    for per_point in (False, True):
        K1, ok1 = hewer(Ad, Bd, Q, R, K0, per_point)
        K2, ok2 = hewer(Ad, Bd, Q, R, K0, per_point, stabilising=stable)
        assert K1.tobytes() == K2.tobytes() and ok1.tolist() == ok2.tolist() == [True] * v.size
    told = stable.copy()
    told[0] = False  # what the caller found is what is reported
    assert hewer(Ad, Bd, Q, R, K0, stabilising=told)[1].tolist() == told.tolist()
