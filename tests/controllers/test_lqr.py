"""Discrete LQR on the sampled error model as a plug-in: its gain is control.dlqr of the ZOH
model at every sample, its sampled loop is stable (also at a stop), it is exact on a line and a
circle, and every engine gives the same run."""

import math

import control as ct
import numpy as np
import pytest

import wmrctl
from wmrctl import simulate, with_overrides
from wmrctl.controllers import get_controller
from wmrctl.controllers.guarded import make_step
from wmrctl.controllers.lqr import zoh
from wmrctl.core.posture import posture_error
from wmrctl.core.trajectory import make_reference
from wmrctl.engines.batch import case_scenario, run_batch

from ..conftest import nominal, on_reference

NAME = "lqr"
LINE = {"kind": "line", "start": [0.0, 0.0], "heading": 0.3, "speed": 0.4}
CIRCLE = {"kind": "circle", "center": [0.0, 0.0], "radius": 1.0, "period": 20.0}
WEIGHTS = {"q_x": 1.0, "q_y": 10.0, "q_theta": 1.0, "r_v": 1.0, "r_w": 1.0}


def _law(spec, t, e, r, q, g, s):
    """The law at one sample (stateless: an empty state; the law does not read dt)."""
    return spec.law(make_step(spec, t, 0.01, e, r, q, np.zeros(q.shape[:-1] + (0,)), g, s))


@pytest.fixture(scope="module")
def spec():
    return get_controller(NAME)


def hand_zoh(v, w, dt):
    """Eq. (5) linearised by hand about e = 0, u = (v_r, w_r); ZOH by python-control (c2d)."""
    A = np.array([[0.0, w, 0.0], [-w, 0.0, v], [0.0, 0.0, 0.0]])
    B = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    return ct.c2d(ct.ss(A, B, np.eye(3), np.zeros((3, 2))), dt, "zoh")


def hand_dlqr(v, w, dt, weights=WEIGHTS):
    """``control.dlqr`` of :func:`hand_zoh`: ``(A_d, B_d, K)``."""
    sys_d = hand_zoh(v, w, dt)
    Q = np.diag([weights["q_x"], weights["q_y"], weights["q_theta"]])
    R = np.diag([weights["r_v"], weights["r_w"]])
    K, _, _ = ct.dlqr(sys_d.A, sys_d.B, Q, R)
    return sys_d.A, sys_d.B, K


@pytest.mark.parametrize(("v", "w", "dt"), [(0.3, 0.2, 0.01), (0.5, 0.0, 0.05), (0.2, -2.0, 0.1),
                                            (0.4, 1e-4, 0.01)])  # fmt: skip
def test_closed_form_zoh_equals_python_control_c2d(v, w, dt):
    """The closed-form ZOH of the error model (a rotation by −w_r t, its integrals written with
    sin(x)/x) equals ``control.c2d(..., "zoh")``, also on a line and at a tiny w_r dt."""
    Ad, Bd, _ = hand_dlqr(v, w, dt)
    Ad2, Bd2 = zoh(v, w, dt)
    np.testing.assert_allclose(Ad2, Ad, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Bd2, Bd, rtol=0, atol=1e-15)


def test_the_schedule_is_control_dlqr_at_every_sample(paper, spec):
    """On the paper's lemniscate (v_r and w_r change at every sample) the setup's schedule equals
    ``control.dlqr`` of the hand-built ZOH model at the reference's (v_r, w_r), at anchor and
    Hewer-refined samples alike (relative 1e-10), and the law's command is
    v = v_r cos e_θ − K₁·e, w = w_r − K₂·e for a batch of three poses."""
    sc = with_overrides(paper, {"simulation.duration": 6.0})
    s = spec.make_setup(sc)
    g = spec.gains(spec.params(sc.controller_config(spec)))
    ref = make_reference(sc.reference, 6.0)
    K_all = s.schedule([g[n] for n in WEIGHTS])
    for k in (0, 37, 100, 333, 600):
        r = ref(sc.times[k]).stacked()
        _, _, K = hand_dlqr(r[3], r[4], sc.simulation.dt)
        np.testing.assert_allclose(K_all[k], K, rtol=0, atol=1e-10 * np.abs(K).max())
    k = 333
    t, r = sc.times[k], ref(sc.times).stacked()[k]
    q = np.array([[r[0] - 0.1, r[1] + 0.05, r[2] + 0.2], [r[0], r[1], r[2]], [0.0, 0.0, 3.0]])
    e = posture_error(r[0:3], q)
    v, w, _ = _law(spec, t, e, r, q, g, s)
    _, _, K = hand_dlqr(r[3], r[4], sc.simulation.dt)
    np.testing.assert_allclose(v, r[3] * np.cos(e[:, 2]) - e @ K[0], atol=1e-12)
    np.testing.assert_allclose(w, r[4] - e @ K[1], atol=1e-12)
    assert v[1] == pytest.approx(r[3], abs=1e-15) and w[1] == pytest.approx(r[4], abs=1e-15)


def test_per_run_weights_give_each_run_its_own_gain(paper, spec):
    """A batch of three weight sets: run i's command is the law with weight set i alone, and
    different weights give different gains (Q/R matters, the overall scale does not: scaling
    Q and R together by 100 leaves K unchanged)."""
    sc = with_overrides(paper, {"simulation.duration": 2.0})
    s = spec.make_setup(sc)
    g = dict(WEIGHTS)
    g["q_y"] = np.array([10.0, 1.0, 1000.0])
    g["r_w"] = np.array([1.0, 1.0, 100.0])
    t = sc.times[50]
    r = make_reference(sc.reference, 2.0)(sc.times).stacked()[50]
    q = np.array([r[0] - 0.1, r[1] + 0.05, r[2] + 0.2])
    e = posture_error(r[0:3], q)
    v, w, _ = _law(spec, t, e, r, q, g, s)
    for i in range(3):
        gi = {k: (val[i] if np.ndim(val) else val) for k, val in g.items()}
        vi, wi, _ = _law(spec, t, e, r, q, gi, s)
        assert (vi, wi) == pytest.approx((v[i], w[i]), abs=1e-14)
    assert abs(w[0] - w[1]) > 1e-3
    scaled = {k: 100.0 * val for k, val in WEIGHTS.items()}
    np.testing.assert_allclose(s.schedule(list(scaled.values()))[50],
                               s.schedule(list(WEIGHTS.values()))[50], rtol=1e-9)  # fmt: skip


@pytest.mark.parametrize(("v", "w"), [(0.3, 0.0), (0.3, 0.8), (0.05, -2.0), (1.0, 0.1),
                                      (0.0, 0.0)])  # fmt: skip
def test_the_linearised_sampled_loop_is_stable(paper, spec, v, w):
    """The linearised sampled loop e_{k+1} = (A_d + B_d D) e_k with D = −K (the analytic
    linearisation) has spectral radius < 1 wherever the design speed is nonzero; at a stopped
    reference (v_r = w_r = 0) the design uses v_min, and the true loop then keeps the
    eigenvalue 1 of e_y (a robot cannot move sideways: (A, B) has rank 2 there), the others < 1."""
    sc = with_overrides(paper, {"simulation.duration": 2.0})
    s = spec.make_setup(sc)
    g = dict(WEIGHTS)
    D = spec.analysis.linearization(g, s, v, w).D
    dt = sc.simulation.dt
    Ad, Bd, K = hand_dlqr(max(v, sc.lqr.v_min), w, dt)
    np.testing.assert_allclose(D, -K, rtol=0, atol=1e-10)
    sys_d = hand_zoh(v, w, dt)
    radii = np.sort(np.abs(np.linalg.eigvals(sys_d.A + sys_d.B @ D)))
    if v > 0:
        assert radii[-1] < 1.0
    else:
        assert radii[-1] == pytest.approx(1.0, abs=1e-12) and radii[-2] < 1.0


@pytest.mark.parametrize("reference", [LINE, CIRCLE], ids=["line", "circle"])
def test_zero_initial_error_stays_zero(paper, reference):
    """Started on a line or a circle, nominal plant, no disturbance: e = 0 gives δu = 0 and the
    feed-forward u_r = (v_r, w_r), which the plant follows exactly, so the error stays at the
    integrator's rounding (below 1e-9 over 20 s)."""
    sc = on_reference(nominal(with_overrides(paper, {"reference": reference,
                                                     "simulation.duration": 20.0})))  # fmt: skip
    ts = simulate(sc, NAME, engine="direct").timeseries
    assert np.abs(ts[["e_x", "e_y", "e_theta"]].to_numpy()).max() < 1e-9


def test_every_engine_gives_the_same_run(short, spec):
    """interconnect ≡ direct ≡ a batch run ≡ the step API along the run, every logged signal
    to 1e-9, on 3 s of the paper scenario (Δ = 0.1, disturbance, off-reference start) with
    saturation; off the sample grid the step API designs K on the spot, equal to control.dlqr."""
    sc = with_overrides(short, {"simulation.duration": 3.0, "robot.v_max": 0.6,
                                "robot.w_max": 2.0})  # fmt: skip
    ref = simulate(sc, NAME, engine="interconnect").timeseries
    direct = simulate(sc, NAME, engine="direct").timeseries
    batch = run_batch(sc, NAME, n_runs=2, record="all")
    for name in (*wmrctl.controllers.step.COMMON_SIGNALS, *spec.signals):
        np.testing.assert_allclose(direct[name], ref[name], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(batch.signals[name][:, 1], ref[name], atol=1e-9, err_msg=name)
    ctrl = wmrctl.stepped_controller(sc, NAME)
    for t, x, y, theta, v, w in ref[["time", "x", "y", "theta", "v", "w"]].itertuples(index=False):
        np.testing.assert_allclose(ctrl.step(t, (x, y, theta)), (v, w), rtol=0, atol=1e-9)
    ctrl.reset()
    t, q = 0.123456, np.array([0.1, -0.2, 0.3])
    v, w = ctrl.step(t, q)
    r = make_reference(sc.reference, 3.0)(t).stacked()
    _, _, K = hand_dlqr(r[3], r[4], sc.simulation.dt)
    e = posture_error(r[0:3], q)
    want = (r[3] * math.cos(e[2]) - K[0] @ e, r[4] - K[1] @ e)
    assert (v, w) == pytest.approx((min(want[0], 0.6), float(np.clip(want[1], -2, 2))), abs=1e-12)


def test_a_batch_of_gains_equals_the_runs_one_by_one(short):
    """Runs of different Q and R in one batch each equal their own direct simulation (each run
    gets the schedule of its own weights), to 1e-12."""
    sc = with_overrides(short, {"simulation.duration": 3.0})
    cases = {"lqr.q": [[1.0, 10.0, 1.0], [5.0, 1.0, 0.2], [1.0, 100.0, 10.0]],
             "lqr.r": [[1.0, 1.0], [0.5, 2.0], [1.0, 1.0]]}  # fmt: skip
    batch = run_batch(sc, NAME, cases, record="all")
    for i in range(3):
        one = simulate(case_scenario(sc, cases, i), NAME, engine="direct").timeseries
        for name in ("x", "y", "theta", "v", "w", "dv", "dw"):
            np.testing.assert_allclose(batch.signals[name][:, i], one[name], rtol=0, atol=1e-12)
    assert batch.signals["x"][-1, 0] != batch.signals["x"][-1, 1]


def test_a_non_positive_weight_is_a_one_line_error(short):
    """A weight of 0 or below leaves the Riccati equation without a unique solution: the
    scenario refuses it (naming the key), and so does a per-run override (naming the
    parameter), instead of a python-control traceback or a silently wrong gain."""
    with pytest.raises(ValueError, match=r"\[lqr\] q"):
        with_overrides(short, {"lqr.q": [1.0, 0.0, 1.0]})
    sc = with_overrides(short, {"simulation.duration": 1.0})
    with pytest.raises(ValueError, match="lqr_q_y") as err:
        simulate(sc, NAME, engine="direct", params={"lqr_q_y": -1.0})
    assert "\n" not in str(err.value)


def test_a_schedule_is_designed_once_per_reference_dt_and_weights(paper, spec, monkeypatch):
    """Two setups of the same reference, dt and weights (the stability checks of a bench
    family's runs, which differ in their actuator lag or noise) share one design: the second
    gets the same read-only array without solving a Riccati equation; other weights or
    another dt are designed anew."""
    from wmrctl.controllers import lqr

    monkeypatch.setattr(lqr, "_SCHEDULES", lqr._Recent(4))
    solves = []
    solve = lqr.LqrSetup._solve
    monkeypatch.setattr(lqr.LqrSetup, "_solve", lambda self, w: solves.append(w) or solve(self, w))
    sc = with_overrides(paper, {"simulation.duration": 3.0})
    lag = {"kind": "first_order", "time_constant": [0.05, 0.05]}
    lagged = with_overrides(sc, {"actuator": lag})
    weights = (1.0, 10.0, 1.0, 1.0, 1.0)
    K1 = spec.make_setup(sc).schedule(weights)
    K2 = spec.make_setup(lagged).schedule(weights)
    assert K2 is K1 and not K1.flags.writeable and len(solves) == 1
    spec.make_setup(sc).schedule((1.0, 20.0, 1.0, 1.0, 1.0))
    spec.make_setup(with_overrides(sc, {"simulation.dt": 0.02})).schedule(weights)
    assert len(solves) == 3
