"""Tracking metrics of a simulated run (the columns of ``metrics.csv``).

For each error signal s in ``e_x, e_y, e_theta`` (robot frame, eq. 4) and ``err_x, err_y``
(world frame, ``x_ref − x`` and ``y_ref − y``, as plotted in the paper's Fig. 7):

* ``iae_s = ∫|s| dt``, ``ise_s = ∫s² dt``, ``itae_s = ∫t·|s| dt`` (trapezoidal rule),
* ``rmse_s``: RMS over all samples; ``maxabs_s``: max |s|,
* ``rmse_ss_s``: RMS over the final ``steady_fraction`` of the run (steady state),
* ``settle_s``: the first time after which |s| stays within its band until the end; 0 if it
  always does, ``inf`` if it never settles. The band is ``band`` [m] for the position errors
  ``e_x, e_y, err_x, err_y`` and ``band_theta`` [rad] for the heading error ``e_theta`` (a
  length and an angle are not comparable: ``[metrics] band`` and ``[metrics] band_theta``);

and the control effort ``effort_v = ∫v² dt`` [m²/s], ``effort_w = ∫w² dt`` [rad²/s].
Functions broadcast: signals may be arrays of shape (K,) or (K, R) for R runs.
"""

from __future__ import annotations

import numpy as np

ERROR_SIGNALS = ("e_x", "e_y", "e_theta", "err_x", "err_y")
PER_SIGNAL = ("iae", "ise", "itae", "rmse", "maxabs", "rmse_ss", "settle")
COLUMNS = tuple(f"{m}_{s}" for s in ERROR_SIGNALS for m in PER_SIGNAL) + ("effort_v", "effort_w")


# NumPy 2.0 renamed trapz (same code) to trapezoid; the lowest supported NumPy has only trapz.
_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # noqa: NPY201


def trapezoid(y, t):
    """∫ y dt over the samples along the first axis (trapezoidal rule)."""
    return _trapezoid(y, t, axis=0)


def settling_time(s, t, band):
    """First time after which ``|s| <= band`` holds to the end (0: always; inf: never)."""
    s = np.asarray(s, dtype=float)
    outside = np.abs(s) > band
    # Index of the last sample outside the band, -1 where none is.
    k = np.arange(s.shape[0]).reshape((-1,) + (1,) * (s.ndim - 1))
    last = np.max(np.where(outside, k, -1), axis=0)
    settle = np.where(last < 0, t[0], t[np.minimum(last + 1, t.size - 1)])
    return np.where(last >= t.size - 1, np.inf, settle - t[0])


def tracking_metrics(signals: dict, t, band=0.05, steady_fraction=0.2, band_theta=0.05) -> dict:
    """All metrics of :data:`COLUMNS` from a dict of signals sampled at ``t``.

    Parameters
    ----------
    signals : dict
        Must hold ``e_x, e_y, e_theta, err_x, err_y, v, w`` as arrays (K,) or (K, R).
    t : numpy.ndarray, shape (K,)
        Sample times [s].
    band : float
        Settling band of the position errors [m].
    steady_fraction : float
        Final fraction of the run used for ``rmse_ss``.
    band_theta : float
        Settling band of the heading error e_theta [rad].
    """
    t = np.asarray(t, dtype=float)
    tt = t.reshape((-1,) + (1,) * (np.ndim(signals["e_x"]) - 1))
    steady = t >= t[-1] - steady_fraction * (t[-1] - t[0])
    out = {}
    for name in ERROR_SIGNALS:
        s = np.asarray(signals[name], dtype=float)
        a = np.abs(s)
        out[f"iae_{name}"] = trapezoid(a, t)
        out[f"ise_{name}"] = trapezoid(s * s, t)
        out[f"itae_{name}"] = trapezoid(tt * a, t)
        out[f"rmse_{name}"] = np.sqrt(np.mean(s * s, axis=0))
        out[f"maxabs_{name}"] = np.max(a, axis=0)
        out[f"rmse_ss_{name}"] = np.sqrt(np.mean(s[steady] ** 2, axis=0))
        out[f"settle_{name}"] = settling_time(s, t, band_theta if name == "e_theta" else band)
    out["effort_v"] = trapezoid(np.asarray(signals["v"], float) ** 2, t)
    out["effort_w"] = trapezoid(np.asarray(signals["w"], float) ** 2, t)
    return {k: out[k] for k in COLUMNS}
