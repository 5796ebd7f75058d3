"""The same tuning under several optimiser seeds, and how far their results lie apart.

One tuning is one draw of a random search: at budget 400 the fuzzy controller's gains under
optimiser seed 1 differ from seed 0's by a factor of 3 in γ_w (issue 20), and a comparison that
uses one draw only counts that luck as a property of the controller. :func:`tune_seeds` runs
:func:`wmrctl.analysis.tuning.tune` once per optimiser seed on the SAME training set (the
training seed does not change with the optimiser seed) and :func:`seed_spread` summarises the
best training objectives, for a report to state beside the score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .tuning import tune

__all__ = ["SeedSpread", "seed_spread", "tune_seeds"]


def tune_seeds(scenario, controller, budget, seeds, *, lockstep=False, **options):
    """Tune ``controller`` once per optimiser seed, on one training set.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str
    budget : int
    seeds : sequence of int
        Optimiser seeds (at least one, no repeats).
    lockstep : bool, optional
        Simulate every seed's generation in one batch
        (:func:`wmrctl.analysis.tuning_lockstep.tune_lockstep`: 3-4x faster at the bench's
        sizes; the same searches to round-off, not byte for byte). Not with ``progress``.
    **options
        Every keyword of :func:`wmrctl.analysis.tuning.tune` (``population``,
        ``convergence``, ``tunables``, ``bounds``, ``training_runs``, ``training_seed``,
        ``objective``, ``execution``, ``progress``), the same for every seed.

    Returns
    -------
    tuple of wmrctl.analysis.tuning.TuningResult
        In the order of ``seeds``.

    Raises
    ------
    ValueError
        For no seeds, a repeated or negative seed, or a bad option of ``tune``.
    """
    seeds = _seeds(seeds)
    if lockstep:
        from .tuning_lockstep import tune_lockstep

        return tune_lockstep(scenario, controller, budget, seeds, **options)
    return tuple(tune(scenario, controller, budget, s, **options) for s in seeds)


def _seeds(seeds):
    try:
        seeds = list(seeds)
    except TypeError:
        raise ValueError(f"seeds: must be a sequence of integers >= 0, got {seeds!r}") from None
    bad = [s for s in seeds if isinstance(s, bool) or not isinstance(s, (int, np.integer))]
    if not seeds or bad or any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: must be at least one distinct integer >= 0, got {seeds!r}")
    return [int(s) for s in seeds]


@dataclass(frozen=True)
class SeedSpread:
    """The best training objective of each optimiser seed of one controller, summarised.

    Attributes
    ----------
    controller : str
    seeds : tuple of int
    best : tuple of float
        Best training objective J per seed (in the order of ``seeds``).
    converged : tuple of bool
        Whether each seed's search converged before its budget cap.
    min, median, max : float
        Of ``best``.
    relative_spread : float
        ``(max − min) / |median|``: how much of the objective the optimiser's luck moves (0
        for one seed).
    """

    controller: str
    seeds: tuple
    best: tuple
    converged: tuple
    min: float
    median: float
    max: float
    relative_spread: float

    def text(self) -> str:
        """One line for a report."""
        n = len(self.seeds)
        ok = sum(self.converged)
        return (
            f"{self.controller}: best J over {n} optimiser seed{'s' if n != 1 else ''} "
            f"min {self.min:.6g}, median {self.median:.6g}, max {self.max:.6g} "
            f"(spread {100 * self.relative_spread:.3g} % of the median); "
            f"{ok} of {n} converged before the cap"
        )


def seed_spread(results) -> SeedSpread:
    """Summarise the tunings of one controller under several optimiser seeds.

    Parameters
    ----------
    results : sequence of wmrctl.analysis.tuning.TuningResult
        E.g. :func:`tune_seeds`'s; one controller, one training set.

    Returns
    -------
    SeedSpread

    Raises
    ------
    ValueError
        For no results, or results of different controllers or training sets.
    """
    results = list(results)
    if not results:
        raise ValueError("seed_spread: no tuning results")
    controllers = {r.controller for r in results}
    if len(controllers) != 1:
        raise ValueError(f"seed_spread: results of several controllers {sorted(controllers)}")
    first = results[0].settings
    for r in results[1:]:
        if (r.settings["training_runs"], r.settings["training_seed"]) != (
            first["training_runs"], first["training_seed"],
        ):  # fmt: skip
            raise ValueError("seed_spread: results of different training sets")
    best = np.array([r.best_objective for r in results])
    median = float(np.median(best))
    low, high = float(best.min()), float(best.max())
    rel = (high - low) / abs(median) if median != 0 else (0.0 if high == low else np.inf)
    return SeedSpread(
        results[0].controller,
        tuple(int(r.settings["seed"]) for r in results),
        tuple(float(b) for b in best),
        tuple(bool(r.converged) for r in results),
        low,
        median,
        high,
        float(rel),
    )
