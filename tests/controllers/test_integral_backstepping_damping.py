"""Kanayama + PI (``integral_backstepping``) with ``integral_gains = "damping"``: k_ix derived
from the along-track damping ζ_x, the linearised loop's damping equals ζ_x, ζ_x has a stated
minimum, the engines agree, and the default (direct) mode is unchanged."""

import numpy as np
import pytest

import wmrctl
from wmrctl import with_overrides
from wmrctl.analysis.tuning import parameters
from wmrctl.controllers import get_controller
from wmrctl.controllers.integral_backstepping import ZETA_MIN, IbsSetup, integral_gain
from wmrctl.engines.batch import run_batch
from wmrctl.scenario import ScenarioError

NAME = "integral_backstepping"
SPEC = get_controller(NAME)
DT = 0.01
GAINS = {"kx": 1.2, "ky": 8.0, "ktheta": 2.5, "kix": 0.3, "kiy": 4.0, "v_int_max": 0.2,
         "kappa_int_max": 0.8, "zeta_x": 0.7}  # fmt: skip
DAMPING = {"integral_backstepping.integral_gains": "damping"}


def continuous_loop(lin, v_r, w_r):
    """Eq. (5) linearised about zero error, closed with the controller's linearisation."""
    A = np.array([[0.0, w_r, 0.0], [-w_r, 0.0, v_r], [0.0, 0.0, 0.0]])
    B = np.array([[-1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
    return np.block([[A + B @ lin.D, B @ lin.H], [lin.G_c, lin.F_c]])


@pytest.mark.parametrize("zeta", [ZETA_MIN, 0.7, 0.9])
@pytest.mark.parametrize("kx", [0.6533, 1.2, 4.0])
def test_the_linearised_along_track_pair_has_damping_zeta_x(kx, zeta):
    """On a line the linearised closed loop (three errors, two integrators) has the pair
    s² + k_x s + k_ix of the module docstring: with k_ix = (k_x / (2 ζ_x))² one eigenvalue pair
    has damping −Re λ / |λ| = ζ_x and natural frequency |λ| = k_x / (2 ζ_x), to 1e-9."""
    g = {**GAINS, "kx": kx, "zeta_x": zeta}
    lin = SPEC.analysis.linearization(g, IbsSetup(DT, "damping"), 0.4, 0.0)
    lam = np.linalg.eigvals(continuous_loop(lin, 0.4, 0.0))
    wn = kx / (2.0 * zeta)
    pair = lam[np.isclose(np.abs(lam), wn, rtol=1e-9) & (lam.imag > 0)]
    assert pair.size == 1
    assert -pair[0].real / abs(pair[0]) == pytest.approx(zeta, abs=1e-9)
    assert lin.G_c[0, 0] == pytest.approx(wn**2, rel=1e-15) != g["kix"]


def test_v1_tuned_gains_ring_and_the_damping_mode_bounds_them():
    """v1's tuned gains (k_x = 0.6533 1/s, k_ix = 17.16 1/s²) give the along-track pair
    ζ_x = k_x / (2 √k_ix) ≈ 0.079 in the direct mode; in the damping mode at the minimum ζ_x = 0.5
    the derived k_ix is (0.6533 / 1)² = 0.427 1/s², and no ζ_x below 0.5 is accepted."""
    g = {**GAINS, "kx": 0.6533, "kix": 17.16}
    lin = SPEC.analysis.linearization(g, DT, 0.4, 0.0)
    lam = np.linalg.eigvals(continuous_loop(lin, 0.4, 0.0))
    ring = lam[np.isclose(np.abs(lam), np.sqrt(17.16), rtol=1e-9) & (lam.imag > 0)][0]
    assert -ring.real / abs(ring) == pytest.approx(0.6533 / (2 * np.sqrt(17.16)), abs=1e-12)
    assert -ring.real / abs(ring) < 0.08
    assert integral_gain({**g, "zeta_x": ZETA_MIN}, "damping") == pytest.approx(0.6533**2)
    assert integral_gain(g, "direct") == 17.16


def test_zeta_x_below_the_minimum_and_an_unknown_mode_are_refused(paper):
    """zeta_x < 0.5 and integral_gains = "pid" are one-line scenario errors naming the key."""
    with pytest.raises(ScenarioError, match=r"\[integral_backstepping\] zeta_x: must be >= 0.5"):
        with_overrides(paper, {"integral_backstepping.zeta_x": 0.3})
    with pytest.raises(ScenarioError, match=r"integral_gains: must be one of: direct, damping"):
        with_overrides(paper, {"integral_backstepping.integral_gains": "pid"})


def test_the_damping_mode_runs_as_direct_with_the_derived_kix(paper):
    """A run in the damping mode (ζ_x = 0.6, k_x = 1) equals the direct mode with
    k_ix = (1 / 1.2)², every signal (the kix key is not used in the damping mode: another
    value changes nothing)."""
    sc = with_overrides(paper, {"simulation.duration": 3.0, **DAMPING,
                                "integral_backstepping.zeta_x": 0.6})  # fmt: skip
    damped = wmrctl.simulate(sc, NAME, engine="direct").timeseries
    other = wmrctl.simulate(with_overrides(sc, {"integral_backstepping.kix": 9.0}), NAME,
                            engine="direct").timeseries  # fmt: skip
    direct = with_overrides(paper, {"simulation.duration": 3.0,
                                    "integral_backstepping.kix": (1.0 / 1.2) ** 2})  # fmt: skip
    same = wmrctl.simulate(direct, NAME, engine="direct").timeseries
    cols = ["x", "y", "theta", "v", "w", *SPEC.signals]
    np.testing.assert_array_equal(damped[cols].to_numpy(), other[cols].to_numpy())
    np.testing.assert_allclose(damped[cols].to_numpy(), same[cols].to_numpy(), rtol=0, atol=1e-12)


def test_every_engine_gives_the_same_run_in_the_damping_mode(paper):
    """interconnect ≡ direct ≡ a batch run (of two ζ_x) ≡ the step API, to 1e-9."""
    sc = with_overrides(paper, {"simulation.duration": 2.0, **DAMPING})
    ref = wmrctl.simulate(sc, NAME, engine="interconnect").timeseries
    direct = wmrctl.simulate(sc, NAME, engine="direct").timeseries
    batch = run_batch(sc, NAME, {"integral_backstepping.zeta_x": [1.0, 0.5]}, record="all")
    for name in ("x", "y", "theta", "v", "w", *SPEC.signals):
        np.testing.assert_allclose(direct[name], ref[name], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(batch.signals[name][:, 0], ref[name], atol=1e-9, err_msg=name)
    assert np.abs(batch.signals["v_int"][:, 1] - batch.signals["v_int"][:, 0]).max() > 1e-6
    ctrl = wmrctl.stepped_controller(sc, NAME)
    for t, x, y, theta, v, w in ref[["time", "x", "y", "theta", "v", "w"]].itertuples(index=False):
        np.testing.assert_allclose(ctrl.step(t, (x, y, theta)), (v, w), rtol=0, atol=1e-9)


def test_the_default_mode_and_search_space_are_unchanged():
    """The default is the direct mode with v1's five tunables; zeta_x is searched only when
    named."""
    assert SPEC.config().integral_gains == "direct"
    assert [p.name for p in parameters(NAME)] == ["kx", "ky", "ktheta", "kix", "kiy"]
    zeta = {t.name: t for t in SPEC.tunables}["zeta_x"]
    assert zeta.lower == ZETA_MIN and not zeta.by_default
