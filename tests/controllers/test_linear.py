"""The linear baseline (Klančar et al. 2017, §3.3): law, design, linearisation and engines."""

import math

import numpy as np
import pytest

import wmrctl
from wmrctl.controllers import get_controller
from wmrctl.controllers.guarded import make_step
from wmrctl.engines.batch import case_scenario, run_batch
from wmrctl.scenario import ScenarioError, with_overrides

from ..conftest import max_abs, nominal, on_reference

NAME = "linear"
SPEC = get_controller(NAME)
DEFAULTS = SPEC.gains(SPEC.params(SPEC.config()))


def _law(e, r, q, z, g):
    """The registered law at t = 0 (stateless: it reads neither dt nor a setup)."""
    return SPEC.law(make_step(SPEC, 0.0, 0.01, np.asarray(e, dtype=float), r, q, z, g, None))


def hand_law(e, v_r, w_r, zeta, g):
    """The textbook law written out for one point, scalar by scalar."""
    ex, ey, eth = e
    k = 2.0 * zeta * math.sqrt(w_r**2 + g * v_r**2)
    return v_r * math.cos(eth) + k * ex, w_r + g * v_r * ey + k * eth


POINTS = [
    # (e, v_r, w_r, zeta, g)
    ((0.1, -0.05, 0.2), 0.3, 0.0, 0.7, 10.0),
    ((-0.3, 0.2, -1.0), 0.5, 1.2, 1.0, 60.0),
    ((0.0, 0.0, math.pi), 0.2, -0.4, 0.3, 2.0),
    ((0.05, 0.05, 0.05), 0.0, 0.0, 0.7, 10.0),  # standstill: no feedback at all
]


@pytest.mark.parametrize(("e", "v_r", "w_r", "zeta", "g"), POINTS)
def test_law_matches_a_hand_computation(e, v_r, w_r, zeta, g):
    """v = v_r cos e_θ + k1 e_x, w = w_r + g v_r e_y + k1 e_θ with k1 = 2ζ sqrt(w_r² + g v_r²),
    evaluated through the registered controller's ``law`` with its gains mapping."""
    r = np.array([0.0, 0.0, 0.0, v_r, w_r])
    v, w, logged = _law(np.array(e), r, np.zeros(3), np.zeros(0), {"zeta": zeta, "g": g})
    want_v, want_w = hand_law(e, v_r, w_r, zeta, g)
    assert v == pytest.approx(want_v, abs=1e-14) and w == pytest.approx(want_w, abs=1e-14)
    assert logged["k1"] == pytest.approx(2 * zeta * math.sqrt(w_r**2 + g * v_r**2), abs=1e-14)


def test_law_broadcasts_over_runs():
    """Errors (R, 3) and gains (R,) give R commands, each the hand computation of its run."""
    e = np.array([p[0] for p in POINTS])
    zeta = np.array([p[3] for p in POINTS])
    g = np.array([p[4] for p in POINTS])
    v_r, w_r = 0.4, -0.3  # one reference sample for all runs, as in a batch
    v, w, _ = _law(e, np.array([0.0, 0, 0, v_r, w_r]), np.zeros((4, 3)), np.zeros((4, 0)),
                   {"zeta": zeta, "g": g})  # fmt: skip
    assert v.shape == w.shape == (4,)
    for i in range(4):
        want = hand_law(e[i], v_r, w_r, zeta[i], g[i])
        np.testing.assert_allclose([v[i], w[i]], want, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.31, 0.31), (0.5, -2.0), (-0.2, 0.4)])
def test_linearization_is_the_jacobian_of_the_law(v_r, w_r):
    """The analytic D equals central differences of the law about zero error (h = 1e-6)."""
    g = {"zeta": 0.8, "g": 25.0}
    lin = SPEC.analysis.linearization(g, None, v_r, w_r)
    r = np.array([0.0, 0.0, 0.0, v_r, w_r])
    h = 1e-6
    D = np.zeros((2, 3))
    for j in range(3):
        de = np.zeros(3)
        de[j] = h
        up = _law(de, r, np.zeros(3), np.zeros(0), g)
        down = _law(-de, r, np.zeros(3), np.zeros(0), g)
        D[:, j] = (np.array(up[:2]) - np.array(down[:2])) / (2 * h)
    np.testing.assert_allclose(lin.D, D, rtol=0, atol=1e-8)
    assert lin.H.shape == (2, 0) and lin.F.shape == (0, 0) and lin.G.shape == (0, 3)


@pytest.mark.parametrize(("v_r", "w_r"), [(0.3, 0.0), (0.314, 0.314), (0.5, 2.0)])
@pytest.mark.parametrize("zeta", [0.4, 0.7, 1.3])
def test_designed_poles_of_the_error_dynamics(v_r, w_r, zeta):
    """The design of §3.3: the error dynamics of eq. (5) linearised along a reference of constant
    (v_r, w_r) close with the poles of (s + 2ζa)(s² + 2ζa s + a²), a = sqrt(w_r² + g v_r²)."""
    g = 10.0
    a = math.sqrt(w_r**2 + g * v_r**2)
    # ė = A e + B δu about zero error, δu the deviation of (v, w) from (v_r, w_r).
    A = np.array([[0.0, w_r, 0.0], [-w_r, 0.0, v_r], [0.0, 0.0, 0.0]])
    B = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    D = SPEC.analysis.linearization({"zeta": zeta, "g": g}, None, v_r, w_r).D
    got = np.sort_complex(np.linalg.eigvals(A + B @ D))
    want = np.sort_complex(np.concatenate([[-2 * zeta * a], np.roots([1, 2 * zeta * a, a * a])]))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)


def test_linearization_broadcasts_over_runs_and_samples():
    """Gains (R,) and reference speeds (N, 1) give (N, R, 2, 3), each the scalar linearisation."""
    zeta = np.array([0.5, 1.0])
    v_r = np.array([[0.1], [0.4], [0.7]])
    lin = SPEC.analysis.linearization({"zeta": zeta, "g": 10.0}, None, v_r, 0.2)
    assert lin.D.shape == (3, 2, 2, 3)
    for i in range(3):
        for j in range(2):
            one = SPEC.analysis.linearization({"zeta": zeta[j], "g": 10.0}, None, v_r[i, 0], 0.2)
            np.testing.assert_allclose(lin.D[i, j], one.D, rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", ["circle", "line"])
def test_zero_initial_error_stays_zero(paper, kind):
    """Starting on a reference of constant (v_r, w_r) with Δ = 0 and d = 0, the held command is
    exactly the reference's, so the error stays at rounding level (< 1e-6) for 20 s."""
    sc = on_reference(nominal(paper, **{"reference": {"kind": kind}, "simulation.duration": 20.0}))
    result = wmrctl.simulate(sc, NAME, engine="direct")
    assert result.ok
    assert max_abs(result.timeseries, ["e_x", "e_y", "e_theta"]) < 1e-6


def test_model_error_leaves_it_a_steady_along_track_error(paper):
    """No integral action: on a line under Δ the robot realises (1 + Δ)(v_r + k1 e_x) = v_r in
    steady state, so e_x settles at −Δ v_r / ((1 + Δ) k1), k1 = 2ζ sqrt(g) v_r (here w_r = 0)."""
    sc = on_reference(
        nominal(paper, **{"reference": {"kind": "line"}, "simulation.duration": 20.0})
    )
    sc = with_overrides(sc, {"plant.uncertainty": 0.1})
    ts = wmrctl.simulate(sc, NAME, engine="direct").timeseries
    v_r, zeta, g = sc.reference.speed, sc.linear.zeta, sc.linear.g
    want = -0.1 * v_r / (1.1 * 2 * zeta * math.sqrt(g) * v_r)
    assert ts["e_x"].iloc[-1] == pytest.approx(want, rel=1e-4)


@pytest.fixture(scope="module")
def short(paper):
    """3 s of the paper scenario: Δ = 0.1, the sinusoidal disturbance, a 0.7 m initial offset."""
    return with_overrides(paper, {"simulation.duration": 3.0})


def test_engines_agree(short):
    """python-control's interconnection, the direct loop, a one-run batch and the step API fed
    the simulated poses give the same run: every logged signal to 1e-9."""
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
    np.testing.assert_allclose(
        batch.signals["k1"][:, 0], [s["k1"] for s in stepped], rtol=0, atol=1e-12
    )


def test_a_batch_of_gains_equals_the_runs_one_by_one(short):
    """Runs with different ζ and g, in one vectorised batch, each equal their own simulation."""
    cases = {"linear.zeta": [0.7, 0.3, 1.5], "linear.g": [10.0, 80.0, 2.0]}
    batch = run_batch(short, NAME, cases, record="all")
    assert list(batch.status) == ["ok"] * 3
    for i in range(3):
        one = wmrctl.simulate(case_scenario(short, cases, i), NAME, engine="direct")
        for name in ("x", "y", "theta", "v", "w"):
            np.testing.assert_allclose(
                batch.signals[name][:, i], one.timeseries[name], rtol=0, atol=1e-12, err_msg=name
            )
        assert batch.metrics.loc[i, "iae_e_x"] == pytest.approx(one.metrics["iae_e_x"], rel=1e-9)
    # Different gains are different runs (the batch really varied them).
    assert not np.allclose(batch.signals["x"][:, 0], batch.signals["x"][:, 1])


def test_its_section_and_parameters(paper):
    """The [linear] section holds ζ and g with their defaults; they become the block parameters
    lin_zeta, lin_g; a bad value is one line naming the key."""
    assert paper.linear.zeta == 0.7 and paper.linear.g == 10.0
    assert SPEC.param_names == ("lin_zeta", "lin_g")
    assert SPEC.batch_keys == ("linear.zeta", "linear.g")
    with pytest.raises(ScenarioError, match=r"\[linear\] zeta: must be > 0") as info:
        with_overrides(paper, {"linear.zeta": -1.0})
    assert "\n" not in str(info.value)
    assert DEFAULTS == {"zeta": 0.7, "g": 10.0}
