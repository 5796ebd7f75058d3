"""Tracking metrics."""

import numpy as np
import pytest

from wmrctl.core.metrics import COLUMNS, settling_time, tracking_metrics


def _signals(s, t):
    return {k: s for k in ("e_x", "e_y", "e_theta", "err_x", "err_y")} | {"v": s, "w": s}


def test_metrics_of_a_known_signal():
    """For s(t) = 1 on [0, 2]: IAE = ISE = 2, ITAE = 2, RMS = max = 1, never settles in 0.05."""
    t = np.linspace(0.0, 2.0, 2001)
    m = tracking_metrics(_signals(np.ones_like(t), t), t, band=0.05)
    assert set(m) == set(COLUMNS)
    assert m["iae_e_x"] == pytest.approx(2.0)
    assert m["ise_e_x"] == pytest.approx(2.0)
    assert m["itae_e_x"] == pytest.approx(2.0)
    assert m["rmse_e_x"] == pytest.approx(1.0)
    assert m["maxabs_e_x"] == 1.0
    assert m["settle_e_x"] == np.inf
    assert m["effort_v"] == pytest.approx(2.0)


def test_settling_time_of_an_exponential():
    """|e^{-t}| stays within 0.05 from t = ln 20 ≈ 3.0 s on (to one sample)."""
    t = np.arange(0.0, 10.0, 0.001)
    assert settling_time(np.exp(-t), t, 0.05) == pytest.approx(np.log(20.0), abs=1.5e-3)
    assert settling_time(np.zeros_like(t), t, 0.05) == 0.0


def test_metrics_scale_with_the_error_and_broadcast_over_runs():
    """Scaling the error by c scales IAE/ITAE/RMS by c and ISE by c²; runs on the last axis."""
    t = np.linspace(0.0, 5.0, 501)
    s = np.sin(t) * np.exp(-0.3 * t)
    both = np.stack([s, 3 * s], axis=-1)
    m = tracking_metrics(_signals(both, t), t)
    assert m["iae_e_y"][1] == pytest.approx(3 * m["iae_e_y"][0])
    assert m["ise_e_y"][1] == pytest.approx(9 * m["ise_e_y"][0])
    assert m["rmse_ss_e_y"][1] == pytest.approx(3 * m["rmse_ss_e_y"][0])


def test_the_heading_settles_in_its_own_band_in_radians():
    """settle_e_theta uses [metrics] band_theta [rad], the position errors band [m].

    A signal that decays through 0.05 but not through 0.01 settles for a band of 0.05 and never
    for 0.01: set the position band to 0.01 and the heading band to 0.05 and each error signal
    must follow its own band.
    """
    t = np.linspace(0.0, 10.0, 1001)
    decay = 0.2 * np.exp(-t) + 0.02
    m = tracking_metrics(_signals(decay, t), t, band=0.01, band_theta=0.05)
    assert np.isinf(m["settle_e_x"]) and np.isinf(m["settle_err_y"])
    assert m["settle_e_theta"] == pytest.approx(np.log(0.2 / 0.03), abs=0.011)
