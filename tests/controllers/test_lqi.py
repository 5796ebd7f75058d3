"""LQI (the LQR baseline with integral states of e_x and e_y): its gain is control.dlqr of the
augmented ZOH model, zero error stays zero, the integrals remove the standing error LQR keeps
under a model error, the clamp holds and the linearisation is the Jacobian of law and update."""

import control as ct
import numpy as np
import pytest

import wmrctl
from wmrctl import with_overrides
from wmrctl.controllers import Command, get_controller
from wmrctl.controllers.guarded import make_step
from wmrctl.controllers.lqi import LQI_MODEL, WEIGHTS
from wmrctl.controllers.lqr import batch_gains
from wmrctl.core.trajectory import make_reference

from ..conftest import max_abs, nominal, on_reference

NAME = "lqi"
SPEC = get_controller(NAME)
DT = 0.01
LINE = {"kind": "line", "start": [0.0, 0.0], "heading": 0.3, "speed": 0.4}
CIRCLE = {"kind": "circle", "center": [0.0, 0.0], "radius": 1.0, "period": 20.0}
GAINS = {"q_x": 2.0, "q_y": 20.0, "q_theta": 1.5, "qi_x": 0.3, "qi_y": 3.0, "r_v": 1.0,
         "r_w": 0.5, "sigma_max_x": 1.0, "sigma_max_y": 1.0}  # fmt: skip


def hand_augmented(v, w, dt):
    """Eq. (5) linearised by hand, ZOH by ``control.c2d``, then σ_{k+1} = σ_k + dt (e_x, e_y)."""
    A = np.array([[0.0, w, 0.0], [-w, 0.0, v], [0.0, 0.0, 0.0]])
    B = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    sys_d = ct.c2d(ct.ss(A, B, np.eye(3), np.zeros((3, 2))), dt, "zoh")
    Aa = np.block([[sys_d.A, np.zeros((3, 2))], [dt * np.eye(2, 3), np.eye(2)]])
    Ba = np.vstack([sys_d.B, np.zeros((2, 2))])
    return Aa, Ba


def hand_dlqi(v, w, dt, g=GAINS):
    """``control.dlqr`` on :func:`hand_augmented` with Q = diag(q, q_i), R = diag(r)."""
    Aa, Ba = hand_augmented(v, w, dt)
    Q = np.diag([g["q_x"], g["q_y"], g["q_theta"], g["qi_x"], g["qi_y"]])
    R = np.diag([g["r_v"], g["r_w"]])
    return Aa, Ba, np.asarray(ct.dlqr(Aa, Ba, Q, R)[0])


def test_the_schedule_is_control_dlqr_of_the_augmented_model(paper):
    """On the paper's lemniscate (v_r, w_r change at every sample) the schedule, and the batch
    design the studies use, equal ``control.dlqr`` of the hand-built augmented model at the
    sample's (v_r, w_r) (relative 1e-10), anchor and Hewer-refined samples alike."""
    sc = with_overrides(paper, {"simulation.duration": 6.0})
    s = SPEC.make_setup(sc)
    ref = make_reference(sc.reference, 6.0)
    K_all = s.schedule([GAINS[n] for n in WEIGHTS])
    ks = (0, 37, 100, 333, 600)
    rows = [ref(sc.times[k]).stacked() for k in ks]
    K_batch = batch_gains([r[3] for r in rows], [r[4] for r in rows], [GAINS[n] for n in WEIGHTS],
                          DT, 0.05, LQI_MODEL)  # fmt: skip
    for i, (k, r) in enumerate(zip(ks, rows, strict=True)):
        _, _, K = hand_dlqi(r[3], r[4], DT)
        assert K.shape == (2, 5)
        np.testing.assert_allclose(K_all[k], K, rtol=0, atol=1e-10 * np.abs(K).max())
        np.testing.assert_allclose(K_batch[i], K, rtol=0, atol=1e-10 * np.abs(K).max())


def call(e, v_r, w_r, z, g, s, t=0.0):
    r = np.array([0.0, 0.0, 0.0, v_r, w_r])
    e, z = np.asarray(e, dtype=float), np.asarray(z, dtype=float)
    step = make_step(SPEC, t, DT, e, r, np.zeros(e.shape), z, g, s)
    v, w, logged = SPEC.law(step)
    z_next = SPEC.update(step, Command(v, w, logged))
    return v, w, np.stack([z_next["sigma_x"], z_next["sigma_y"]], axis=-1)


@pytest.fixture(scope="module")
def setup_line(paper):
    sc = with_overrides(paper, {"simulation.duration": 1.0})
    return SPEC.make_setup(sc)


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.5, 0.8), (0.2, -2.0)])
def test_law_update_and_linearization(setup_line, v_r, w_r):
    """Off the sample grid (designed on the spot) the command is v_r cos e_θ − K_a₁·[e; σ],
    w_r − K_a₂·[e; σ] with K_a = dlqr of the augmented model; σ steps by dt (e_x, e_y); and the
    analytic linearisation equals central differences (h = 1e-6) of law and update about zero
    error and zero integrals, with the continuous-time integrators F_c = 0, G_c = C."""
    s = setup_line
    e, z = np.array([0.05, -0.02, 0.1]), np.array([0.03, -0.01])
    t = 0.123  # off the grid: the law designs at (v_r, w_r) itself
    v, w, z_next = call(e, v_r, w_r, z, GAINS, s, t)
    _, _, K = hand_dlqi(v_r, w_r, DT)
    x = np.r_[e, z]
    assert v == pytest.approx(v_r * np.cos(e[2]) - K[0] @ x, abs=1e-12)
    assert w == pytest.approx(w_r - K[1] @ x, abs=1e-12)
    np.testing.assert_allclose(z_next, z + DT * e[:2], rtol=0, atol=1e-15)

    lin = SPEC.analysis.linearization(GAINS, s, v_r, w_r)
    h = 1e-6
    J = np.zeros((4, 5))
    for j in range(5):
        dx = np.zeros(5)
        dx[j] = h
        up = call(dx[:3], v_r, w_r, dx[3:], GAINS, s, t)
        down = call(-dx[:3], v_r, w_r, -dx[3:], GAINS, s, t)
        J[:, j] = (np.r_[up[0], up[1], up[2]] - np.r_[down[0], down[1], down[2]]) / (2 * h)
    np.testing.assert_allclose(lin.D, J[:2, :3], rtol=0, atol=1e-7)
    np.testing.assert_allclose(lin.H, J[:2, 3:], rtol=0, atol=1e-7)
    np.testing.assert_allclose(lin.G, J[2:, :3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(lin.F, J[2:, 3:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(lin.G_c, lin.G / DT, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lin.F_c, (lin.F - np.eye(2)) / DT, rtol=0, atol=1e-12)
    assert lin.states == SPEC.states == ("sigma_x", "sigma_y")


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.5, 0.8), (0.05, -2.0), (1.0, 0.1)])
def test_the_linearised_sampled_loop_is_stable_with_its_integrators(setup_line, v_r, w_r):
    """The augmented sampled loop A_a + B_a [D H] of the analytic linearisation (the error
    model and both integrators) has spectral radius < 1 with the default weights: the
    integrals add no unstable or marginal mode (no integrator left at z = 1)."""
    g = SPEC.gains(SPEC.params(SPEC.config()))
    lin = SPEC.analysis.linearization(g, setup_line, v_r, w_r)
    Aa, Ba = hand_augmented(v_r, w_r, DT)
    closed = Aa + Ba @ np.hstack([lin.D, lin.H])
    assert np.abs(np.linalg.eigvals(closed)).max() < 1.0


@pytest.mark.parametrize("reference", [LINE, CIRCLE], ids=["line", "circle"])
def test_zero_initial_error_stays_zero(paper, reference):
    """Starting on a line or a circle with Δ = 0 and d = 0, the errors and so the integral
    states stay at rounding level (< 1e-9) for 10 s: the feed-forward is exact and the
    integrators have nothing to integrate."""
    sc = on_reference(nominal(paper, reference=reference, **{"simulation.duration": 10.0}))
    ts = wmrctl.simulate(sc, NAME, engine="direct").timeseries
    assert max_abs(ts, ["e_x", "e_y", "e_theta", "int_e_x", "int_e_y"]) < 1e-9


def test_integral_action_removes_the_steady_error_lqr_leaves_under_delta(paper):
    """Under a constant model error Δ = 0.1 alone (the robot realises 1.1 × the command) on a
    line at 0.4 m/s, LQR settles at a standing error (its feedback must make up the speed from a
    constant e; here |e_x| > 5 mm), while LQI's integrals supply it: over the last 10 s of 50 s
    every error is below 1e-4 m (rad) and e_x at the end is below 1 % of LQR's."""
    sc = on_reference(nominal(paper, reference=LINE, **{"simulation.duration": 50.0}))
    sc = with_overrides(sc, {"plant.uncertainty": 0.1})
    plain = wmrctl.simulate(sc, "lqr", engine="direct").timeseries
    e_lqr = float(plain["e_x"].iloc[-1])
    assert abs(e_lqr) > 5e-3
    assert abs(float(plain["e_x"].iloc[-1]) - float(plain["e_x"].iloc[-100])) < 1e-6  # settled
    res = wmrctl.simulate(sc, NAME, engine="direct")
    assert res.ok
    tail = res.timeseries[res.timeseries["time"] >= 40.0]
    assert max_abs(tail, ["e_x", "e_y", "e_theta"]) < 1e-4
    assert abs(float(res.timeseries["e_x"].iloc[-1])) < 0.01 * abs(e_lqr)


def test_the_integral_states_respect_their_clamp(paper):
    """From the built-in scenario's 0.7 m initial offset with a tight clamp (0.05 m·s), both
    logged integral states reach the clamp and never exceed it (anti-windup by clamping), and
    the integrals are the clamped forward-Euler sums of the logged errors."""
    sc = with_overrides(paper, {"simulation.duration": 10.0, "lqi.sigma_max": [0.05, 0.05]})
    ts = wmrctl.simulate(sc, NAME, engine="direct", checks=False).timeseries
    logged = ts[["int_e_x", "int_e_y"]].to_numpy()
    assert np.abs(logged).max(axis=0) == pytest.approx([0.05, 0.05], abs=1e-15)
    sigma, replay = np.zeros(2), []
    for ex, ey in ts[["e_x", "e_y"]].to_numpy():
        replay.append(sigma)
        sigma = np.clip(sigma + DT * np.array([ex, ey]), -0.05, 0.05)
    np.testing.assert_allclose(logged, replay, rtol=0, atol=1e-15)


def test_a_non_positive_integral_weight_is_a_one_line_error(paper):
    """qi_x = 0 is outside the weights' domain (a weight of 0 leaves the integrator undesigned):
    the scenario is refused naming the key."""
    with pytest.raises(Exception, match=r"\[lqi\] qi"):
        with_overrides(paper, {"lqi.qi": [0.0, 1.0]})


def test_the_per_point_schedule_matches_dlqr_for_far_off_weights(paper):
    """lqi's "doubling" schedule stops each sample's iteration at its own convergence (lqr's
    iterates every sample until all have, for its published numbers): for weight sets up to
    six decades apart, where some samples converge slowly, every sample's gain is still
    control.dlqr's of the augmented model (1e-9 relative), and equals the all-samples
    iteration of the same start to 1e-11."""
    from wmrctl.controllers import lqr

    sc = with_overrides(paper, {"simulation.duration": 3.0})
    ref = make_reference(sc.reference, 3.0)
    ks = np.array([1, 57, 150, 299])
    rows = np.array([ref(sc.times[k]).stacked() for k in ks])
    every = lqr.DesignModel("lqi", WEIGHTS, LQI_MODEL.discretise)  # schedule "anchored"
    rng = np.random.default_rng(4)
    for _ in range(3):
        w = 10.0 ** rng.uniform(-2, 4, len(WEIGHTS))
        w[WEIGHTS.index("r_v")] = 1.0
        g = dict(zip(WEIGHTS, w, strict=True))
        K = batch_gains(rows[:, 3], rows[:, 4], w, DT, 0.05, LQI_MODEL)
        K_every = batch_gains(rows[:, 3], rows[:, 4], w, DT, 0.05, every)
        for i, r in enumerate(rows):
            _, _, K_ref = hand_dlqi(r[3], r[4], DT, g)
            np.testing.assert_allclose(K[i], K_ref, rtol=0, atol=1e-9 * np.abs(K_ref).max())
        np.testing.assert_allclose(K, K_every, rtol=0, atol=1e-11 * np.abs(K_every).max())
    with pytest.raises(ValueError, match="schedule"):
        lqr.DesignModel("lqi", WEIGHTS, LQI_MODEL.discretise, schedule="bilinear")
