"""Scores of a bench v2 result: per track, family and controller, with hierarchical intervals.

Per track, the score of a family and controller is the mean tuning objective J over its
cases *and* over the controller's optimiser seeds (every seed's gains ran the same cases;
a diverged run counts with its penalty). As in v1 (:mod:`wmrctl.bench.scoring`): the ratio to
the family's best controller, and the overall score, the geometric mean of the ratios over
the track's held-out families. Every score, ratio, overall score and pairwise ratio of overall
scores has a 95 % interval of the *hierarchical* paired bootstrap
(:func:`wmrctl.bench.bootstrap.hierarchical_indices`: tuning seeds, then cases, the same
draws for every controller); two controllers are *not distinguishable* when the interval of
their pairwise ratio contains 1. Beside the overall score: its seed-to-seed spread (the
overall score of each seed's gains alone, ratios to that seed's best; standard deviation,
least and largest).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .bootstrap import (
    geometric_mean,
    hierarchical_indices,
    hierarchical_means,
    interval,
    ratios_to_best,
)
from .scoring import Pair, _family_stats

__all__ = ["ScoresV2", "cost_cube", "score_v2"]


@dataclass
class ScoresV2:
    """The scores of a bench v2 result (every table has a ``track`` column).

    Attributes
    ----------
    families : pandas.DataFrame
        One row per (track, family, controller).
    overall : pandas.DataFrame
        One row per (track, controller), ranked within the track: overall score, its interval,
        the seed spread (``seed_sd``, ``seed_min``, ``seed_max``), wins, failures.
    pairs : pandas.DataFrame
        One row per track and ordered pair (a, b): ratio overall_a / overall_b, its interval,
        ``distinguishable``.
    seeds : pandas.DataFrame
        One row per (track, controller, seed): the overall score of that seed's gains.
    """

    families: pd.DataFrame
    overall: pd.DataFrame
    pairs: pd.DataFrame
    seeds: pd.DataFrame

    def board(self, track) -> pd.DataFrame:
        """The ranked rows of one track."""
        return self.overall[self.overall["track"] == track].reset_index(drop=True)

    def indistinguishable(self, track) -> list[Pair]:
        """Pairs (a, b) of a track, a ranked above b, whose interval contains 1."""
        board = self.board(track)
        rank = {c: i for i, c in enumerate(board["controller"])}
        rows = self.pairs[(self.pairs["track"] == track) & ~self.pairs["distinguishable"]]
        found = [
            Pair(a, b, float(lo), float(hi))
            for a, b, lo, hi in rows[["a", "b", "ratio_lo", "ratio_hi"]].itertuples(index=False)
            if rank[a] < rank[b]
        ]
        return sorted(found, key=lambda p: (rank[p[0]], rank[p[1]]))


def cost_cube(runs, track, family, controllers, seeds) -> np.ndarray:
    """Costs of one family as (n_seeds, n_cases, n_controllers) (case i is case i for all)."""
    mine = runs[(runs["track"] == track) & (runs["family"] == family)]
    out = []
    for s in seeds:
        at = mine[mine["seed"] == s]
        out.append(
            np.stack(
                [at.loc[at["controller"] == c, "cost"].to_numpy(float) for c in controllers],
                axis=1,
            )
        )
    return np.stack(out)


def _track_scores(runs, track_index, n_tracks, track, names, suite_names, sizes, controllers,
                  seeds, resamples, seed):  # fmt: skip
    K, S, B = len(controllers), len(seeds), int(resamples)
    mine = runs[runs["track"] == track] if len(runs) else runs
    seed_idx, case_idx = hierarchical_indices(seed, track_index, n_tracks, S, sizes, B)
    point = np.zeros((len(names), K))
    per_seed = np.zeros((S, len(names), K))
    boot = np.zeros((B, len(names), K))
    rows = []
    for fi, f in enumerate(names):
        cube = cost_cube(runs, track, f, controllers, seeds)
        point[fi] = cube.mean(axis=(0, 1))
        per_seed[:, fi, :] = cube.mean(axis=1)
        boot[:, fi, :] = hierarchical_means(cube, seed_idx, case_idx[suite_names.index(f)])
        at = mine[mine["family"] == f]
        for c in controllers:
            rows.append({"track": track, "family": f, "controller": c,
                         **_family_stats(at[at["controller"] == c])})  # fmt: skip
    fam = pd.DataFrame(rows)
    ratio, ratio_b = ratios_to_best(point), ratios_to_best(boot)
    s_lo, s_hi = interval(boot)
    r_lo, r_hi = interval(ratio_b)
    at = [(names.index(f), controllers.index(c)) for f, c in
          zip(fam["family"], fam["controller"], strict=True)]  # fmt: skip
    take = lambda a: [float(a[i, j]) for i, j in at]  # noqa: E731
    if len(fam):
        for k, (col, arr) in enumerate(
            [
                ("score", point),
                ("score_lo", s_lo),
                ("score_hi", s_hi),
                ("ratio", ratio),
                ("ratio_lo", r_lo),
                ("ratio_hi", r_hi),
            ]  # fmt: skip
        ):
            fam.insert(3 + k, col, take(arr))
        fam.insert(9, "best", [bool(r == 1.0) for r in fam["ratio"]])
    overall = geometric_mean(ratio, axis=0) if names else np.ones(K)
    overall_b = geometric_mean(ratio_b, axis=1) if names else np.ones((B, K))
    seed_overall = (
        geometric_mean(ratios_to_best(per_seed), axis=1) if names else np.ones((S, K))
    )  # (S, K)
    o_lo, o_hi = interval(overall_b)
    sub = mine if len(mine) else pd.DataFrame(columns=["controller", "status"])
    failures = {c: int(((sub["controller"] == c) & (sub["status"] != "ok")).sum())
                for c in controllers}  # fmt: skip
    total = {c: int((sub["controller"] == c).sum()) for c in controllers}
    wins = {c: int(fam.loc[fam["controller"] == c, "best"].sum()) if len(fam) else 0
            for c in controllers}  # fmt: skip
    board = pd.DataFrame(
        {
            "track": track,
            "controller": list(controllers),
            "overall": overall,
            "overall_lo": o_lo,
            "overall_hi": o_hi,
            "seed_sd": np.std(seed_overall, axis=0, ddof=1) if S > 1 else np.zeros(K),
            "seed_min": seed_overall.min(axis=0),
            "seed_max": seed_overall.max(axis=0),
            "wins": [wins[c] for c in controllers],
            "families": len(names),
            "failures": [failures[c] for c in controllers],
            "runs": [total[c] for c in controllers],
        }
    )
    board = board.iloc[np.argsort(board["overall"].to_numpy(), kind="stable")].reset_index(
        drop=True
    )
    board.insert(1, "rank", np.arange(1, len(board) + 1))
    pairs = []
    for i, a in enumerate(controllers):
        for j, b in enumerate(controllers):
            if i == j:
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                lo, hi = interval(overall_b[:, i] / overall_b[:, j])
                value = overall[i] / overall[j]
            pairs.append({"track": track, "a": a, "b": b, "ratio": float(value),
                          "ratio_lo": float(lo), "ratio_hi": float(hi),
                          "distinguishable": not (lo <= 1.0 <= hi)})  # fmt: skip
    seeds_table = pd.DataFrame(
        [
            {"track": track, "controller": c, "seed": int(s), "overall": float(seed_overall[k, j])}
            for j, c in enumerate(controllers)
            for k, s in enumerate(seeds)
        ]
    )
    return fam, board, pd.DataFrame(pairs), seeds_table


def score_v2(runs, suite, controllers, seeds, scored, resamples, seed) -> ScoresV2:
    """The :class:`ScoresV2` of a bench v2's runs.

    Parameters
    ----------
    runs : pandas.DataFrame
        ``runs`` of :class:`~wmrctl.bench.procedure_v2.BenchResultV2`.
    suite : wmrctl.bench.suite_v2.SuiteV2
        Its tracks and families in suite order (the bootstrap's streams).
    controllers : sequence of str
    seeds : sequence of int
        The optimiser seeds.
    scored : dict
        ``{track: held-out families scored}``.
    resamples : int
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    ScoresV2
    """
    controllers, seeds = list(controllers), list(seeds)
    parts = [
        _track_scores(runs, ti, len(suite.tracks), t.name, list(scored.get(t.name, ())),
                      [f.name for f in t.families], [f.runs for f in t.families], controllers,
                      seeds, resamples, seed)
        for ti, t in enumerate(suite.tracks)
    ]  # fmt: skip
    pair_cols = ["track", "a", "b", "ratio", "ratio_lo", "ratio_hi", "distinguishable"]
    pairs = pd.concat([p[2] for p in parts], ignore_index=True) if parts else pd.DataFrame()
    if pairs.empty:
        pairs = pd.DataFrame(columns=pair_cols)
    return ScoresV2(
        pd.concat([p[0] for p in parts], ignore_index=True),
        pd.concat([p[1] for p in parts], ignore_index=True),
        pairs,
        pd.concat([p[3] for p in parts], ignore_index=True),
    )
