"""The paper's claims judged under equal tuning: a ``wmrctl bench`` result in the report.

The report's own verdicts compare the paper's two roles (:func:`wmrctl.registry.paper_roles`)
with the gains of its scenario, which is how the paper compares them: with a baseline whose
gains it never states. A bench result (``wmrctl bench --out DIR``) tunes every controller by
the same procedure and budget and scores it on held-out families. :func:`bench_section` reads
one such folder and judges the comparison of the two roles on it:

* **overall**: the ratio of the two roles' overall scores (geometric means over the held-out
  families of each score relative to the family's best; ``pairs.csv``) and its paired
  bootstrap interval. The proposed controller is *better* when the whole interval lies below
  1, *worse* when it lies above 1, and *not distinguishable* otherwise;
* **per family**: the ratio of the two roles' family scores (mean tuning objective J over the
  family's cases, a diverged run counted with its penalty), with a paired bootstrap interval
  recomputed from ``runs.csv`` by the bench's own resampling
  (:func:`wmrctl.bench.bootstrap.draw_indices`, the same seed and streams as the bench).

Nothing is re-simulated: the numbers are the bench's. The section names the suite, its version
and the versions the result was made with; the bench's ranking figure and leaderboard are
copied beside the report's README (``bench_ranking.png``, ``bench_leaderboard.md``).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..registry import get_controller, paper_roles
from .text import code, markdown

__all__ = ["BenchClaims", "BenchReportError", "bench_claims", "bench_section"]

#: Files of a bench result the section reads.
_NEEDED = ("bench.toml", "suite.toml", "leaderboard.csv", "pairs.csv", "runs.csv")
RANKING = "bench_ranking.png"
LEADERBOARD = "bench_leaderboard.md"


class BenchReportError(ValueError):
    """A ``--bench`` folder that is not a usable bench result (one line saying why)."""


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
        Rank of each role on the leaderboard, and the number of controllers ranked.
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
        return _verdict(self.overall[1], self.overall[2])

    @property
    def condition(self) -> str:
        """How the gains were set: equal tuning (with its budget) or as given."""
        if self.tuned:
            return f"equal tuning, {self.budget} candidate evaluations each"
        return "the suite's gains, not tuned"


def _verdict(lo, hi) -> str:
    if hi < 1.0:
        return "better"
    if lo > 1.0:
        return "worse"
    return "not distinguishable"


def _count(info, key, default, folder, minimum):
    """``[bench] key`` of the manifest as an int, or one-line :class:`BenchReportError`
    (an edited ``bench.toml``: a string, a float, a negative count)."""
    value = info.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise BenchReportError(
            f"--bench {folder}: bench.toml: [bench] {key} must be an integer >= {minimum}, "
            f"got {value!r}"
        )
    return value


def _check_bootstrap_memory(folder, resamples, runs, families):
    """Refuse a resample count whose arrays cannot fit in memory, before any resampling.

    The estimate is the bench's own (:func:`wmrctl.engines.budget.bootstrap_bytes`, checked by
    ``wmrctl bench`` before it runs); here only the two roles are resampled, per family.
    """
    from ..engines import budget

    largest = int(runs.groupby(["family", "controller"]).size().max()) if len(runs) else 0
    estimate = budget.Estimate(
        f"--bench {folder}: bootstrap: {resamples} resamples of {largest} cases", 0,
        budget.bootstrap_bytes(resamples, largest, 2, max(1, len(families))),
    )  # fmt: skip
    try:
        budget.check(estimate)
    except budget.BudgetError as exc:
        raise BenchReportError(f"{exc} (bench.toml's [bench] bootstrap)") from None


def _read(folder: Path):
    """The parts of a bench result, or one-line :class:`BenchReportError`."""
    from ..bench import IncomparableError, load_suite, read_manifest
    from ..bench.suite import SuiteError

    where = f"--bench {folder}"
    if not folder.is_dir():
        raise BenchReportError(f"{where}: no such folder")
    missing = [n for n in _NEEDED if not (folder / n).is_file()]
    if missing:
        raise BenchReportError(
            f"{where}: not a wmrctl bench result (missing {', '.join(missing)}; "
            "`wmrctl bench --out DIR` writes one)"
        )
    try:
        manifest = read_manifest(folder)
        suite = load_suite(folder / "suite.toml")
    except (IncomparableError, SuiteError, ValueError) as exc:
        raise BenchReportError(f"{where}: {exc}") from None
    tables = {}
    for name in ("leaderboard.csv", "pairs.csv", "runs.csv"):
        try:
            tables[name] = pd.read_csv(folder / name)
        except (OSError, ValueError) as exc:
            raise BenchReportError(f"{where}: cannot read {name}: {exc}") from None
    return manifest, suite, tables


def bench_claims(folder) -> BenchClaims:
    """Judge the paper's two roles on the bench result in ``folder``.

    Parameters
    ----------
    folder : path-like
        A ``wmrctl bench`` output folder.

    Returns
    -------
    BenchClaims

    Raises
    ------
    BenchReportError
        If the folder is not a bench result, or does not include both roles.
    """
    from ..bench.bootstrap import draw_indices, interval

    folder = Path(folder)
    manifest, suite, tables = _read(folder)
    info = manifest.get("bench", {})
    roles = paper_roles()
    proposed, baseline = roles["proposed"], roles["baseline"]
    ranked = list(manifest.get("controllers", {}))
    absent = [r for r in (proposed, baseline) if r not in ranked]
    if absent:
        raise BenchReportError(
            f"--bench {folder}: does not include the paper's "
            + " and ".join(
                f"{'proposed' if r == proposed else 'baseline'} controller {r!r}" for r in absent
            )  # fmt: skip
            + f" (it ranks {', '.join(ranked)}); run `wmrctl bench` with them"
        )
    pairs = tables["pairs.csv"]
    row = pairs[(pairs["a"] == proposed) & (pairs["b"] == baseline)]
    if row.empty:
        raise BenchReportError(f"--bench {folder}: pairs.csv has no row {proposed} / {baseline}")
    overall = tuple(float(row.iloc[0][k]) for k in ("ratio", "ratio_lo", "ratio_hi"))

    runs = tables["runs.csv"]
    order = [f.name for f in suite.families]
    seed = _count(info, "seed", 0, folder, minimum=0)
    resamples = _count(info, "bootstrap", 1000, folder, minimum=1)
    _check_bootstrap_memory(folder, resamples, runs, order)
    rows = []
    for name in info.get("families", []):
        mine = runs[runs["family"] == name]
        p = mine[mine["controller"] == proposed]
        b = mine[mine["controller"] == baseline]
        cp, cb = p["cost"].to_numpy(float), b["cost"].to_numpy(float)
        if cp.size == 0 or cp.size != cb.size:
            raise BenchReportError(
                f"--bench {folder}: runs.csv: family {name!r} lacks paired runs of both roles"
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
                "verdict": _verdict(lo, hi),
                "proposed_diverged": int((p["status"] == "diverged").sum()),
                "baseline_diverged": int((b["status"] == "diverged").sum()),
                "proposed_rmse_ss_pos": float(p["rmse_ss_pos"].mean()),
                "baseline_rmse_ss_pos": float(b["rmse_ss_pos"].mean()),
            }
        )
    board = tables["leaderboard.csv"]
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


def _g(v, digits=3) -> str:
    if not math.isfinite(v):
        return "∞" if v > 0 else "—"
    return f"{v:.{digits}g}"


def _mm(v) -> str:
    return "—" if not math.isfinite(v) else f"{1e3 * v:.3g}"


def bench_section(folder, source, claims=None) -> tuple[str, BenchClaims]:
    """The report's section on a bench result, with its figure and leaderboard copied in.

    Parameters
    ----------
    folder : path-like
        The report folder (``bench_ranking.png`` and ``bench_leaderboard.md`` are written there).
    source : path-like
        The bench result folder.
    claims : BenchClaims, optional
        :func:`bench_claims` of ``source``, if already computed.

    Returns
    -------
    text : str
        Markdown, headed ``## The claims under equal tuning``.
    claims : BenchClaims
    """
    source = Path(source)
    c = claims if claims is not None else bench_claims(source)
    folder = Path(folder)
    for name, dest in (("ranking.png", RANKING), ("leaderboard.md", LEADERBOARD)):
        if (source / name).is_file():
            shutil.copyfile(source / name, folder / dest)
    label = {r: markdown(get_controller(r).label) for r in (c.proposed, c.baseline)}
    fam = c.families
    verdicts = ("better", "worse", "not distinguishable")
    counts = {v: int((fam["verdict"] == v).sum()) for v in verdicts}
    ratio, lo, hi = c.overall
    heading = "equal tuning" if c.tuned else "the suite's gains"
    lines = [
        f"\n## The claims under {heading}: bench {markdown(c.suite)} (version "
        f"{markdown(c.suite_version)})",
        "",
        f"*From the bench result {code(source.name)} ({markdown(c.condition)}; "
        f"[leaderboard]({LEADERBOARD})). `wmrctl report` does not re-run it.*",
        "",
        f"Overall, the proposed controller ({label[c.proposed]}, `{c.proposed}`) ranks "
        f"{c.ranks[c.proposed]} of {c.ranks['of']} and the baseline ({label[c.baseline]}, "
        f"`{c.baseline}`) {c.ranks[c.baseline]} of {c.ranks['of']}. The ratio of their overall "
        f"scores (proposed / baseline, below 1 = the proposed is better) is **{_g(ratio)}** "
        f"(95 % interval {_g(lo)} to {_g(hi)}): under {heading} the proposed controller is "
        f"**{c.verdict}** than the baseline"
        + (" overall." if c.verdict != "not distinguishable" else " overall (no verdict).")
        + f" Per held-out family it is better in {counts['better']}, worse in {counts['worse']} "
        f"and not distinguishable in {counts['not distinguishable']} of {len(fam)}.",
        "",
        "| family | J proposed | J baseline | ratio [95 % interval] | proposed is | diverged "
        "(p / b) | steady-state RMS pos. error [mm] (p / b) |",
        "|---|---:|---:|---|---|---|---|",
    ]
    for r in fam.itertuples(index=False):
        lines.append(
            f"| {markdown(r.family)} | {_g(r.proposed_score, 4)} | {_g(r.baseline_score, 4)} | "
            f"{_g(r.ratio)} [{_g(r.ratio_lo)}, {_g(r.ratio_hi)}] | {r.verdict} | "
            f"{r.proposed_diverged} / {r.baseline_diverged} | "
            f"{_mm(r.proposed_rmse_ss_pos)} / {_mm(r.baseline_rmse_ss_pos)} |"
        )
    lines += [
        "",
        "J: the family's mean tuning objective (ITAE of the position error plus effort and "
        "limit terms; a diverged run counts with its penalty). Intervals: paired bootstrap over "
        "the family's cases, as the bench computes them.",
        "",
    ]
    if (source / "ranking.png").is_file():
        lines += [f"![bench ranking]({RANKING})", ""]
    return "\n".join(lines), c
