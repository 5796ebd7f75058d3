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

__all__ = [
    "LEVEL",
    "draw_indices",
    "geometric_mean",
    "hierarchical_indices",
    "hierarchical_means",
    "interval",
    "ratios_to_best",
]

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


def hierarchical_indices(seed, track_index, n_tracks, n_seeds, cases, resamples):
    """Indices of the hierarchical bootstrap of one track of a format-2 suite (bench v2).

    Every scored case of a track was run once per optimiser seed's gains, with the same
    cases for every seed and controller: seeds and cases are crossed. A resample first draws
    ``n_seeds`` tuning seeds with replacement (the tuner's luck), then, per family, ``n_f``
    case indices with replacement (the cases' spread); both draws are the same for every
    controller (paired), so a difference between two controllers carries the spread of their
    tunings and of how differently they handle the same cases.

    The streams: ``SeedSequence(seed).spawn(n_tracks)[track_index]`` spawns
    ``1 + len(cases)``: the first draws the seeds, the others each family's cases, in suite
    order (a skipped family leaves the others' draws alone).

    Parameters
    ----------
    seed : int
        Seed of the bootstrap.
    track_index, n_tracks : int
        The track's place among the suite's tracks.
    n_seeds : int
        Optimiser seeds.
    cases : sequence of int
        Cases of every held-out family of the track, in suite order.
    resamples : int

    Returns
    -------
    seeds : numpy.ndarray
        Shape (resamples, n_seeds): the seed indices of every resample.
    per_family : list of numpy.ndarray
        Shape (resamples, n_f) each: the case indices of every resample.
    """
    track = np.random.SeedSequence(int(seed)).spawn(int(n_tracks))[int(track_index)]
    streams = track.spawn(1 + len(cases))
    b = int(resamples)
    seeds = np.random.default_rng(streams[0]).integers(0, n_seeds, size=(b, int(n_seeds)))
    per_family = [
        np.random.default_rng(s).integers(0, n, size=(b, int(n)))
        for s, n in zip(streams[1:], cases, strict=True)
    ]
    return seeds, per_family


def hierarchical_means(costs, seed_idx, case_idx) -> np.ndarray:
    """Resampled family scores: the mean cost over the drawn seeds and cases.

    Parameters
    ----------
    costs : numpy.ndarray
        Shape (n_seeds, n_cases, n_controllers): each run's cost.
    seed_idx : numpy.ndarray
        (B, n_seeds) from :func:`hierarchical_indices`.
    case_idx : numpy.ndarray
        (B, n_cases).

    Returns
    -------
    numpy.ndarray
        (B, n_controllers).
    """
    costs = np.asarray(costs, dtype=float)
    b = case_idx.shape[0]
    out = np.empty((b, costs.shape[2]))
    step = 256  # resamples at a time: (n_seeds, step, n_cases, K) floats in memory
    for start in range(0, b, step):
        stop = min(b, start + step)
        per_seed = costs[:, case_idx[start:stop], :].mean(axis=2)  # (S, chunk, K)
        rows = np.arange(stop - start)[:, None]
        out[start:stop] = per_seed[seed_idx[start:stop], rows, :].mean(axis=1)
    return out
