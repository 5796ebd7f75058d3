"""The LTV-MPC controller "mpc": its QP, its unconstrained closed form, its constraints and its
failures (the engines' agreement and zero error are the conformance suite's, for every built-in).
"""

import numpy as np
import pytest

import wmrctl
from wmrctl.controllers import get_controller
from wmrctl.controllers.lqr import zoh
from wmrctl.controllers.mpc import MpcProblem, shifted, solve_daqp
from wmrctl.core.trajectory import make_reference
from wmrctl.engines.batch import run_batch
from wmrctl.scenario import ScenarioError, with_overrides

from ..conftest import nominal

quadprog = pytest.importorskip("quadprog")

#: The small lab robot of the bench's ``lab_robot`` family, 0.7 m off its lemniscate.
LAB = {
    "robot.v_max": 0.5,
    "robot.w_max": 2.0,
    "reference.center": [0.5, 0.5],
    "reference.amplitude": [1.0, 0.7],
    "reference.period": 30.0,
    "simulation.initial_pose": [0.0, 0.0, 0.0],
}


def random_qp(rng, n):
    """An MPC QP of horizon ``n`` at a random reference, error, held increment, limits, weights."""
    v = rng.uniform(-1.0, 2.0) + 0.3 * rng.standard_normal(n)
    w = rng.uniform(-2.0, 2.0) + 0.3 * rng.standard_normal(n)
    q = 10.0 ** rng.uniform(-2, 3, 3)
    r = 10.0 ** rng.uniform(-2, 2, 2)
    s = 10.0 ** rng.uniform(-2, 2, 2) * rng.integers(0, 2)
    problem = MpcProblem(n, rng.choice([0.05, 0.1, 0.2]), q, r, s)
    e0 = np.r_[rng.uniform(-1, 1, 2), rng.uniform(-1.5, 1.5)]
    du_prev = rng.uniform(-0.5, 0.5, 2)
    v_max, w_max = rng.uniform(0.3, 3.0), rng.uniform(0.5, 4.0)
    return problem.qp(v, w, e0, du_prev, v_max, w_max, np.cos(e0[2]))


def test_daqp_and_quadprog_find_the_same_optimum_of_its_qps():
    """Random instances of the MPC's own QPs (horizons 1-20, random references, errors, limits
    and weights, the rate term on or off; many with active bounds): DAQP, the controller's
    solver, and quadprog, an independent dual active-set code, give the same optimum to 1e-6,
    and it is feasible and no worse than any other feasible point tried."""
    rng = np.random.default_rng(21)
    active = 0
    for _ in range(200):
        n = int(rng.integers(1, 21))
        H, f, lb, ub = random_qp(rng, n)
        x, flag, _ = solve_daqp(H, f, lb, ub, np.zeros(2 * n, np.int32), 1e-9, 1000)
        C = np.hstack([np.eye(2 * n), -np.eye(2 * n)])
        y = quadprog.solve_qp(H, -f, C, np.r_[lb, -ub])[0]
        assert flag == 1
        assert np.max(np.abs(x - y)) < 1e-6
        assert np.all(x >= lb - 1e-9) and np.all(x <= ub + 1e-9)
        cost = 0.5 * x @ H @ x + f @ x
        other = np.clip(x + 0.01 * rng.standard_normal(x.size), lb, ub)
        assert cost <= 0.5 * other @ H @ other + f @ other + 1e-12
        active += bool(np.any((x <= lb + 1e-9) | (x >= ub - 1e-9)))
    assert active > 50  # the bounds matter in the instances, not only the unconstrained case


def test_a_warm_start_changes_the_iterations_not_the_optimum():
    """Warm-starting DAQP from any active set (the previous solve's, shifted, or a wrong one)
    gives the same optimum to 1e-10 (rounding of the factorisation's updates): the engines
    cannot disagree through their warm starts."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(2, 16))
        H, f, lb, ub = random_qp(rng, n)
        x0, _, sense = solve_daqp(H, f, lb, ub, np.zeros(2 * n, np.int32), 1e-9, 1000)
        for start in (sense, shifted(sense), rng.choice([0, 1, 3], 2 * n).astype(np.int32)):
            x, flag, _ = solve_daqp(H, f, lb, ub, start.copy(), 1e-9, 1000)
            assert flag == 1 and np.max(np.abs(x - x0)) < 1e-10


def hand_riccati(A, B, q, r):
    """The finite-horizon LQR's first gain by the Riccati recursion, written out step by step:
    P_N = Q, K_j = (R + B_jᵀ P B_j)⁻¹ B_jᵀ P A_j, P_j = Q + A_jᵀ P A_j − A_jᵀ P B_j K_j."""
    Q, R = np.diag(q), np.diag(r)
    P = Q
    for j in reversed(range(len(A))):
        K = np.linalg.solve(R + B[j].T @ P @ B[j], B[j].T @ P @ A[j])
        P = Q + A[j].T @ P @ A[j] - A[j].T @ P @ B[j] @ K
    return K


def test_with_inactive_constraints_the_first_move_is_the_finite_horizon_lqr(paper):
    """No limits, no rate weight: the QP is unconstrained and its first move is δu_0 = −K_0 e_0,
    K_0 of the time-varying Riccati recursion along the reference over the horizon (the same
    weights), to 1e-8, at random errors and times of the lemniscate (the step API)."""
    sc = with_overrides(
        paper, {"mpc.horizon": 12, "mpc.sample": 0.05, "mpc.q": [2.0, 20.0, 0.5], "mpc.r": [1, 3]}
    )
    ref = make_reference(sc.reference, sc.simulation.duration)
    rng = np.random.default_rng(5)
    for k in range(20):
        t = 0.05 * (5 * k + 1)  # a solve sample: the first of each hold
        ctrl = wmrctl.stepped_controller(sc, "mpc")  # hold_left = 0: the step solves
        r = ref(t)
        e = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.5, 0.5)]
        # The pose whose error is e (eq. 4 inverted).
        c, s = np.cos(r.theta - e[2]), np.sin(r.theta - e[2])
        pose = (r.x - (c * e[0] - s * e[1]), r.y - (s * e[0] + c * e[1]), r.theta - e[2])
        ctrl.step(t, pose)
        ahead = ref(t + 0.05 * np.arange(12))
        A, B = zoh(ahead.v, ahead.w, 0.05)
        K = hand_riccati(A, B, [2.0, 20.0, 0.5], [1.0, 3.0])
        du = -K @ e
        assert abs(ctrl.signals["dv"] - du[0]) < 1e-8 and abs(ctrl.signals["dw"] - du[1]) < 1e-8


def test_its_linearization_is_the_finite_horizon_lqr_gain(paper):
    """The studies' hook: D = −K_0 of the Riccati recursion with (v_r, w_r) held over the
    horizon, at several points at once (a line, a circle, reversing, a stop)."""
    sc = with_overrides(paper, {"mpc.horizon": 8})
    spec = get_controller("mpc")
    setup = spec.make_setup(sc)
    gains = spec.gains(spec.params(sc.controller_config(spec)))
    v = np.array([0.5, 1.0, -0.7, 0.0])
    w = np.array([0.0, 0.8, -1.2, 0.0])
    D = spec.analysis.linearization(gains, setup, v, w).D
    for i in range(v.size):
        A, B = zoh(v[i], w[i], setup.h)
        K = hand_riccati([A] * 8, [B] * 8, [1.0, 10.0, 1.0], [1.0, 1.0])
        assert np.max(np.abs(D[i] + K)) < 1e-10


def test_on_a_circle_the_analytic_linearization_is_the_blocks(paper):
    """On a circle the reference ahead is the held one, so the frozen-time hook is exact: the
    sampled loop closed with it has the eigenvalues of the loop closed with control.linearize
    of the controller's own block (to 1e-6), and the frozen-time ZOH model's ρ is the sampled
    loop map's (to 1e-6). (On the lemniscate the block sees the reference change over its
    1.5 s horizon, which no function of (v_r, w_r) alone can: tests/analysis/test_linearize.py
    checks the other controllers there.)"""
    from wmrctl.analysis import linearize as L
    from wmrctl.systems import stability as S

    circle = {"kind": "circle", "radius": 1.0, "period": 20.0}
    sc = with_overrides(paper, {"reference": circle, "simulation.duration": 12.0})
    t = np.array([0.0, 3.1, 11.0])
    analytic = L.sampled_closed_loop(sc, "mpc", t, 0.01)
    numeric = L.sampled_closed_loop(sc, "mpc", t, 0.01, numeric=True)
    for a, n in zip(analytic, numeric, strict=True):
        assert L.match_eigenvalues(a, n) < 1e-6
    ref = make_reference(sc.reference, 12.0)
    rho_loop = S.spectral_radius(S.sampled_error_map(sc, "mpc", 200))
    rho_zoh = L.rho_along(sc, "mpc", [2.0], 0.01, 1.0, ref)[0]
    assert abs(rho_loop - rho_zoh) < 1e-6 and rho_loop < 1.0


@pytest.fixture(scope="module")
def lab(paper):
    """The lab robot's limits, 0.7 m off the 1.0 m x 0.7 m lemniscate, 4 s (the limits active)."""
    return with_overrides(nominal(paper), {**LAB, "simulation.duration": 4.0})


def test_the_optimiser_keeps_the_command_within_the_limits(lab):
    """Starting 0.7 m off with |v| <= 0.5 m/s, |w| <= 2 rad/s: at every solve the command before
    the limiter is already within the limits (the QP's bounds), and it sits at a limit for a
    while (the constraints are active, not idle)."""
    res = wmrctl.simulate(lab, "mpc", engine="direct", checks=False)
    ts = res.timeseries
    hold = round(lab.mpc.sample / lab.simulation.dt)
    solves = ts.iloc[::hold]
    assert res.status == "ok"
    assert np.all(np.abs(solves["v_cmd"]) <= 0.5 + 1e-9)
    assert np.all(np.abs(solves["w_cmd"]) <= 2.0 + 1e-9)
    at_limit = (np.abs(solves["v_cmd"]) > 0.5 - 1e-6) | (np.abs(solves["w_cmd"]) > 2.0 - 1e-6)
    assert at_limit.sum() >= 3


def test_with_active_constraints_every_engine_gives_the_same_run(lab):
    """With the bounds active, interconnect ≡ direct ≡ batch ≡ step API to 1e-9 (DAQP returns
    the optimum of its active set to rounding, whatever the warm start)."""
    sc = with_overrides(lab, {"simulation.duration": 1.5})
    cols = ["x", "y", "theta", "v", "w", "dv", "dw"]
    ref = wmrctl.simulate(sc, "mpc", engine="interconnect", checks=False).timeseries
    direct = wmrctl.simulate(sc, "mpc", engine="direct", checks=False).timeseries
    assert np.max(np.abs(ref[cols].to_numpy() - direct[cols].to_numpy())) < 1e-9
    batch = run_batch(sc, "mpc", n_runs=2, record="all")
    for col in cols:
        assert np.max(np.abs(batch.signals[col] - ref[col].to_numpy()[:, None])) < 1e-9
    ctrl = wmrctl.stepped_controller(sc, "mpc")
    for k in range(len(ref)):
        row = ref.iloc[k]
        v, w = ctrl.step(row["time"], (row["x"], row["y"], row["theta"]))
        assert abs(v - row["v"]) < 1e-9 and abs(w - row["w"]) < 1e-9


def test_the_mujoco_loop_runs_it_within_the_limits(lab):
    """The MuJoCo plant's loop calls the same control step: the run is ok and the sent command
    stays within the robot's limits."""
    pytest.importorskip("mujoco")
    sc = with_overrides(lab, {"plant.model": "mujoco", "simulation.duration": 1.0})
    res = wmrctl.simulate(sc, "mpc", engine="direct", checks=False)
    assert res.status == "ok"
    assert np.max(np.abs(res.timeseries["v"])) <= 0.5 + 1e-12


def test_a_failed_solve_is_the_status_solve_failed_never_a_zero_command(lab):
    """An iteration limit DAQP cannot meet (1, with active bounds): the run's status is
    ``solve_failed``, its message names the time and DAQP's exit flag, its metrics are NaN, and
    the command at the failure is NaN (a zero command would pass for a result); in a batch too."""
    sc = with_overrides(lab, {"mpc.iter_limit": 1, "simulation.duration": 1.0})
    res = wmrctl.simulate(sc, "mpc", engine="direct")
    assert res.status == "solve_failed"
    assert "QP solve failed at t = 0 s" in res.message and "exit flag -4" in res.message
    assert "\n" not in res.message
    assert np.isnan(res.metrics["rmse_e_y"])
    assert np.isnan(res.timeseries["v_cmd"].iloc[0])
    batch = run_batch(sc, "mpc", n_runs=2)
    assert list(batch.status) == ["solve_failed"] * 2
    assert "solve_failed" in batch.messages


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"mpc.horizon": 0}, r"\[mpc\] horizon"),
        ({"mpc.tolerance": -1.0}, r"\[mpc\] tolerance"),
        ({"mpc.r_rate": [-1.0, 0.0]}, r"\[mpc\] r_rate"),
        ({"mpc.q": [1.0, 0.0, 1.0]}, r"\[mpc\] q"),
        ({"mpc.solver": "osqp"}, r"mpc"),
        ({"mpc.sample": -0.1}, r"\[mpc\] sample"),
    ],
)
def test_bad_keys_are_refused_in_one_line(paper, override, match):
    """A horizon below 1, a negative tolerance, rate weight or sample, a zero state weight, an
    unknown key: one line naming the key."""
    with pytest.raises(ScenarioError, match=match) as err:
        with_overrides(paper, override)
    assert "\n" not in str(err.value)


def test_the_mpc_sample_is_a_whole_number_of_simulation_samples(paper):
    """The increment is held for a whole number (>= 1) of simulation samples, the nearest to
    ``sample``: 0.016 s at dt = 0.01 s is 2 samples, 0.001 s is 1, 0 is dt; the run solves
    once per hold (the held increment repeats in between)."""
    spec = get_controller("mpc")
    for sample, hold in ((0.016, 2), (0.001, 1), (0.0, 1), (0.1, 10)):
        sc = with_overrides(paper, {"mpc.sample": sample, "simulation.duration": 0.5})
        setup = spec.make_setup(sc)
        assert setup.hold == hold and abs(setup.h - hold * 0.01) < 1e-15
    sc = with_overrides(paper, {"mpc.sample": 0.03, "simulation.duration": 0.5})
    dv = wmrctl.simulate(sc, "mpc", engine="direct", checks=False).timeseries["dv"].to_numpy()
    assert np.all(dv[1:3] == dv[0]) and dv[3] != dv[0]


def test_a_solve_over_several_weight_sets_is_each_weight_sets_own_qp(lab):
    """The prediction (Φ, Γ) of the reference ahead does not depend on the weights, so a
    solve computes it once for all the weight sets of its runs (a tuner's generation): each
    run's move is, bit for bit, the optimum of the QP ``matrices`` builds for its own weights
    alone (the per-weight assembly the solve replaced)."""
    from wmrctl.controllers.mpc import bounds

    setup = get_controller("mpc").make_setup(lab)
    rng = np.random.default_rng(7)
    runs = 6
    weights = np.repeat(10.0 ** rng.uniform(-1, 2, (3, 7)), 2, axis=0)  # 3 sets, 2 runs each
    error = np.c_[rng.uniform(-0.3, 0.3, (runs, 2)), rng.uniform(-0.5, 0.5, runs)]
    held = rng.uniform(-0.1, 0.1, (runs, 2))
    t, v_r, w_r = 2.0, 0.3, 0.4
    moves, failed = setup.solve(t, v_r, w_r, error, held, weights)
    assert not failed.any()
    v_ahead, w_ahead = setup.ahead(t, v_r, w_r)
    lb, ub = bounds(v_ahead, w_ahead, setup.v_max, setup.w_max, np.cos(error[:, 2]))
    for i in range(runs):
        H, F, G = setup.problem(weights[i]).matrices(v_ahead, w_ahead)
        f = F @ error[i] + G @ held[i]
        start = np.zeros(2 * setup.n, dtype=np.int32)  # the first solve of each run: cold
        x, flag, _ = solve_daqp(H, f, lb[i], ub[i], start, setup.tolerance, setup.iter_limit)
        assert flag == 1
        assert x[:2].tobytes() == moves[i].tobytes()
    assert np.ptp(moves[::2, 1]) > 1e-3  # the weight sets do give other moves


def test_the_condensed_matrices_are_those_of_the_reference_ahead():
    """``condensed(prediction(zoh(...)))`` is ``matrices(...)``: H = 2(ΓᵀQ̄Γ + R̄ + DᵀS̄D),
    F = 2ΓᵀQ̄Φ, and H is symmetric positive definite."""
    rng = np.random.default_rng(3)
    problem = MpcProblem(8, 0.1, [1.0, 10.0, 0.5], [1.0, 3.0], [0.5, 0.2])
    v, w = 0.4 + 0.1 * rng.standard_normal(8), 0.3 * rng.standard_normal(8)
    H, F, G = problem.matrices(v, w)
    from wmrctl.controllers.mpc import prediction

    Phi, Gamma = prediction(*zoh(v, w, 0.1))
    qbar = np.diag(np.tile([1.0, 10.0, 0.5], 8))
    np.testing.assert_allclose(F, 2 * Gamma.T @ qbar @ Phi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(H, H.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(H).min() > 0
    H2, F2, _ = problem.condensed(Phi, Gamma)
    assert H2.tobytes() == H.tobytes() and F2.tobytes() == F.tobytes()
