"""The report's section on the paper's claims judged under equal tuning (a bench result).

The verdicts are computed in :mod:`wmrctl.bench.claims`
(:func:`~wmrctl.bench.claims.bench_claims` of a ``wmrctl bench`` folder); :func:`bench_section`
writes them as Markdown and copies the bench's ranking figure and leaderboard beside the
report's README
(``bench_ranking.png``, ``bench_leaderboard.md``). It names the suite, its version and the
versions the result was made with.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

from ..bench.claims import BenchClaims, bench_claims
from ..registry import get_controller
from .text import code, markdown

__all__ = ["LEADERBOARD", "RANKING", "bench_section"]

#: Names of the bench's figure and leaderboard copied beside the report's README.
RANKING = "bench_ranking.png"
LEADERBOARD = "bench_leaderboard.md"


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
    claims : wmrctl.bench.claims.BenchClaims, optional
        :func:`wmrctl.bench.claims.bench_claims` of ``source``, if already computed.

    Returns
    -------
    text : str
        Markdown, headed ``## The claims under equal tuning``.
    claims : wmrctl.bench.claims.BenchClaims
    """
    source = Path(source)
    c = claims if claims is not None else bench_claims(source)
    folder = Path(folder)
    if getattr(c, "format", 1) == 2:
        from .bench_claims_v2 import bench_section_v2

        return bench_section_v2(folder, source, c), c
    for name, dest in (("ranking.png", RANKING), ("leaderboard.md", LEADERBOARD)):
        if (source / name).is_file():
            shutil.copyfile(source / name, folder / dest)
    label = {r: markdown(get_controller(r).label) for r in (c.proposed, c.baseline)}
    fam = c.families
    counts = c.family_counts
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
