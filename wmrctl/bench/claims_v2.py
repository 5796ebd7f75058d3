"""The paper's claims judged on a bench v2 result: both tracks, hierarchical intervals.

:func:`bench_claims_v2` reads a ``wmrctl bench`` folder of a format-2 suite
(:func:`result_claims_v2` takes a :class:`~wmrctl.bench.procedure_v2.BenchResultV2` in memory)
and judges, on *every* track (the headline track is the report's headline):

* **overall**: the ratio of the two roles' overall scores (``pairs.csv``) and its hierarchical
  interval (tuning seeds, then cases; :func:`wmrctl.bench.bootstrap.hierarchical_indices`):
  *better* when the interval lies below 1, *worse* above 1, *not distinguishable* otherwise;
* **per family**: the ratio of the two roles' family scores with its hierarchical interval,
  recomputed from ``runs.csv`` with the bench's own draws; the *fair comparison* counts the
  verdicts over every held-out family but those the suite's ``[verdicts] fair_exclude``
  names, and says which it leaves out;
* **zero steady-state error**: the proposed controller's mean steady-state RMS position error
  of each family (runs that did not diverge) against the family's threshold, the larger of
  ``[verdicts] steady_state_floor`` and (with ``steady_state_zoh``) the zero-order-hold lag
  bound ``v_r,max·dt/2`` (the distance the reference moves in half a sample: no sampled
  controller does better); it *holds* when every family is below its threshold and *does not
  hold* otherwise (the worst family named);
* **ablations** (where the result has them): fuzzy vs ``fuzzy_no_ff`` (what the feed-forward
  adds to the FLC), ``backstepping_eq9`` vs backstepping (what eq. (9)'s feed-forward adds to
  Kanayama's law), fuzzy vs ``backstepping_eq9`` (the FLC against Kanayama's law, both with the
  feed-forward) and ``fuzzy_no_ff`` vs backstepping (both without): the ratio of overall scores
  and its interval (``pairs.csv``).

Nothing is re-simulated and nothing is written; the report's section is
:func:`wmrctl.reporting.bench_claims_v2.bench_section_v2`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..registry import paper_roles
from ._verdict import VERDICTS, BenchReportError, verdict
from .bootstrap import hierarchical_indices, hierarchical_means, interval
from .scoring_v2 import cost_cube

__all__ = [
    "ABLATIONS",
    "BenchClaimsV2",
    "TrackClaims",
    "bench_claims_v2",
    "judge_v2",
    "result_claims_v2",
    "steady_state_threshold",
    "verdict_flips",
]

#: Files of a bench v2 result the claims read.
NEEDED = ("bench.toml", "suite.toml", "leaderboard.csv", "pairs.csv", "runs.csv", "tuning.csv")

#: The ablation comparisons: (a, b, what the ratio a / b measures).
ABLATIONS = (
    ("fuzzy", "fuzzy_no_ff", "the feed-forward's share (the proposed controller with and "
     "without eq. (9)'s feed-forward)"),
    ("backstepping_eq9", "backstepping", "eq. (9)'s feed-forward added to Kanayama's law"),
    ("fuzzy", "backstepping_eq9", "the FLC's share (the FLC against Kanayama's law, both with "
     "the feed-forward)"),
    ("fuzzy_no_ff", "backstepping", "the FLC against Kanayama's law, both without "
     "feed-forward"),
)  # fmt: skip


@dataclass(frozen=True)
class TrackClaims:
    """The verdicts of one track.

    Attributes
    ----------
    track : str
    overall : tuple of float
        ``(ratio, lo, hi)`` proposed / baseline overall score.
    families : pandas.DataFrame
        Per held-out family: both scores, their ratio, its interval, the verdict, diverged
        runs, each role's mean steady-state RMS position error, the family's threshold and
        whether the proposed controller is below it.
    ranks : dict
        Rank of each role and ``of``.
    fair_excluded : tuple of str
        Families the fair comparison leaves out (on this track).
    ablations : pandas.DataFrame
        Per ablation of :data:`ABLATIONS` the result has: a, b, what, ratio, lo, hi, verdict.
    converged : dict
        ``{role: (tunings converged, tunings)}``.
    """

    track: str
    overall: tuple
    families: pd.DataFrame
    ranks: dict
    fair_excluded: tuple
    ablations: pd.DataFrame
    converged: dict

    @property
    def verdict(self) -> str:
        """``better``, ``worse`` or ``not distinguishable``."""
        return verdict(self.overall[1], self.overall[2])

    @property
    def family_counts(self) -> dict:
        """``{verdict: families}`` over every held-out family."""
        return {v: int((self.families["verdict"] == v).sum()) for v in VERDICTS}

    @property
    def fair_counts(self) -> dict:
        """``{verdict: families}`` over the families the fair comparison keeps."""
        kept = self.families[~self.families["family"].isin(self.fair_excluded)]
        return {v: int((kept["verdict"] == v).sum()) for v in VERDICTS}

    @property
    def steady_state(self) -> tuple[str, str]:
        """``(outcome, evidence)`` of "zero steady-state error" (module docstring)."""
        f = self.families
        if f.empty or f["proposed_rmse_ss_pos"].isna().all():
            return "cannot be assessed", "no run of the proposed controller stayed bounded"
        over = f[~f["proposed_below"]]
        worst = f.iloc[int(np.nanargmax(f["proposed_rmse_ss_pos"] / f["threshold"]))]
        evidence = (
            f"steady-state RMS position error below the threshold on {len(f) - len(over)} of "
            f"{len(f)} families; worst {worst['family']}: {1e3 * worst['proposed_rmse_ss_pos']:.3g}"
            f" mm against {1e3 * worst['threshold']:.3g} mm (baseline "
            f"{1e3 * worst['baseline_rmse_ss_pos']:.3g} mm)"
        )
        return ("holds" if over.empty else "does not hold"), evidence


@dataclass(frozen=True)
class BenchClaimsV2:
    """The comparison of the paper's two roles in a bench v2 result, on every track.

    The attributes ``verdict``, ``overall`` and ``condition`` are the headline track's, so that
    :func:`wmrctl.analysis.claims.bench_claim` reads a v2 judgement as it reads a v1 one.

    Attributes
    ----------
    suite, suite_version : str
    tuned : bool
    seeds : tuple of int
    proposed, baseline : str
    headline : str
        The headline track.
    tracks : dict of str -> TrackClaims
        In suite order.
    """

    suite: str
    suite_version: str
    tuned: bool
    seeds: tuple
    proposed: str
    baseline: str
    headline: str
    tracks: dict

    format = 2

    @property
    def overall(self) -> tuple:
        """The headline track's ``(ratio, lo, hi)``."""
        return self.tracks[self.headline].overall

    @property
    def verdict(self) -> str:
        """The headline track's verdict."""
        return self.tracks[self.headline].verdict

    @property
    def condition(self) -> str:
        """How the gains were set, and the track."""
        if not self.tuned:
            return f"the suite's gains, not tuned, track {self.headline}"
        return (
            f"equal tuning, {len(self.seeds)} optimiser seeds each, track {self.headline}, "
            "hierarchical intervals"
        )


def steady_state_threshold(scenario, verdicts) -> float:
    """The family's "zero steady-state error" threshold [m] (module docstring)."""
    from ..core.trajectory import make_reference

    floor = float(verdicts.steady_state_floor)
    if not verdicts.steady_state_zoh:
        return floor
    ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
    v_max = float(np.nanmax(np.abs(np.asarray(ref.v, dtype=float))))
    return max(floor, v_max * float(scenario.simulation.dt) / 2.0)


def _track(tables, ti, track, proposed, baseline, controllers, seeds, resamples, seed):
    runs = tables["runs"]
    suite = tables["suite"]
    t = suite.tracks[ti]
    names = [f.name for f in t.families]
    scored = tables["manifest"]["tracks"][track]["families"]
    seed_idx, case_idx = hierarchical_indices(
        seed, ti, len(suite.tracks), len(seeds), [f.runs for f in t.families], resamples
    )  # fmt: skip
    rows = []
    for name in scored:
        try:
            cube = cost_cube(runs, track, name, [proposed, baseline], seeds)
        except ValueError:
            raise BenchReportError(
                f"{tables['where']}: runs.csv: track {track} family {name!r} lacks paired runs "
                "of both roles for every seed"
            ) from None
        boot = hierarchical_means(cube, seed_idx, case_idx[names.index(name)])
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = float(cube[..., 0].mean() / cube[..., 1].mean())
            lo, hi = (float(v) for v in interval(boot[:, 0] / boot[:, 1]))
        mine = runs[(runs["track"] == track) & (runs["family"] == name)]
        p, b = (mine[mine["controller"] == c] for c in (proposed, baseline))
        threshold = steady_state_threshold(t.family(name).scenario, suite.verdicts)
        p_ss = float(p.loc[p["status"] != "diverged", "rmse_ss_pos"].mean())
        rows.append(
            {
                "family": name,
                "proposed_score": float(cube[..., 0].mean()),
                "baseline_score": float(cube[..., 1].mean()),
                "ratio": ratio,
                "ratio_lo": lo,
                "ratio_hi": hi,
                "verdict": verdict(lo, hi),
                "proposed_diverged": int((p["status"] == "diverged").sum()),
                "baseline_diverged": int((b["status"] == "diverged").sum()),
                "proposed_rmse_ss_pos": p_ss,
                "baseline_rmse_ss_pos": float(
                    b.loc[b["status"] != "diverged", "rmse_ss_pos"].mean()
                ),
                "threshold": threshold,
                "proposed_below": bool(p_ss < threshold),
            }
        )
    pairs = tables["pairs"]
    pairs = pairs[pairs["track"] == track]

    def pair(a, b):
        row = pairs[(pairs["a"] == a) & (pairs["b"] == b)]
        if row.empty:
            return None
        return tuple(float(row.iloc[0][k]) for k in ("ratio", "ratio_lo", "ratio_hi"))

    overall = pair(proposed, baseline)
    if overall is None:
        raise BenchReportError(
            f"{tables['where']}: pairs.csv has no row {proposed} / {baseline} on track {track}"
        )
    abl = []
    for a, b, what in ABLATIONS:
        if a in controllers and b in controllers:
            r = pair(a, b)
            if r is not None:
                abl.append({"a": a, "b": b, "what": what, "ratio": r[0], "ratio_lo": r[1],
                            "ratio_hi": r[2], "verdict": verdict(r[1], r[2])})  # fmt: skip
    board = tables["leaderboard"]
    board = board[board["track"] == track]
    rank = dict(zip(board["controller"], board["rank"], strict=True))
    tuning = tables["tuning"]
    tuning = tuning[tuning["track"] == track]
    converged = {
        c: (int(tuning.loc[tuning["controller"] == c, "converged"].astype(bool).sum()),
            int((tuning["controller"] == c).sum()))
        for c in (proposed, baseline)
    }  # fmt: skip
    return TrackClaims(
        track, overall, pd.DataFrame(rows),
        {proposed: int(rank[proposed]), baseline: int(rank[baseline]), "of": len(board)},
        tuple(f for f in suite.verdicts.fair_exclude if f in names),
        pd.DataFrame(abl, columns=["a", "b", "what", "ratio", "ratio_lo", "ratio_hi", "verdict"]),
        converged,
    )  # fmt: skip


def judge_v2(tables) -> BenchClaimsV2:
    """Judge the paper's two roles on the parts of a bench v2 result.

    Parameters
    ----------
    tables : dict
        ``where``, ``manifest``, ``suite``, ``leaderboard``, ``pairs``, ``runs``, ``tuning``
        (:func:`bench_claims_v2` reads them from a folder).

    Returns
    -------
    BenchClaimsV2

    Raises
    ------
    BenchReportError
        If the result lacks a role or its paired runs.
    """
    info = tables["manifest"].get("bench", {})
    roles = paper_roles()
    proposed, baseline = roles["proposed"], roles["baseline"]
    controllers = list(info.get("controllers", []))
    absent = [r for r in (proposed, baseline) if r not in controllers]
    if absent:
        raise BenchReportError(
            f"{tables['where']}: does not include the paper's controller(s) "
            f"{', '.join(repr(a) for a in absent)} (it ranks {', '.join(controllers)})"
        )
    seeds = [int(s) for s in info.get("seeds", [])]
    resamples = int(info.get("bootstrap", 1000))
    seed = int(info.get("bootstrap_seed", 0))
    suite = tables["suite"]
    tracks = {
        t.name: _track(tables, ti, t.name, proposed, baseline, controllers, seeds, resamples, seed)
        for ti, t in enumerate(suite.tracks)
    }
    return BenchClaimsV2(
        str(info.get("suite", suite.name)), str(info.get("suite_version", suite.version)),
        bool(info.get("tune", True)), tuple(seeds), proposed, baseline, suite.headline.name,
        tracks,
    )  # fmt: skip


def bench_claims_v2(folder) -> BenchClaimsV2:
    """Judge the paper's two roles on the bench v2 result in ``folder`` (read, not written).

    Raises
    ------
    BenchReportError
        One line if the folder is not a usable bench v2 result.
    """
    from .manifest import IncomparableError, read_manifest
    from .suite import SuiteError, load_suite

    folder = Path(folder)
    where = f"--bench {folder}"
    missing = [n for n in NEEDED if not (folder / n).is_file()]
    if missing:
        raise BenchReportError(f"{where}: not a wmrctl bench v2 result (missing "
                               f"{', '.join(missing)})")  # fmt: skip
    try:
        data = read_manifest(folder)
        suite = load_suite(folder / "suite.toml")
    except (IncomparableError, SuiteError, ValueError) as exc:
        raise BenchReportError(f"{where}: {exc}") from None
    if getattr(suite, "format", 1) != 2:
        raise BenchReportError(f"{where}: bench.toml says format 2, suite.toml is format 1")
    tables = {"where": where, "manifest": data, "suite": suite}
    for name in ("leaderboard", "pairs", "runs", "tuning"):
        try:
            tables[name] = pd.read_csv(folder / f"{name}.csv")
        except (OSError, ValueError) as exc:
            raise BenchReportError(f"{where}: cannot read {name}.csv: {exc}") from None
    return judge_v2(tables)


def result_claims_v2(result) -> BenchClaimsV2:
    """Judge the paper's two roles on a bench v2 result in memory (nothing read or written)."""
    from .manifest import manifest_v2

    tuning = pd.DataFrame(
        [
            {"track": k[0], "controller": k[1], "seed": k[2], "converged": t.converged}
            for k, t in result.tuned.items()
        ]  # fmt: skip
    )
    return judge_v2(
        {
            "where": f"bench {result.suite.name}",
            "manifest": manifest_v2(result),
            "suite": result.suite,
            "leaderboard": result.scores.overall,
            "pairs": result.scores.pairs,
            "runs": result.runs,
            "tuning": tuning,
        }
    )


def verdict_flips(pairs_a, pairs_b) -> pd.DataFrame:
    """Pairwise verdicts of two bench v2 results (e.g. other optimiser seeds) that flip.

    A *flip* is a pair (track, a, b) that one result finds distinguishable with a better
    (ratio interval below 1) and the other distinguishable with b better: the issue's check
    that re-running with other seeds never moves a verdict to the opposite order (a pair that
    becomes "not distinguishable" is not a flip).

    Parameters
    ----------
    pairs_a, pairs_b : pandas.DataFrame or path-like
        ``pairs.csv`` of each result (or its folder).

    Returns
    -------
    pandas.DataFrame
        One row per flipped pair: track, a, b and both intervals (empty: no flip).
    """

    def table(p):
        if isinstance(p, pd.DataFrame):
            return p
        path = Path(p)
        return pd.read_csv(path / "pairs.csv" if path.is_dir() else path)

    a, b = table(pairs_a), table(pairs_b)
    keys = ["track", "a", "b"]
    both = a.merge(b, on=keys, suffixes=("_1", "_2"))
    side = lambda lo, hi: np.where(hi < 1.0, -1, np.where(lo > 1.0, 1, 0))  # noqa: E731
    s1 = side(both["ratio_lo_1"].to_numpy(), both["ratio_hi_1"].to_numpy())
    s2 = side(both["ratio_lo_2"].to_numpy(), both["ratio_hi_2"].to_numpy())
    flipped = both[(s1 * s2) < 0]
    cols = keys + ["ratio_lo_1", "ratio_hi_1", "ratio_lo_2", "ratio_hi_2"]
    return flipped[cols].reset_index(drop=True)
