"""When a tuning has converged: the stop rule, the per-generation record and the bound flags.

:func:`wmrctl.analysis.tuning.tune` runs differential evolution for a budget of candidates. A
budget alone does not say whether the search has finished: at budget 400 the fuzzy
controller's population median was still 2.5 times its best (issue 20). This module holds what
:func:`~wmrctl.analysis.tuning.tune` needs to tell a converged search from one cut short:

* :class:`Convergence`: the stop rule. After each generation g (generation 0 is the initial
  population) the search stops when, over the last ``window`` generations, the best objective
  improved by less than ``rel_improvement`` (relative) AND the population has gathered: its
  energy spread ``(median − best) / |best|`` is below ``spread``. Both are needed: a best that
  stalls while the population is still spread out is a search that has not finished (the
  next lucky trial may still improve it), and a gathered population whose best still moves is
  a search still descending. The budget stays a cap: a search that meets neither before it is
  spent ends with ``stop_reason = "budget"``.
* :class:`GenerationLog`: one row per generation (``generation``, ``evaluations`` so far,
  ``best``, ``median``, ``spread``, ``improvement`` over the window, and ``param_spread``, the
  largest extent (max − min) of the population along a tuned parameter as a fraction of its
  search range, in the search scale: information only, not part of the rule, since a flat
  valley of the objective leaves the parameters spread at an equal cost).
* :func:`auto_population`: ``population = "auto"``: ``max(10·D, 20)`` for D tuned parameters
  (DE's usual 10·D, and never fewer than the fixed default of 20).
* :func:`bound_flags`: the parameters that end within :data:`BOUND_FRACTION` (2 %) of the
  search range (in the search scale: log10 for a log parameter) of a bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

__all__ = [
    "AUTO_MIN_POPULATION",
    "AUTO_PER_DIMENSION",
    "BOUND_FRACTION",
    "GENERATION_COLUMNS",
    "Convergence",
    "GenerationLog",
    "auto_population",
    "bound_flags",
]

#: ``population = "auto"``: members per tuned parameter (DE's common rule of thumb).
AUTO_PER_DIMENSION = 10
#: ``population = "auto"``: never fewer members than this (the fixed default population).
AUTO_MIN_POPULATION = 20
#: A tuned value within this fraction of its search range of a bound is flagged.
BOUND_FRACTION = 0.02
#: Columns of :attr:`GenerationLog.table`.
GENERATION_COLUMNS = (
    "generation", "evaluations", "best", "median", "spread", "improvement", "param_spread",
    "converged",
)  # fmt: skip


def auto_population(dim) -> int:
    """The population of ``population = "auto"``: ``max(10·D, 20)`` for ``dim`` = D parameters.

    Parameters
    ----------
    dim : int
        Number of tuned parameters.

    Returns
    -------
    int
    """
    return max(AUTO_PER_DIMENSION * int(dim), AUTO_MIN_POPULATION)


@dataclass(frozen=True)
class Convergence:
    """The stop rule of a tuning (module docstring): stall of the best AND a gathered population.

    Attributes
    ----------
    window : int
        Generations over which the best's improvement is measured (>= 1). Default 5: long
        enough that one generation without a successful trial (common in DE) does not count
        as a stall.
    rel_improvement : float
        The best must have improved by less than this fraction of itself over the last
        ``window`` generations, ``(best[g − window] − best[g]) / |best[g]|`` (> 0). Default
        1e-3: 0.1 % of the objective, below the differences the bench can resolve.
    spread : float
        The population's energy spread ``(median − best) / |best|`` must be below this (> 0).
        Default 0.05: half the population within 5 % of the best.
    """

    window: int = 5
    rel_improvement: float = 1e-3
    spread: float = 0.05

    def __post_init__(self):
        if isinstance(self.window, bool) or int(self.window) != self.window or self.window < 1:
            raise ValueError(f"Convergence.window: must be an integer >= 1, got {self.window!r}")
        for name in ("rel_improvement", "spread"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0
            ):
                raise ValueError(f"Convergence.{name}: must be a finite number > 0, got {value!r}")

    def text(self) -> str:
        """The rule in one line."""
        return (
            f"stop when the best improves by < {self.rel_improvement:g} (relative) over "
            f"{self.window} generations and (median - best)/|best| < {self.spread:g}"
        )


def _relative(a, b):
    """``(a − b) / |b|``, with 0/0 read as 0 (a population all at an objective of 0)."""
    if a == b:
        return 0.0
    return (a - b) / abs(b) if b != 0 else math.inf


class GenerationLog:
    """The per-generation record of a tuning and the stop decision of :class:`Convergence`.

    Parameters
    ----------
    lower, upper : array_like, shape (D,)
        The search bounds, in the search scale (for ``param_spread``).
    convergence : Convergence or None
        The stop rule; None: record only, never stop (``improvement`` then uses the window of
        ``Convergence()``).
    """

    def __init__(self, lower, upper, convergence=None):
        self._lo = np.asarray(lower, dtype=float)
        self._range = np.asarray(upper, dtype=float) - self._lo
        self.convergence = convergence
        self._rule = Convergence() if convergence is None else convergence
        self.rows: list[dict] = []

    def add(self, evaluations, energies, population) -> bool:
        """Record one generation; return whether the search has converged.

        Parameters
        ----------
        evaluations : int
            Candidates evaluated so far.
        energies : array_like, shape (N,)
            The population's objectives after the generation's selection.
        population : array_like, shape (N, D)
            The population, in the search scale.

        Returns
        -------
        bool
            True when :class:`Convergence` holds (never without a rule).
        """
        energies = np.asarray(energies, dtype=float)
        population = np.asarray(population, dtype=float).reshape(len(energies), -1)
        best = float(np.min(energies))
        median = float(np.median(energies))
        spread = _relative(median, best)
        g = len(self.rows)
        w = self._rule.window
        improvement = _relative(self.rows[g - w]["best"], best) if g >= w else math.nan
        extent = np.ptp(population, axis=0) / np.where(self._range > 0, self._range, 1.0)
        done = (
            self.convergence is not None
            and g >= w
            and improvement < self._rule.rel_improvement
            and spread < self._rule.spread
        )
        self.rows.append(
            {
                "generation": g,
                "evaluations": int(evaluations),
                "best": best,
                "median": median,
                "spread": spread,
                "improvement": improvement,
                "param_spread": float(np.max(extent)) if extent.size else 0.0,
                "converged": bool(done),
            }
        )
        return bool(done)

    @property
    def table(self) -> pd.DataFrame:
        """One row per generation, :data:`GENERATION_COLUMNS`."""
        return pd.DataFrame(self.rows, columns=list(GENERATION_COLUMNS))


def bound_flags(parameters, values, fraction=BOUND_FRACTION) -> dict:
    """The tuned parameters within ``fraction`` of the search range of a bound.

    Parameters
    ----------
    parameters : sequence of wmrctl.analysis.tuning.Parameter
    values : array_like, shape (P,)
        Their values, in the parameters' units.
    fraction : float, optional
        Of the search range ``upper − lower`` in the search scale (log10 for a log parameter).

    Returns
    -------
    dict of str -> str
        ``{name: "lower" | "upper"}`` for the flagged ones, in the parameters' order.
    """
    out = {}
    for p, v in zip(parameters, values, strict=True):
        lo, hi = p.search_bounds
        z = float(p.to_search(v))
        tol = fraction * (hi - lo)
        if z - lo <= tol:
            out[p.name] = "lower"
        elif hi - z <= tol:
            out[p.name] = "upper"
    return out
