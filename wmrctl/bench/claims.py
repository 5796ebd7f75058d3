"""The paper's claims judged under equal tuning: the verdicts of a bench result.

The report's own verdicts compare the paper's two roles (:func:`wmrctl.registry.paper_roles`)
with the gains of its scenario, which is how the paper compares them: with a baseline whose
gains it never states. A bench result (``wmrctl bench --out DIR``) tunes every controller by
the same procedure and budget and scores it on held-out families. :func:`bench_claims` reads
one such folder (:func:`result_claims` takes a :class:`~wmrctl.bench.procedure.BenchResult`
in memory) and judges the comparison of the two roles on it:

* **overall**: the ratio of the two roles' overall scores (geometric means over the held-out
  families of each score relative to the family's best; ``pairs.csv``) and its paired
  bootstrap interval. The proposed controller is *better* when the whole interval lies below
  1, *worse* when it lies above 1, and *not distinguishable* otherwise;
* **per family**: the ratio of the two roles' family scores (mean tuning objective J over the
  family's cases, a diverged run counted with its penalty), with a paired bootstrap interval
  recomputed from ``runs.csv`` by the bench's own resampling
  (:func:`wmrctl.bench.bootstrap.draw_indices`, the same seed and streams as the bench).

Nothing is re-simulated and nothing is written: the numbers are the bench's. The report's
section on them is :func:`wmrctl.reporting.bench_claims.bench_section`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..registry import paper_roles
from ._verdict import VERDICTS, BenchReportError, verdict
from .bootstrap import draw_indices, interval
from .manifest import IncomparableError, manifest, read_manifest
from .suite import Suite, SuiteError, load_suite

__all__ = [
    "VERDICTS",
    "BenchClaims",
    "BenchReportError",
    "BenchTables",
    "bench_claims",
    "judge",
    "read_result",
    "result_claims",
    "result_tables",
    "verdict",
]

#: Files of a bench result the claims read.
NEEDED = ("bench.toml", "suite.toml", "leaderboard.csv", "pairs.csv", "runs.csv")


@dataclass(frozen=True)
class BenchClaims:
    """The comparison of the paper's two roles in a bench result.

    Attributes
    ----------
    suite, suite_version : str
    tuned : bool
        Whether the bench tuned the controllers (False for ``--no-tune``).
    budget : int
        Candidate evaluations per controller (when tuned).
    proposed, baseline : str
        Registered names of the two roles.
    overall : tuple of float
        ``(ratio, lo, hi)``: overall score of the proposed over the baseline's.
    families : pandas.DataFrame
        One row per held-out family: both scores, their ratio and its interval, the verdict,
        diverged runs and the mean steady-state RMS position error of each role.
    ranks : dict
        Rank of each role on the leaderboard, and the number of controllers ranked (``of``).
    """

    suite: str
    suite_version: str
    tuned: bool
    budget: int
    proposed: str
    baseline: str
    overall: tuple
    families: pd.DataFrame
    ranks: dict

    @property
    def verdict(self) -> str:
        """``better``, ``worse`` or ``not distinguishable`` (the proposed vs the baseline)."""
        return verdict(self.overall[1], self.overall[2])

    @property
    def condition(self) -> str:
        """How the gains were set: equal tuning (with its budget) or as given."""
        if self.tuned:
            return f"equal tuning, {self.budget} candidate evaluations each"
        return "the suite's gains, not tuned"

    @property
    def family_counts(self) -> dict:
        """``{verdict: number of held-out families}`` for every verdict of :data:`VERDICTS`."""
        return {v: int((self.families["verdict"] == v).sum()) for v in VERDICTS}


@dataclass(frozen=True)
class BenchTables:
    """The parts of a bench result the claims are judged on.

    Attributes
    ----------
    where : str
        What the result is, for the error messages (``--bench DIR``).
    manifest : dict
        :func:`wmrctl.bench.manifest` (``bench.toml``).
    suite : wmrctl.bench.suite.Suite
    leaderboard : pandas.DataFrame
        At least ``rank`` and ``controller`` (``leaderboard.csv``).
    pairs : pandas.DataFrame
        ``pairs`` of :class:`~wmrctl.bench.scoring.Scores` (``pairs.csv``).
    runs : pandas.DataFrame
        ``runs`` of :class:`~wmrctl.bench.procedure.BenchResult` (``runs.csv``).
    """

    where: str
    manifest: dict
    suite: Suite
    leaderboard: pd.DataFrame
    pairs: pd.DataFrame
    runs: pd.DataFrame


def _count(info, key, default, where, minimum):
    """``[bench] key`` of the manifest as an int, or one-line :class:`BenchReportError`
    (an edited ``bench.toml``: a string, a float, a negative count)."""
    value = info.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise BenchReportError(
            f"{where}: bench.toml: [bench] {key} must be an integer >= {minimum}, got {value!r}"
        )
    return value


def _check_bootstrap_memory(where, resamples, runs, families):
    """Refuse a resample count whose arrays cannot fit in memory, before any resampling.

    The estimate is the bench's own (:func:`wmrctl.engines.budget.bootstrap_bytes`, checked by
    ``wmrctl bench`` before it runs); here only the two roles are resampled, per family.
    """
    from ..engines import budget

    largest = int(runs.groupby(["family", "controller"]).size().max()) if len(runs) else 0
    estimate = budget.Estimate(
        f"{where}: bootstrap: {resamples} resamples of {largest} cases", 0,
        budget.bootstrap_bytes(resamples, largest, 2, max(1, len(families))),
    )  # fmt: skip
    try:
        budget.check(estimate)
    except budget.BudgetError as exc:
        raise BenchReportError(f"{exc} (bench.toml's [bench] bootstrap)") from None


def read_result(folder) -> BenchTables:
    """The parts of the bench result in ``folder`` (read, nothing written).

    Raises
    ------
    BenchReportError
        One line if the folder is missing, lacks a file or a file does not read.
    """
    folder = Path(folder)
    where = f"--bench {folder}"
    if not folder.is_dir():
        raise BenchReportError(f"{where}: no such folder")
    missing = [n for n in NEEDED if not (folder / n).is_file()]
    if missing:
        raise BenchReportError(
            f"{where}: not a wmrctl bench result (missing {', '.join(missing)}; "
            "`wmrctl bench --out DIR` writes one)"
        )
    try:
        data = read_manifest(folder)
        suite = load_suite(folder / "suite.toml")
    except (IncomparableError, SuiteError, ValueError) as exc:
        raise BenchReportError(f"{where}: {exc}") from None
    tables = {}
    for name in ("leaderboard.csv", "pairs.csv", "runs.csv"):
        try:
            tables[name] = pd.read_csv(folder / name)
        except (OSError, ValueError) as exc:
            raise BenchReportError(f"{where}: cannot read {name}: {exc}") from None
    return BenchTables(
        where, data, suite, tables["leaderboard.csv"], tables["pairs.csv"], tables["runs.csv"]
    )


def result_tables(result) -> BenchTables:
    """The parts of a :class:`~wmrctl.bench.procedure.BenchResult` in memory (no file)."""
    return BenchTables(
        f"bench {result.suite.name}", manifest(result), result.suite, result.scores.overall,
        result.scores.pairs, result.runs,
    )  # fmt: skip


def judge(tables) -> BenchClaims:
    """Judge the paper's two roles on the parts of a bench result.

    Parameters
    ----------
    tables : BenchTables

    Returns
    -------
    BenchClaims

    Raises
    ------
    BenchReportError
        If the result does not include both roles, or lacks their paired runs.
    """
    where = tables.where
    info = tables.manifest.get("bench", {})
    roles = paper_roles()
    proposed, baseline = roles["proposed"], roles["baseline"]
    ranked = list(tables.manifest.get("controllers", {}))
    absent = [r for r in (proposed, baseline) if r not in ranked]
    if absent:
        raise BenchReportError(
            f"{where}: does not include the paper's "
            + " and ".join(
                f"{'proposed' if r == proposed else 'baseline'} controller {r!r}" for r in absent
            )  # fmt: skip
            + f" (it ranks {', '.join(ranked)}); run `wmrctl bench` with them"
        )
    pairs = tables.pairs
    row = pairs[(pairs["a"] == proposed) & (pairs["b"] == baseline)]
    if row.empty:
        raise BenchReportError(f"{where}: pairs.csv has no row {proposed} / {baseline}")
    overall = tuple(float(row.iloc[0][k]) for k in ("ratio", "ratio_lo", "ratio_hi"))

    runs = tables.runs
    suite = tables.suite
    order = [f.name for f in suite.families]
    seed = _count(info, "seed", 0, where, minimum=0)
    resamples = _count(info, "bootstrap", 1000, where, minimum=1)
    _check_bootstrap_memory(where, resamples, runs, order)
    rows = []
    for name in info.get("families", []):
        mine = runs[runs["family"] == name]
        p = mine[mine["controller"] == proposed]
        b = mine[mine["controller"] == baseline]
        cp, cb = p["cost"].to_numpy(float), b["cost"].to_numpy(float)
        if cp.size == 0 or cp.size != cb.size:
            raise BenchReportError(
                f"{where}: runs.csv: family {name!r} lacks paired runs of both roles"
            )
        idx = draw_indices(seed, order.index(name), len(order), cp.size, resamples)
        with np.errstate(divide="ignore", invalid="ignore"):
            boot = cp[idx].mean(axis=1) / cb[idx].mean(axis=1)
            ratio = float(cp.mean() / cb.mean())
        lo, hi = (float(v) for v in interval(boot))
        rows.append(
            {
                "family": name,
                "proposed_score": float(cp.mean()),
                "baseline_score": float(cb.mean()),
                "ratio": ratio,
                "ratio_lo": lo,
                "ratio_hi": hi,
                "verdict": verdict(lo, hi),
                "proposed_diverged": int((p["status"] == "diverged").sum()),
                "baseline_diverged": int((b["status"] == "diverged").sum()),
                "proposed_rmse_ss_pos": float(p["rmse_ss_pos"].mean()),
                "baseline_rmse_ss_pos": float(b["rmse_ss_pos"].mean()),
            }
        )
    board = tables.leaderboard
    rank = dict(zip(board["controller"], board["rank"], strict=True))
    return BenchClaims(
        suite=str(info.get("suite", suite.name)),
        suite_version=str(info.get("suite_version", suite.version)),
        tuned=bool(info.get("tune", True)),
        budget=int(info.get("budget", 0)),
        proposed=proposed,
        baseline=baseline,
        overall=overall,
        families=pd.DataFrame(rows),
        ranks={proposed: int(rank[proposed]), baseline: int(rank[baseline]), "of": len(board)},
    )


def bench_claims(folder) -> BenchClaims:
    """Judge the paper's two roles on the bench result in ``folder``.

    Parameters
    ----------
    folder : path-like
        A ``wmrctl bench`` output folder.

    Returns
    -------
    BenchClaims
        For a bench v2 result (``[bench] format = 2``), a
        :class:`~wmrctl.bench.claims_v2.BenchClaimsV2`.

    Raises
    ------
    BenchReportError
        If the folder is not a bench result, or does not include both roles.
    """
    if _format(folder) == 2:
        from .claims_v2 import bench_claims_v2

        return bench_claims_v2(folder)
    return judge(read_result(folder))


def _format(folder) -> int:
    """``[bench] format`` of a result folder's manifest (1 where it cannot be read: the v1
    reader then says what is wrong)."""
    path = Path(folder) / "bench.toml"
    if not path.is_file():
        return 1
    try:
        return int(read_manifest(path).get("bench", {}).get("format", 1))
    except (IncomparableError, TypeError, ValueError):
        return 1


def result_claims(result) -> BenchClaims:
    """Judge the paper's two roles on a bench result in memory (nothing read or written).

    Parameters
    ----------
    result : wmrctl.bench.procedure.BenchResult

    Returns
    -------
    BenchClaims
        The same verdicts as :func:`bench_claims` of the folder the result is written to
        (the numbers to the 12 significant digits of its CSV files); for a
        :class:`~wmrctl.bench.procedure_v2.BenchResultV2`, a
        :class:`~wmrctl.bench.claims_v2.BenchClaimsV2`.
    """
    if getattr(result, "seeds", None) is not None:
        from .claims_v2 import result_claims_v2

        return result_claims_v2(result)
    return judge(result_tables(result))
