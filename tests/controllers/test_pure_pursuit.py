"""Pure pursuit (Coulter 1992) as a plug-in: its law, its linearisation, its geometry on lines,
circles and a lemniscate, a stopped reference, and every engine giving the same run."""

import math

import numpy as np
import pytest

import wmrctl
from wmrctl import simulate, with_overrides
from wmrctl.controllers import get_controller, pure_pursuit
from wmrctl.controllers.guarded import make_step
from wmrctl.controllers.pure_pursuit import arc_point
from wmrctl.core.posture import posture_error
from wmrctl.core.trajectory import make_reference
from wmrctl.engines.batch import case_scenario, run_batch

from ..conftest import nominal, on_reference

NAME = "pure_pursuit"
LINE = {"kind": "line", "start": [0.0, 0.0], "heading": 0.0, "speed": 0.5}
CIRCLE = {"kind": "circle", "center": [0.0, 0.0], "radius": 1.0, "period": 20.0}


@pytest.fixture(scope="module")
def spec():
    return get_controller(NAME)


def _law(spec, scenario, t, q, **gains):
    """The law of ``spec`` at ``t`` for pose(s) ``q``, with the scenario's gains overridden."""
    g = spec.gains(spec.params(scenario.controller_config(spec)))
    g.update(gains)
    s = spec.make_setup(scenario)
    r = make_reference(scenario.reference, scenario.simulation.duration)(t).stacked()
    q = np.asarray(q, dtype=float)
    z = np.zeros(q.shape[:-1] + (0,))
    dt = scenario.simulation.dt
    return spec.law(make_step(spec, t, dt, posture_error(r[0:3], q), r, q, z, g, s))


def test_law_matches_a_hand_computation_and_broadcasts_over_runs(paper, spec):
    """On the line y = 0 at 0.5 m/s with T_la = 1 s the look-ahead point at t = 0 is (0.5, 0).

    Run 0 at (0, −0.5) heading 0: the point lies at (0.5, 0.5) in the robot frame, α = π/4,
    L_d = √0.5, κ = 2 sin α / L_d = 2 1/m, v = v_r = 0.5 m/s, w = 1 rad/s. Run 1 at
    (0.48, 0.01), k_v = 2: the point is 2.2 cm away, inside L_min = 5 cm, so κ =
    2·(−0.01)/L_min² = −8 1/m, v = 0.5 + 2·(−0.48) = −0.46 m/s, w = v κ = 3.68 rad/s. Run 2
    stands on the point facing +y (L_d = 0): a finite, zero curvature, not 0/0. The three runs
    at once equal each run alone (to rounding), and a per-run look-ahead array equals the
    scalar one.
    """
    sc = with_overrides(paper, {"reference": LINE, "simulation.duration": 2.0})
    q = np.array([[0.0, -0.5, 0.0], [0.48, 0.01, 0.0], [0.5, 0.0, math.pi / 2]])
    kv = np.array([1.0, 2.0, 1.0])
    v, w, logged = _law(spec, sc, 0.0, q, kv=kv)
    np.testing.assert_allclose(v, [0.5, -0.46, 0.0], atol=1e-15)
    np.testing.assert_allclose(w, [1.0, 3.68, 0.0], atol=1e-14)
    np.testing.assert_allclose(logged["kappa"], [2.0, -8.0, 0.0], atol=1e-13)
    np.testing.assert_allclose(logged["alpha"][0], math.pi / 4, atol=1e-15)
    np.testing.assert_allclose(logged["l_d"], [math.sqrt(0.5), math.hypot(0.02, 0.01), 0.0])
    for i in range(3):
        vi, wi, _ = _law(spec, sc, 0.0, q[i], kv=kv[i])
        # Two code paths: a batch's strided columns and one run's scalars may take different
        # NumPy loops (SIMD or libm) for hypot/arctan2/sin; 1e-12 relative.
        assert (vi, wi) == pytest.approx((v[i], w[i]), rel=1e-12, abs=1e-15)
    va, wa, _ = _law(spec, sc, 0.0, q, kv=kv, lookahead=np.ones(3))
    np.testing.assert_allclose(va, v, rtol=0, atol=1e-15)
    np.testing.assert_allclose(wa, w, rtol=0, atol=1e-14)


def test_linearisation_is_the_jacobian_of_the_law_on_a_circle(paper, spec):
    """On a circle the look-ahead point is exactly on the arc of the current (v_r, w_r), so the
    analytic D equals central differences of the law in the posture error (to 1e-7), and at
    e = 0 the law commands exactly u_r = (v_r, w_r) (κ = 1/R: zero error is an equilibrium)."""
    sc = with_overrides(paper, {"reference": CIRCLE, "simulation.duration": 5.0})
    g = spec.gains(spec.params(sc.controller_config(spec)))
    s = spec.make_setup(sc)
    t = 1.3
    r = make_reference(sc.reference, 5.0)(t).stacked()

    def u(e):
        theta = r[2] - e[2]
        c, sn = math.cos(theta), math.sin(theta)
        q = np.array([r[0] - (c * e[0] - sn * e[1]), r[1] - (sn * e[0] + c * e[1]), theta])
        v, w, _ = spec.law(t, posture_error(r[0:3], q), r, q, None, g, s)
        return np.array([v, w])

    np.testing.assert_allclose(u(np.zeros(3)), r[3:5], rtol=1e-13)
    h = 1e-6
    fd = np.stack([(u(h * np.eye(3)[j]) - u(-h * np.eye(3)[j])) / (2 * h) for j in range(3)], 1)
    D = pure_pursuit.linearization(g, s, r[3], r[4]).D
    np.testing.assert_allclose(D, fd, rtol=0, atol=1e-7)


def test_on_a_line_the_lateral_loop_has_wn_sqrt2_over_t_and_zeta_one_over_sqrt2(spec):
    """Linearised on a line (w_r = 0), ė = A e + B D e has the along-track pole −k_v and the
    lateral pair of s² + (2/T_la) s + 2/T_la² (ω_n = √2/T_la, ζ = 1/√2) whatever v_r:
    pure pursuit's classical result, stable for every look-ahead."""
    for v_r, T, kv in ((0.5, 1.0, 1.0), (0.2, 0.3, 2.5)):
        g = {"lookahead": T, "kv": kv, "min_distance": 0.05}
        # Eq. (5) linearised about e = 0 on a line: ė_x = −δv, ė_y = v_r e_θ, ė_θ = −δw.
        A = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, v_r], [0.0, 0.0, 0.0]])
        B = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
        D = pure_pursuit.linearization(g, None, v_r, 0.0).D
        poles = np.linalg.eigvals(A + B @ D)
        poles = poles[np.argsort(poles.imag)]
        want = np.array([(-1 - 1j) / T, -kv, (-1 + 1j) / T])
        np.testing.assert_allclose(poles, want, atol=1e-12)
    # The look-ahead point of an arc: on a circle it is on the circle, a chord 2R sin(φ/2) away.
    a, b = arc_point(0.3, 0.6, 1.2)
    assert math.hypot(a, b - 0.5) == pytest.approx(0.5, abs=1e-15)
    assert math.hypot(a, b) == pytest.approx(2 * 0.5 * math.sin(0.36), rel=1e-14)


@pytest.mark.parametrize("reference", [LINE, CIRCLE], ids=["line", "circle"])
def test_zero_initial_error_stays_zero_on_constant_curvature(paper, reference):
    """Started on a line or a circle, nominal plant, no disturbance: the arc through the robot and
    a look-ahead point on the reference is the reference itself, so w = w_r and v = v_r at every
    sample and the error stays at the integrator's rounding (below 1e-9 m, rad over 20 s) —
    exactly zero on constant curvature, unlike the lemniscate below."""
    sc = on_reference(nominal(with_overrides(paper, {"reference": reference,
                                                     "simulation.duration": 20.0})))  # fmt: skip
    ts = simulate(sc, NAME, engine="direct").timeseries
    assert np.abs(ts[["e_x", "e_y", "e_theta"]].to_numpy()).max() < 1e-9


def test_it_cuts_corners_on_a_lemniscate_by_about_the_square_of_the_lookahead(paper):
    """On the lemniscate the curvature changes over the look-ahead, so the pursued arc is not
    the reference: from zero initial error the position error grows, but it is a corner-cutting
    error of the chord, not a drift: below 5 cm with T_la = 1 s, and halving T_la divides it by
    more than 4 (at least the T_la² of a chord's sagitta)."""
    base = on_reference(nominal(with_overrides(paper, {"simulation.duration": 30.0})))
    worst = []
    for T in (1.0, 0.5):
        ts = simulate(with_overrides(base, {"pure_pursuit.lookahead": T}), NAME,
                      engine="direct").timeseries  # fmt: skip
        worst.append(float(np.hypot(ts["e_x"], ts["e_y"]).max()))
    assert 1e-3 < worst[0] < 0.05
    assert worst[0] / worst[1] > 4.0


def test_a_stopped_reference_brings_the_robot_to_rest_without_nan(paper):
    """The waypoint reference stops at its last point (v_r = 0 from then on): the look-ahead
    point collapses onto it, L_d → 0, and the L_min floor keeps κ finite, so every signal stays
    finite and the robot comes to rest there (v → 0 as k_v e_x → 0)."""
    sc = nominal(with_overrides(paper, {"reference": {"kind": "waypoints"},
                                        "simulation.duration": 25.0,
                                        "simulation.initial_pose": [0.0, -0.1, 0.2]}))  # fmt: skip
    result = simulate(sc, NAME, engine="direct")
    ts = result.timeseries
    assert result.status == "ok"
    assert np.isfinite(ts.select_dtypes("number").to_numpy()).all()
    assert (ts["v_ref"].iloc[-500:] == 0).all()
    assert abs(ts["v"].iloc[-1]) < 1e-6 and abs(ts["w"].iloc[-1]) < 1e-6
    assert math.hypot(ts["e_x"].iloc[-1], ts["e_y"].iloc[-1]) < 0.05


def test_every_engine_gives_the_same_run(short, spec):
    """interconnect ≡ direct ≡ a batch run ≡ the step API along the run, every logged signal
    to 1e-9, on 3 s of the paper scenario (Δ = 0.1, sinusoidal disturbance, off-reference
    start) with saturation; the step API also off the sample grid (reference evaluated there)."""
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
    # Off the grid: the table is a cache; the reference is evaluated at t + T_la directly.
    ctrl.reset()
    t, q = 0.123456, (0.1, -0.2, 0.3)
    v, w = ctrl.step(t, q)
    g = spec.gains(ctrl.params)
    ahead = make_reference(sc.reference, 3.0)(t + g["lookahead"])
    r = make_reference(sc.reference, 3.0)(t).stacked()
    from wmrctl.controllers.pure_pursuit import pure_pursuit

    vv, ww, *_ = pure_pursuit(np.array(q), (ahead.x, ahead.y), posture_error(r[:3], q), r[3],
                              g["kv"], g["min_distance"])  # fmt: skip
    assert (v, w) == pytest.approx((min(vv, 0.6), float(np.clip(ww, -2, 2))), abs=1e-15)


def test_a_batch_of_gains_equals_the_runs_one_by_one(short):
    """Runs of different look-ahead times and along-track gains in one batch each equal their
    own direct simulation (per-run look-ahead points evaluated for each run), to 1e-12."""
    sc = with_overrides(short, {"simulation.duration": 3.0})
    cases = {"pure_pursuit.lookahead": [1.0, 0.4, 2.0], "pure_pursuit.kv": [1.0, 3.0, 0.5]}
    batch = run_batch(sc, NAME, cases, record="all")
    for i in range(3):
        one = simulate(case_scenario(sc, cases, i), NAME, engine="direct").timeseries
        for name in ("x", "y", "theta", "v", "w", "kappa"):
            np.testing.assert_allclose(batch.signals[name][:, i], one[name], rtol=0, atol=1e-12)
    assert batch.signals["x"][-1, 0] != batch.signals["x"][-1, 1]
