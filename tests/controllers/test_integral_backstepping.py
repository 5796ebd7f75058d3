"""Kanayama + PI (this project's design, registered as integral_backstepping): law, integrators,
anti-windup, linearisation, rejection of the model error Δ, and the engines."""

import math

import numpy as np
import pytest

import wmrctl
from wmrctl.controllers import Command, get_controller
from wmrctl.controllers.guarded import make_step
from wmrctl.engines.batch import case_scenario, run_batch
from wmrctl.scenario import ScenarioError, with_overrides

from ..conftest import max_abs, nominal, on_reference

NAME = "integral_backstepping"
SPEC = get_controller(NAME)
DT = 0.01
GAINS = {"kx": 1.2, "ky": 8.0, "ktheta": 2.5, "kix": 0.3, "kiy": 4.0, "v_int_max": 0.2,
         "kappa_int_max": 0.8}  # fmt: skip


def hand_law(e, v_r, w_r, z, g):
    """Kanayama's law plus the integral terms, for one point, scalar by scalar."""
    ex, ey, eth = e
    v = v_r * math.cos(eth) + g["kx"] * ex + z[0]
    w = w_r + v_r * (g["ky"] * ey + g["ktheta"] * math.sin(eth)) + v_r * z[1]
    return v, w


def hand_update(e, v_r, z, g):
    """Forward Euler, then the clamp."""
    xi_v = z[0] + DT * g["kix"] * e[0]
    xi_k = z[1] + DT * g["kiy"] * v_r * e[1]
    lim_v, lim_k = g["v_int_max"], g["kappa_int_max"]
    return min(max(xi_v, -lim_v), lim_v), min(max(xi_k, -lim_k), lim_k)


POINTS = [
    # (e, v_r, w_r, z): inside the clamp, pushed beyond it, at standstill
    ((0.1, -0.05, 0.2), 0.3, 0.0, (0.0, 0.0)),
    ((-0.3, 0.2, -1.0), 0.5, 1.2, (0.05, -0.3)),
    ((50.0, -40.0, 3.0), 0.4, -0.4, (0.1995, -0.7999)),
    ((0.05, 0.05, 0.05), 0.0, 0.0, (0.01, 0.02)),
]


def call(e, v_r, w_r, z, g):
    r = np.array([0.0, 0.0, 0.0, v_r, w_r])
    e, z = np.asarray(e, dtype=float), np.asarray(z, dtype=float)
    q = np.zeros(e.shape)
    step = make_step(SPEC, 0.0, DT, e, r, q, z, g, DT)
    v, w, logged = SPEC.law(step)
    z_next = SPEC.update(step, Command(v, w, logged))
    return v, w, logged, z_next


@pytest.mark.parametrize(("e", "v_r", "w_r", "z"), POINTS)
def test_law_and_update_match_a_hand_computation(e, v_r, w_r, z):
    """The command is Kanayama's plus ξ_v and v_r ξ_κ; the integrators step by forward Euler
    (dt k_ix e_x, dt k_iy v_r e_y) and stop at their clamps."""
    v, w, logged, z_next = call(e, v_r, w_r, z, GAINS)
    want_v, want_w = hand_law(e, v_r, w_r, z, GAINS)
    assert v == pytest.approx(want_v, abs=1e-13) and w == pytest.approx(want_w, abs=1e-13)
    assert logged["v_int"] == z[0] and logged["w_int"] == pytest.approx(v_r * z[1], abs=1e-15)
    np.testing.assert_allclose(z_next, hand_update(e, v_r, z, GAINS), rtol=0, atol=1e-15)


def test_the_clamp_binds_on_a_large_error():
    """A 50 m error would step ξ_v by dt k_ix e_x = 0.15 m/s: it stops at v_int_max instead."""
    _, _, _, z_next = call(*POINTS[2], GAINS)
    assert z_next[0] == GAINS["v_int_max"] and z_next[1] == -GAINS["kappa_int_max"]


def test_law_and_update_broadcast_over_runs():
    """Errors and states (R, 3), (R, 2) and gains (R,) give R commands and R next states, each
    the hand computation of its run."""
    e = np.array([p[0] for p in POINTS])
    z = np.array([p[3] for p in POINTS])
    scale = np.array([1.0, 0.5, 2.0, 1.5])
    g = {k: val * scale for k, val in GAINS.items()}
    v_r, w_r = 0.4, -0.3
    v, w, logged, z_next = call(e, v_r, w_r, z, g)
    assert v.shape == w.shape == logged["w_int"].shape == (4,) and z_next.shape == (4, 2)
    for i in range(4):
        gi = {k: val[i] for k, val in g.items()}
        np.testing.assert_allclose([v[i], w[i]], hand_law(e[i], v_r, w_r, z[i], gi), atol=1e-13)
        np.testing.assert_allclose(z_next[i], hand_update(e[i], v_r, z[i], gi), atol=1e-15)


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.31, 0.31), (0.5, -2.0), (-0.2, 0.4)])
def test_linearization_is_the_jacobian_of_law_and_update(v_r, w_r):
    """D, H, F, G equal central differences (h = 1e-6) of the law and the state update about
    zero error and zero integrals; F_c, G_c are the same integrators in continuous time."""
    lin = SPEC.analysis.linearization(GAINS, DT, v_r, w_r)
    h = 1e-6
    x0 = np.zeros(5)  # (e_x, e_y, e_theta, xi_v, xi_kappa)
    J = np.zeros((4, 5))  # rows: v, w, xi_v', xi_kappa'
    for j in range(5):
        dx = np.zeros(5)
        dx[j] = h
        up = call((x0 + dx)[:3], v_r, w_r, (x0 + dx)[3:], GAINS)
        down = call((x0 - dx)[:3], v_r, w_r, (x0 - dx)[3:], GAINS)
        J[:, j] = (np.r_[up[:2], up[3]] - np.r_[down[:2], down[3]]) / (2 * h)
    np.testing.assert_allclose(lin.D, J[:2, :3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.H, J[:2, 3:], rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.G, J[2:, :3], rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.F, J[2:, 3:], rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.G_c, lin.G / DT, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lin.F_c, (lin.F - np.eye(2)) / DT, rtol=0, atol=1e-12)
    assert lin.states == SPEC.states


def test_linearization_broadcasts_over_runs_and_samples():
    """Gains (R,) and reference speeds (N, 1) give matrices (N, R, ...), each the scalar one
    (here only the integral gains vary per run: they alone must set the run axis of G)."""
    scale = np.array([0.5, 1.0, 2.0])
    g = {k: val * scale if k in ("kix", "kiy") else val for k, val in GAINS.items()}
    v_r = np.array([[0.1], [0.4]])
    lin = SPEC.analysis.linearization(g, DT, v_r, 0.2)
    assert lin.D.shape == (2, 3, 2, 3) and lin.H.shape == (2, 3, 2, 2)
    assert lin.F.shape == (2, 3, 2, 2) and lin.G.shape == lin.G_c.shape == (2, 3, 2, 3)
    for i in range(2):
        for j in range(3):
            gj = {k: (val[j] if np.ndim(val) else val) for k, val in g.items()}
            one = SPEC.analysis.linearization(gj, DT, v_r[i, 0], 0.2)
            for m in ("D", "H", "F", "G", "F_c", "G_c"):
                np.testing.assert_allclose(getattr(lin, m)[i, j], getattr(one, m), atol=1e-15)


def continuous_loop(lin, v_r, w_r):
    """Error dynamics of eq. (5) linearised about zero error, closed with the linearisation."""
    A = np.array([[0.0, w_r, 0.0], [-w_r, 0.0, v_r], [0.0, 0.0, 0.0]])
    B = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    return np.block([[A + B @ lin.D, B @ lin.H], [lin.G_c, lin.F_c]])


@pytest.mark.parametrize("v_r", [0.05, 0.3, 2.0])
def test_lateral_integral_is_stable_below_ktheta_ky_at_every_speed(v_r):
    """Integrating e_y over arc length makes the lateral loop σ³ + kθ σ² + ky σ + kiy per metre
    of path: Hurwitz exactly when kiy < kθ ky, whatever the speed (checked on a line at
    0.05, 0.3 and 2 m/s, 5 % either side of the bound)."""
    bound = GAINS["ktheta"] * GAINS["ky"]
    for kiy, stable in ((0.95 * bound, True), (1.05 * bound, False)):
        lin = SPEC.analysis.linearization({**GAINS, "kiy": kiy}, DT, v_r, 0.0)
        worst = np.linalg.eigvals(continuous_loop(lin, v_r, 0.0)).real.max()
        assert (worst < 0) == stable, (kiy, worst)


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.314, 0.314), (0.5, 2.0), (0.05, 0.5)])
def test_default_gains_make_the_linearised_loop_stable(v_r, w_r):
    """With the default gains all five poles of the linearised error loop (three errors, two
    integrators) are in the open left half-plane on lines and circles, slow and fast."""
    g = SPEC.gains(SPEC.params(SPEC.config()))
    lin = SPEC.analysis.linearization(g, DT, v_r, w_r)
    assert np.linalg.eigvals(continuous_loop(lin, v_r, w_r)).real.max() < 0


@pytest.mark.parametrize("kind", ["circle", "line"])
def test_zero_initial_error_stays_zero(paper, kind):
    """Starting on a reference of constant (v_r, w_r) with Δ = 0 and d = 0, the errors and so
    the integrals stay at rounding level (< 1e-6) for 20 s."""
    sc = on_reference(nominal(paper, **{"reference": {"kind": kind}, "simulation.duration": 20.0}))
    result = wmrctl.simulate(sc, NAME, engine="direct")
    assert result.ok
    assert max_abs(result.timeseries, ["e_x", "e_y", "e_theta"]) < 1e-6


@pytest.mark.parametrize("kind", ["circle", "line"])
def test_integral_action_removes_the_steady_error_backstepping_leaves_under_delta(paper, kind):
    """Under Δ = 0.1 alone (no disturbance), plain backstepping settles at the along-track error
    e_x = −Δ v_r / ((1 + Δ) k_x): its feedback must make up the speed the plant loses (exact on
    the line; to 2 % on the circle, where the turn couples e_y in). With the integrators the
    errors go to zero: over the last 10 s of 60 s all three are below 1e-4 m (rad)."""
    sc = on_reference(nominal(paper, **{"reference": {"kind": kind}, "simulation.duration": 60.0}))
    sc = with_overrides(sc, {"plant.uncertainty": 0.1})
    plain = wmrctl.simulate(sc, "backstepping", engine="direct").timeseries
    v_r = float(plain["v_ref"].iloc[0])
    want = -0.1 * v_r / (1.1 * sc.backstepping.kx)
    assert plain["e_x"].iloc[-1] == pytest.approx(want, rel=0.02)
    ibs = wmrctl.simulate(sc, NAME, engine="direct").timeseries
    tail = ibs[ibs["time"] >= 50.0]
    assert max_abs(tail, ["e_x", "e_y", "e_theta"]) < 1e-4
    assert abs(ibs["e_x"].iloc[-1]) < 0.005 * abs(want)


def test_the_integrals_respect_their_clamps_through_a_large_transient(paper):
    """From the built-in scenario's 0.7 m initial offset with tight clamps, the logged integral
    terms reach their bounds and never exceed them (|ξ_v| ≤ v_int_max, |w_int| ≤ v_r κ_max)."""
    sc = with_overrides(
        paper,
        {"simulation.duration": 10.0, "integral_backstepping.v_int_max": 0.05,
         "integral_backstepping.kappa_int_max": 0.1, "integral_backstepping.kix": 2.0,
         "integral_backstepping.kiy": 20.0},
    )  # fmt: skip
    batch = run_batch(sc, NAME, n_runs=1, record="all")
    v_int = batch.signals["v_int"][:, 0]
    w_int = batch.signals["w_int"][:, 0]
    v_r = batch.signals["v_ref"][:, 0]
    assert np.abs(v_int).max() == pytest.approx(0.05, abs=1e-15)
    assert np.all(np.abs(w_int) <= 0.1 * np.abs(v_r) + 1e-15)
    assert np.any(np.isclose(np.abs(w_int), 0.1 * np.abs(v_r), rtol=1e-12, atol=0) & (v_r > 0))


@pytest.fixture(scope="module")
def short(paper):
    """3 s of the paper scenario: Δ = 0.1, the sinusoidal disturbance, a 0.7 m initial offset."""
    return with_overrides(paper, {"simulation.duration": 3.0})


def test_engines_agree(short):
    """python-control's interconnection, the direct loop, a one-run batch and the step API fed
    the simulated poses give the same run, integrator states included: every signal to 1e-9."""
    ref = wmrctl.simulate(short, NAME, engine="interconnect").timeseries
    direct = wmrctl.simulate(short, NAME, engine="direct").timeseries
    batch = run_batch(short, NAME, n_runs=1, record="all")
    ctrl = wmrctl.stepped_controller(short, NAME)
    stepped = []
    for t, x, y, theta in ref[["time", "x", "y", "theta"]].itertuples(index=False):
        ctrl.step(t, (x, y, theta))
        stepped.append(ctrl.signals)
    for name in ("x", "y", "theta", "e_x", "e_y", "e_theta", "v_cmd", "w_cmd", "v", "w"):
        want = ref[name].to_numpy()
        np.testing.assert_allclose(direct[name], want, rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(batch.signals[name][:, 0], want, rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(
            [s[name] for s in stepped], want, rtol=0, atol=1e-9, err_msg=name
        )
    for name in SPEC.signals:
        np.testing.assert_allclose(
            batch.signals[name][:, 0], [s[name] for s in stepped], rtol=0, atol=1e-9, err_msg=name
        )
    # The integral really acted in this run (it is not a test of Kanayama's law alone).
    assert np.abs(batch.signals["v_int"][:, 0]).max() > 1e-3


def test_a_batch_of_gains_equals_the_runs_one_by_one(short):
    """Runs with different integral gains and clamps, in one vectorised batch, each equal their
    own simulation."""
    cases = {
        "integral_backstepping.kix": [0.25, 1.0, 0.05],
        "integral_backstepping.kiy": [5.0, 0.5, 20.0],
        "integral_backstepping.v_int_max": [0.3, 0.02, 1.0],
    }
    batch = run_batch(short, NAME, cases, record="all")
    assert list(batch.status) == ["ok"] * 3
    for i in range(3):
        one = wmrctl.simulate(case_scenario(short, cases, i), NAME, engine="direct")
        for name in ("x", "y", "theta", "v", "w"):
            np.testing.assert_allclose(
                batch.signals[name][:, i], one.timeseries[name], rtol=0, atol=1e-12, err_msg=name
            )
        assert batch.metrics.loc[i, "iae_e_x"] == pytest.approx(one.metrics["iae_e_x"], rel=1e-9)
    assert not np.allclose(batch.signals["x"][:, 0], batch.signals["x"][:, 1])


def test_its_section_and_parameters(paper):
    """[integral_backstepping] holds Kanayama's gains (the baseline's defaults), the integral
    gains, the clamps and the damping mode's zeta_x; they become ibs_* block parameters; a bad
    value is one line."""
    cfg = paper.integral_backstepping
    assert (cfg.kx, cfg.ky, cfg.ktheta) == (
        paper.backstepping.kx, paper.backstepping.ky, paper.backstepping.ktheta
    )  # fmt: skip
    assert set(SPEC.param_names) == {f"ibs_{k}" for k in (*GAINS, "zeta_x")}
    with pytest.raises(ScenarioError, match=r"\[integral_backstepping\] v_int_max: must be > 0"):
        with_overrides(paper, {"integral_backstepping.v_int_max": 0.0})
