"""Scores of a bench: per family and controller, across families, with bootstrap intervals.

Per family and controller (``Scores.families``), over the family's cases: the score, the mean
tuning objective J (a diverged run counted with its penalty, never dropped), its p95 and worst
case, the means of its parts (ITAE, effort U, limit excess S, divergence penalty), the mean
steady-state RMS position error and the mean fraction of samples at the actuator limits (both
over the runs that did not diverge), and the diverged fraction. Across families: each
controller's score relative to the best controller of that family (ratio >= 1, 1 = the best),
and the geometric mean of those ratios over the held-out families (the overall score; a
geometric mean so that no family weighs more for having larger costs). Every score, ratio,
overall score and pairwise ratio of overall scores has a 95 % paired bootstrap interval
(:mod:`wmrctl.bench.bootstrap`); two controllers are *not distinguishable* when the interval of
their pairwise ratio contains 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from ..analysis.montecarlo import percentile
from .bootstrap import draw_indices, geometric_mean, interval, ratios_to_best

__all__ = ["Pair", "Scores", "score"]


class Pair(NamedTuple):
    """Two controllers and the interval of the ratio of their overall scores.

    Attributes
    ----------
    a, b : str
        The controllers, ``a`` ranked above ``b``.
    lo, hi : float
        The interval of overall_a / overall_b.
    """

    a: str
    b: str
    lo: float
    hi: float


@dataclass
class Scores:
    """The scores of a bench.

    Attributes
    ----------
    families : pandas.DataFrame
        ``families.csv``: one row per (family, controller).
    overall : pandas.DataFrame
        ``leaderboard.csv``: one row per controller, ranked.
    pairs : pandas.DataFrame
        One row per ordered pair (a, b): the ratio overall_a / overall_b and its interval, and
        ``distinguishable``.
    """

    families: pd.DataFrame
    overall: pd.DataFrame
    pairs: pd.DataFrame

    def indistinguishable(self) -> list[Pair]:
        """Pairs (a, b), a ranked above b, whose pairwise interval contains 1, in rank order."""
        rank = {c: i for i, c in enumerate(self.overall["controller"])}
        if self.pairs.empty:  # one controller: no pair
            return []
        rows = self.pairs[~self.pairs["distinguishable"].astype(bool)]
        found = [
            Pair(a, b, float(lo), float(hi))
            for a, b, lo, hi in rows[["a", "b", "ratio_lo", "ratio_hi"]].itertuples(index=False)
            if rank[a] < rank[b]
        ]
        return sorted(found, key=lambda p: (rank[p[0]], rank[p[1]]))


def _family_stats(group) -> dict:
    ok = group[group["status"] != "diverged"]
    cost = group["cost"].to_numpy(dtype=float)
    return {
        "runs": len(group),
        "diverged": int((group["status"] == "diverged").sum()),
        "diverged_fraction": float(np.mean(group["status"] == "diverged")),
        "mean_cost": float(np.mean(cost)),
        "p95_cost": percentile(cost, 95.0),
        "worst_cost": float(np.max(cost)),
        "mean_itae": float(group["itae"].mean()),
        "mean_effort": float(group["effort"].mean()),
        "mean_excess": float(group["excess"].mean()),
        "mean_penalty": float(group["penalty"].mean()),
        "mean_rmse_ss_pos": float(ok["rmse_ss_pos"].mean()) if len(ok) else float("nan"),
        "mean_saturated": float(ok["saturated"].mean()) if len(ok) else float("nan"),
    }


def score(runs, controllers, families, suite_families, resamples, seed) -> Scores:
    """The :class:`Scores` of a bench's scored runs.

    Parameters
    ----------
    runs : pandas.DataFrame
        ``runs`` of :class:`~wmrctl.bench.procedure.BenchResult`.
    controllers : sequence of str
        In the order of ``--controllers`` (the order of equal scores).
    families : sequence of str
        The held-out families scored.
    suite_families : sequence of str
        Every held-out family of the suite, in suite order (the bootstrap's streams).
    resamples : int
        Bootstrap resamples.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    Scores
    """
    controllers = list(controllers)
    names = list(families)
    all_names = list(suite_families)
    B = int(resamples)
    seed = int(seed)
    rows = []
    point = np.zeros((len(names), len(controllers)))
    boot = np.zeros((B, len(names), len(controllers)))
    for fi, fname in enumerate(names):
        mine = runs[runs["family"] == fname]
        costs = np.stack(
            [mine.loc[mine["controller"] == c, "cost"].to_numpy(dtype=float) for c in controllers],
            axis=1,
        )  # (n_cases, n_controllers): row i is case i for everyone
        n = costs.shape[0]
        idx = draw_indices(seed, all_names.index(fname), len(all_names), n, B)
        point[fi] = costs.mean(axis=0)
        boot[:, fi, :] = costs[idx].mean(axis=1)
        for c in controllers:
            rows.append({"family": fname, "controller": c,
                         **_family_stats(mine[mine["controller"] == c])})  # fmt: skip
    fam = pd.DataFrame(rows)
    ratio = ratios_to_best(point)
    ratio_b = ratios_to_best(boot)
    s_lo, s_hi = interval(boot)
    r_lo, r_hi = interval(ratio_b)
    order = {(f, c): (i, j) for i, f in enumerate(names) for j, c in enumerate(controllers)}
    at = [order[(f, c)] for f, c in zip(fam["family"], fam["controller"], strict=True)]
    take = lambda a: [float(a[i, j]) for i, j in at]  # noqa: E731
    fam.insert(2, "score", take(point))
    fam.insert(3, "score_lo", take(s_lo))
    fam.insert(4, "score_hi", take(s_hi))
    fam.insert(5, "ratio", take(ratio))
    fam.insert(6, "ratio_lo", take(r_lo))
    fam.insert(7, "ratio_hi", take(r_hi))
    fam.insert(8, "best", [bool(r == 1.0) for r in fam["ratio"]])

    overall = geometric_mean(ratio, axis=0) if names else np.ones(len(controllers))
    overall_b = geometric_mean(ratio_b, axis=1) if names else np.ones((B, len(controllers)))
    o_lo, o_hi = interval(overall_b)
    # A failure is any run that is no result: diverged, unstable or inaccurate.
    failures = {
        c: int(((runs["controller"] == c) & (runs["status"] != "ok")).sum()) for c in controllers
    }
    total = {c: int((runs["controller"] == c).sum()) for c in controllers}
    wins = {c: int(fam.loc[fam["controller"] == c, "best"].sum()) for c in controllers}
    board = pd.DataFrame(
        {
            "controller": controllers,
            "overall": overall,
            "overall_lo": o_lo,
            "overall_hi": o_hi,
            "wins": [wins[c] for c in controllers],
            "families": len(names),
            "failures": [failures[c] for c in controllers],
            "runs": [total[c] for c in controllers],
        }
    )
    # Ranked by the overall score; ties (equal scores) keep the order of --controllers.
    board = board.iloc[np.argsort(board["overall"].to_numpy(), kind="stable")].reset_index(
        drop=True
    )
    board.insert(0, "rank", np.arange(1, len(board) + 1))
    pairs = []
    for i, a in enumerate(controllers):
        for j, b in enumerate(controllers):
            if i == j:
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                pr = overall_b[:, i] / overall_b[:, j]
                lo, hi = interval(pr)
                value = overall[i] / overall[j]
            pairs.append({"a": a, "b": b, "ratio": float(value), "ratio_lo": float(lo),
                          "ratio_hi": float(hi),
                          "distinguishable": not (lo <= 1.0 <= hi)})  # fmt: skip
    pairs = pd.DataFrame(pairs, columns=["a", "b", "ratio", "ratio_lo", "ratio_hi",
                                         "distinguishable"])  # fmt: skip
    return Scores(fam, board, pairs)
