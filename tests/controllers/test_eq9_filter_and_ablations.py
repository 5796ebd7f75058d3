"""Issue 20: eq. (9)'s velocity filter, the FLC's own saturation, and the two ablations."""

import numpy as np
import pytest

from wmrctl import simulate, with_overrides
from wmrctl.controllers import fuzzy as law
from wmrctl.controllers.spec import Context
from wmrctl.controllers.step import COMMON_SIGNALS, OWN_EXCESS_SIGNALS
from wmrctl.core.fuzzy import FLC, TABLE_I
from wmrctl.engines.batch import run_batch

from ..conftest import nominal

DT = 0.01
COLUMNS = ["x", "y", "theta", "v", "w", "v_cmd", "w_cmd"]


@pytest.fixture(scope="module")
def brief(paper):
    """The paper's scenario (Δ = 0.1, sinusoidal disturbance) cut to 3 s."""
    return with_overrides(paper, {"simulation.duration": 3.0})


def _line_poses(n, v, rng=None, sigma=0.0):
    """Poses of a robot at speed v [m/s] along x, sampled every DT, with white noise on x."""
    x = v * DT * np.arange(n)
    if rng is not None:
        x = x + sigma * rng.standard_normal(n)
    return np.stack([x, np.zeros(n), np.zeros(n)], axis=-1)


def _estimates(poses, alpha):
    """The measured eq. (9) velocity error along ``poses`` with no command (v_e = −v̂), through
    the law's own functions: velocity_error, then feedforward_update remembering it."""
    state = law.feedforward_initial_state(poses[0])
    out = []
    for q in poses[1:]:
        v_e, w_e = law.velocity_error(state, q, DT, "measured", alpha)
        out.append(-v_e)
        state = law.feedforward_update(q, np.zeros(2), np.zeros(2), np.array([v_e, w_e]))
    return np.array(out)


# ---------------------------------------------------------------------------------------------
# The filter


def test_filter_zero_is_todays_unfiltered_eq9_bit_for_bit():
    """With velocity_filter = 0 (α = 1) eq. (9) is today's formula bit for bit, in both modes
    and on a batch: v_r cos e_θ + γ1·(v_prev − v̂), w_r + γ2·(w_prev − ŵ) (measured) and
    v_r cos e_θ + γ1·v_ff_prev (literal), whatever the filter's state holds."""
    rng = np.random.default_rng(3)
    n = 64
    q_prev, q = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    u, u_ff, u_e = rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    state = law.feedforward_update(q_prev, u, u_ff, u_e)
    e_th, v_r, w_r = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    alpha = law.lowpass_alpha(np.zeros(n), DT)
    assert np.all(alpha == 1.0)
    v_hat, w_hat = law.pose_velocity(q_prev, q, DT)
    want = {
        "measured": (v_r * np.cos(e_th) + 0.7 * (u[:, 0] - v_hat), w_r + 1.3 * (u[:, 1] - w_hat)),
        "literal": (v_r * np.cos(e_th) + 0.7 * u_ff[:, 0], w_r + 1.3 * u_ff[:, 1]),
    }
    for mode, (v_want, w_want) in want.items():
        v_ff, w_ff = law.feedforward(state, q, e_th, v_r, w_r, 0.7, 1.3, DT, mode, alpha)
        assert np.array_equal(v_ff, v_want) and np.array_equal(w_ff, w_want), mode


def test_filter_zero_leaves_the_time_series_as_they_were(brief):
    """The filter's key at 0 and the new diagnostics change no column and no number of the
    paper controller's time series (the columns are the common signals and v_ff, w_ff, v_fb,
    w_fb, as before); setting the filter changes the run."""
    base = simulate(brief, "fuzzy", engine="direct").timeseries
    zero = simulate(with_overrides(brief, {"fuzzy.velocity_filter": 0.0}), "fuzzy", engine="direct")
    assert not set(OWN_EXCESS_SIGNALS) & set(base.columns)
    assert {"v_ff", "w_ff", "v_fb", "w_fb"} <= set(base.columns)
    assert set(COMMON_SIGNALS) <= set(base.columns)
    assert zero.timeseries.equals(base)
    on = simulate(with_overrides(brief, {"fuzzy.velocity_filter": 0.1}), "fuzzy", engine="direct")
    assert not np.allclose(on.timeseries["v"], base["v"], rtol=0, atol=1e-6)


def test_alpha_is_the_exact_discretisation_of_the_first_order_lag():
    """α = 1 − exp(−dt/τ): a constant input held over n samples leaves the fraction
    exp(−n·dt/τ) of the initial gap, as the continuous lag τ·dy/dt = u − y does."""
    tau = 0.07
    alpha = float(law.lowpass_alpha(tau, DT))
    y = 0.0
    for _ in range(30):
        y = float(law.lowpass(y, 1.0, alpha))
    assert 1.0 - y == pytest.approx(np.exp(-30 * DT / tau), rel=1e-12)
    assert law.lowpass_alpha(0.0, DT) == 1.0


def test_filtered_estimate_of_a_constant_speed_converges_to_the_speed():
    """On poses of a robot at a constant 0.4 m/s the filtered estimate starts from 0 (no motion
    before the first sample) and reaches the speed as 1 − (1 − α)^k: within 1e-9 after 30 τ."""
    tau, v = 0.1, 0.4
    alpha = float(law.lowpass_alpha(tau, DT))
    est = _estimates(_line_poses(301, v), alpha)
    k = np.arange(1, est.size + 1)
    np.testing.assert_allclose(est, v * (1.0 - (1.0 - alpha) ** k), rtol=0, atol=1e-12)
    assert est[-1] == pytest.approx(v, abs=1e-9)
    assert _estimates(_line_poses(3, v), 1.0)[-1] == pytest.approx(v, abs=1e-12)


def test_filter_reduces_the_noise_of_the_velocity_estimate_by_the_expected_factor():
    """1 cm of white noise on the pose reads as √2·σ/dt = 1.41 m/s of velocity unfiltered;
    τ = 0.1 s scales it by α/√(2 − α) = 0.069 (the difference of two noisy poses is not white:
    the white-noise factor √(α/(2 − α)) = 0.22 would be wrong). Within 8 % on 40 000 samples."""
    rng = np.random.default_rng(20)
    poses = _line_poses(40001, 0.4, rng, sigma=0.01)
    raw = _estimates(poses, 1.0)
    alpha = float(law.lowpass_alpha(0.1, DT))
    filtered = _estimates(poses, alpha)[200:]  # past the start-up transient (20 τ)
    assert np.std(raw) == pytest.approx(np.sqrt(2) * 0.01 / DT, rel=0.03)
    ratio = np.std(filtered) / np.std(raw)
    assert ratio == pytest.approx(float(law.filtered_noise_ratio(alpha)), rel=0.08)
    assert ratio < 0.5 * np.sqrt(alpha / (2 - alpha))
    assert np.mean(filtered) == pytest.approx(0.4, abs=0.01)


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping_eq9"])
def test_engines_agree_with_the_filter_on(brief, controller):
    """With a filter (τ = 0.05 s) and Δ = 0.1 (so the velocity error is not zero) the direct
    loop, the python-control interconnection and the batch engine give the same run to 1e-9:
    the filter lives in the one control step (the law and its update)."""
    sc = with_overrides(brief, {f"{controller}.velocity_filter": 0.05})
    direct = simulate(sc, controller, engine="direct").timeseries
    inter = simulate(sc, controller, engine="interconnect").timeseries
    batch = run_batch(sc, controller, n_runs=1, record=COLUMNS)
    for name in COLUMNS:
        np.testing.assert_allclose(inter[name], direct[name], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(batch.signals[name][:, 0], direct[name], atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Own saturation


def test_own_excess_is_zero_inside_and_grows_linearly_outside():
    """own_excess = k·max(0, |a1 x1 + a2 x2| − 1): 0 along one input inside the whole universe
    (|a| = 0.717 < 1) and for small errors; beyond the point where the small-signal extension
    reaches the bound it grows linearly with slope k·|a1| per unit of x1."""
    flc = FLC(TABLE_I, sigma=0.15)
    slopes = flc.slopes()
    a = abs(slopes[0])
    k = 2.0
    x1 = np.linspace(-1.0, 1.0, 101)
    assert np.all(law.own_excess(x1, 0.0, slopes, k) == 0.0)
    assert np.all(law.own_excess(0.3 * x1, 0.3 * x1[::-1], slopes, k) == 0.0)
    edge = 1.0 / a
    outside = edge + np.array([0.5, 1.0, 2.0, 4.0])
    got = law.own_excess(outside, 0.0, slopes, k)
    np.testing.assert_allclose(got, k * a * (outside - edge), rtol=1e-12)
    np.testing.assert_allclose(np.diff(got) / np.diff(outside), k * a, rtol=1e-12)
    assert np.all(law.own_excess(-outside, 0.0, slopes, k) == got)  # odd FLC: even excess
    # The FLC's own output stays within its bound however far the input goes.
    assert np.all(np.abs(k * flc.evaluate(outside, 0.0)) <= k)


def test_the_law_reports_its_own_excess_in_command_units(paper):
    """The paper's controller at e_x = 3·s_ex (beyond FLC 1's universe) reports
    own_excess_v = k_v·(3·|a1| − 1) [m/s] while |v_fb| <= k_v; e_y, e_θ inside give
    own_excess_w = 0; both are diagnostics, recorded by the batch engine only when named."""
    sc = with_overrides(paper, {"simulation.duration": 0.02, "fuzzy.kv": 0.8})
    s_ex = sc.fuzzy.input_scale[0]
    a1 = abs(FLC(TABLE_I, sigma=sc.fuzzy.sigma).slopes()[0])
    assert set(OWN_EXCESS_SIGNALS) <= set(law.CONTROLLER.diagnostics)
    setup = law.setup(sc.fuzzy, Context(DT, None, 1.0))
    e = np.array([3.0 * s_ex, 0.01, 0.02])
    ov, ow = law.own_excesses(e, 0.0, setup, 0.8, 3.0, np.asarray(sc.fuzzy.input_scale))
    assert float(ov) == pytest.approx(0.8 * (3.0 * a1 - 1.0), rel=1e-12)
    assert float(ow) == 0.0
    batch = run_batch(sc, "fuzzy", n_runs=1, record=("own_excess_v", "own_excess_w", "v_fb"))
    assert set(batch.signals) == {"own_excess_v", "own_excess_w", "v_fb"}
    assert np.all(batch.signals["own_excess_v"] >= 0)
    assert "own_excess_v" not in run_batch(sc, "fuzzy", n_runs=1, record="all").signals
    with pytest.raises(ValueError, match="unknown signal"):
        run_batch(sc, "backstepping", n_runs=1, record=("own_excess_v",))


def test_own_excess_recorded_along_a_run_matches_the_formula(brief):
    """Along a run from the paper's start (0.71 m off) with s_ex = 0.1 m (beyond FLC 1's
    universe at first) the recorded own_excess_v is
    k_v·max(0, |a1·e_x/s_ex + a2·∫e_x/s_iex| − 1) of the logged errors (∫e_x rebuilt with the
    controller's update): positive at the start, 0 once the error is small."""
    sc = with_overrides(brief, {"fuzzy.input_scale": [0.1, 1.0, 0.5, 1.0]})
    names = ("own_excess_v", "e_x")
    batch = run_batch(sc, "fuzzy", n_runs=1, record=names)
    got, e_x = batch.signals["own_excess_v"][:, 0], batch.signals["e_x"][:, 0]
    cfg = sc.fuzzy
    slopes = FLC(TABLE_I, sigma=cfg.sigma).slopes()
    limit = cfg.integral_limit * cfg.input_scale[1]
    integral, want = 0.0, []
    for ex in e_x:
        want.append(law.own_excess(ex / cfg.input_scale[0], integral / cfg.input_scale[1],
                                   slopes, cfg.kv))  # fmt: skip
        integral = law.integral_update(integral, ex, DT, limit)
    np.testing.assert_allclose(got, np.array(want, dtype=float), rtol=1e-9, atol=1e-12)
    assert got[0] > 0.5 * cfg.kv and np.any(got == 0.0)


# ---------------------------------------------------------------------------------------------
# The ablations


def test_fuzzy_no_ff_is_fuzzy_with_gamma_zero(brief):
    """The ablation without eq. (9)'s correction is the proposed controller with γ1 = γ2 = 0,
    bit for bit, in the direct loop and the interconnection (Δ, disturbance and 1 cm pose
    noise on: the velocity error the correction would use is far from zero)."""
    noisy = with_overrides(
        brief, {"sensor": {"kind": "noise", "position_rms": 0.01, "heading_rms": 0.01}}
    )
    for engine in ("direct", "interconnect"):
        a = simulate(with_overrides(noisy, {"fuzzy.gamma": [0.0, 0.0]}), "fuzzy", engine=engine)
        b = simulate(noisy, "fuzzy_no_ff", engine=engine)
        cols = COLUMNS + ["v_ff", "w_ff", "v_fb", "w_fb"]
        assert a.timeseries[cols].equals(b.timeseries[cols]), engine
    full = simulate(noisy, "fuzzy", engine="direct").timeseries
    assert not np.allclose(full["v"], b.timeseries["v"], atol=1e-3)


def test_fuzzy_no_ff_has_no_gamma_to_tune():
    """γ is fixed at 0: no key, no tunable; the other tunables are the proposed controller's."""
    from wmrctl.registry import get_controller

    spec = get_controller("fuzzy_no_ff")
    assert "gamma" not in spec.batch_keys[0] and all(t.key != "gamma" for t in spec.tunables)
    assert {t.name for t in spec.tunables} == {
        t.name for t in law.CONTROLLER.tunables if t.key != "gamma"
    }


@pytest.mark.usefixtures("numpy_loop")
def test_backstepping_eq9_with_gamma_zero_is_backstepping(brief):
    """With γ = 0 eq. (9)'s feed-forward is Kanayama's (v_r cos e_θ, w_r): the same run bit
    for bit."""
    sc = with_overrides(brief, {"backstepping_eq9.gamma": [0.0, 0.0]})
    a = simulate(sc, "backstepping", engine="direct").timeseries
    b = simulate(sc, "backstepping_eq9", engine="direct").timeseries
    assert a[COLUMNS].equals(b[COLUMNS])


def test_backstepping_eq9_with_an_exact_eq9_approaches_backstepping(brief):
    """On a plant that realises the held command exactly (Δ = 0, no disturbance, no noise) the
    measured velocity error is zero up to rounding, so with γ = (1, 1) the ablation is
    Kanayama's law: positions within 1e-9 m at dt = 0.01 s and at dt = 0.002 s. With Δ = 0.1
    eq. (9) acts: the runs differ by more than 1 mm."""
    for dt in (0.01, 0.002):
        sc = nominal(with_overrides(brief, {"simulation.dt": dt}))
        sc = with_overrides(sc, {"backstepping_eq9.gamma": [1.0, 1.0]})
        a = simulate(sc, "backstepping", engine="direct").timeseries
        b = simulate(sc, "backstepping_eq9", engine="direct").timeseries
        np.testing.assert_allclose(b[["x", "y"]], a[["x", "y"]], rtol=0, atol=1e-9)
        assert np.max(np.abs(b["v_ff"] - a["v_ref"] * np.cos(a["e_theta"]))) < 1e-9
    sc = with_overrides(brief, {"backstepping_eq9.gamma": [1.0, 1.0]})
    a = simulate(sc, "backstepping", engine="direct").timeseries
    b = simulate(sc, "backstepping_eq9", engine="direct").timeseries
    assert np.max(np.hypot(a["x"] - b["x"], a["y"] - b["y"])) > 1e-3


def test_backstepping_eq9_cancels_the_model_error_as_eq9_promises(paper):
    """With a wheel-radius error Δ = 0.2 and no disturbance, eq. (9) at γ = 1 makes the robot
    realise the reference speed in steady state (u = v_r/(1 + Δ)), so the steady-state
    position error of the ablation is below Kanayama's on a 20 s lemniscate."""
    sc = with_overrides(
        paper,
        {"simulation.duration": 20.0, "plant.uncertainty": 0.2, "disturbance": {"kind": "none"}},
    )
    sc = with_overrides(sc, {"backstepping_eq9.gamma": [1.0, 1.0]})
    a = simulate(sc, "backstepping", engine="direct").metrics
    b = simulate(sc, "backstepping_eq9", engine="direct").metrics
    err = lambda m: np.hypot(m["rmse_ss_err_x"], m["rmse_ss_err_y"])  # noqa: E731
    assert err(b) < 0.5 * err(a)


def test_diagnostics_are_declared_apart_from_signals():
    """A diagnostic may not repeat a signal or a common signal's name (a plug-in error at
    construction), and the law must return it (checked like a signal, one line naming it)."""
    from dataclasses import dataclass

    from wmrctl.controllers import Command, Controller
    from wmrctl.registry import PluginError
    from wmrctl.scenario.schema import Section, key

    @dataclass(frozen=True)
    class Cfg(Section):
        """A gain."""

        k: float = key(1.0, "1/s", "a gain")

    def make(**kw):
        return Controller(name="diag_doc", config=Cfg, law=lambda s: Command(0.0, 0.0), **kw)

    with pytest.raises(PluginError, match="repeat"):
        make(signals=("a",), diagnostics=("a",))
    with pytest.raises(PluginError, match="common signals"):
        make(diagnostics=("v_cmd",))
    spec = make(diagnostics=("own_excess_v",))
    assert spec.diagnostics == ("own_excess_v",) and spec.signals == ()
    from wmrctl.controllers.guarded import check_law_output

    problem = check_law_output(spec, Command(0.0, 0.0, {}), ())
    assert "missing ['own_excess_v']" in problem and "diagnostics" in problem
