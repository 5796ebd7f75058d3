"""The paired, seeded bootstrap of the bench's scores.

Within a family every controller ran the same Monte Carlo cases, so a resample draws case
indices once and applies them to every controller (a *paired* bootstrap): the spread of a
difference between two controllers then reflects how differently they handle the same cases,
not the spread of the cases themselves. Resample b of family f draws ``n_f`` indices with
replacement from the stream ``SeedSequence(seed).spawn(n_families)[f]`` (one stream per family
of the suite, in suite order, so a skipped family leaves the others' draws alone), and every
statistic is recomputed on it: family scores, ratios to the family's best, the geometric mean
over families and the pairwise ratios of the geometric means. Intervals are the 2.5 and 97.5
percentiles of the B resampled values (percentile intervals).
"""

from __future__ import annotations

import numpy as np

__all__ = ["LEVEL", "draw_indices", "interval", "ratios_to_best", "geometric_mean"]

#: Coverage of the intervals.
LEVEL = 0.95


def draw_indices(seed, family_index, n_families, n_cases, resamples) -> np.ndarray:
    """Case indices of every resample of one family, shape (resamples, n_cases)."""
    stream = np.random.SeedSequence(int(seed)).spawn(int(n_families))[int(family_index)]
    return np.random.default_rng(stream).integers(0, n_cases, size=(int(resamples), n_cases))


def ratios_to_best(scores) -> np.ndarray:
    """Each controller's score over the best (smallest) of its family, along the last axis.

    A best score of 0 (a perfect run) gives 1 for the controllers that also score 0, inf for
    the others.
    """
    scores = np.asarray(scores, dtype=float)
    best = np.min(scores, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = scores / best
    return np.where(best > 0, r, np.where(scores == 0, 1.0, np.inf))


def geometric_mean(ratios, axis) -> np.ndarray:
    """Geometric mean along ``axis`` (inf if any ratio is inf)."""
    with np.errstate(divide="ignore"):
        return np.exp(np.mean(np.log(np.asarray(ratios, dtype=float)), axis=axis))


def interval(samples, axis=0) -> tuple[np.ndarray, np.ndarray]:
    """The :data:`LEVEL` percentile interval of ``samples`` along ``axis``."""
    tail = 100.0 * (1.0 - LEVEL) / 2.0
    lo, hi = np.percentile(np.asarray(samples, dtype=float), [tail, 100.0 - tail], axis=axis)
    return lo, hi
