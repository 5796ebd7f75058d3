"""The sample time at which the sampled closed loop becomes unstable (an analysis).

The check itself, the one linearisation of the sampled loop and its spectral radius, sits below
the engines, which use it for the ``unstable`` run status: :mod:`wmrctl.systems.stability`
(its module docstring describes the method). This module searches it over dt.
"""

from __future__ import annotations

import numpy as np

from ..scenario.schema import NoDesignError
from ..systems.stability import max_rho


def stability_boundary(scenario, controller, times, lo, hi, params=None, rtol=1e-6):
    """The sample time dt* at which the one sampled-loop map's ρ, maximised over ``times``,
    crosses 1, searched in [lo, hi] (Brent's method to a relative ``rtol``).

    Each evaluation builds the nominal loop at that dt and linearises it at the fixed instants
    ``times`` (fixed, so that ρ_max is continuous in dt).

    Returns
    -------
    float
        dt* [s]; NaN if ρ_max − 1 does not change sign on [lo, hi], or if the controller has
        no design at a dt of the search (:class:`~wmrctl.scenario.schema.NoDesignError`, e.g.
        no stabilising LQR there: a finding about that dt, not a boundary of ρ).
    """
    from scipy.optimize import brentq

    def excess(dt):
        return max_rho(scenario, controller, dt, times, params) - 1.0

    try:
        f_lo, f_hi = excess(lo), excess(hi)
        if not (np.isfinite(f_lo) and f_lo < 0 < f_hi):
            return float("nan")
        return float(brentq(excess, lo, hi, xtol=1e-12, rtol=rtol))
    except NoDesignError:
        return float("nan")
