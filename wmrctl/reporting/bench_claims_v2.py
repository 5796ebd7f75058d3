"""The report's section on the paper's claims judged on a bench v2 result (both tracks).

The verdicts are :mod:`wmrctl.bench.claims_v2`'s (:class:`~wmrctl.bench.claims_v2.BenchClaimsV2`);
:func:`bench_section_v2` writes them as Markdown, the headline track first: per track the
overall verdict with its hierarchical interval, the per-family table, the fair comparison (and
the families it leaves out), "zero steady-state error" against the suite's threshold, the
ablation lines and the roles' convergence; and copies the bench's leaderboard and the headline
track's ranking figure beside the report's README.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

from ..registry import get_controller
from .text import code, markdown

__all__ = ["bench_section_v2"]

LEADERBOARD = "bench_leaderboard.md"
RANKING = "bench_ranking.png"


def _g(v, digits=3) -> str:
    if not math.isfinite(v):
        return "∞" if v > 0 else "—"
    return f"{v:.{digits}g}"


def _mm(v) -> str:
    return "—" if not math.isfinite(v) else f"{1e3 * v:.3g}"


def _track_lines(c, t, label) -> list[str]:
    ratio, lo, hi = t.overall
    counts, fair = t.family_counts, t.fair_counts
    n = len(t.families)
    outcome, evidence = t.steady_state
    conv = ", ".join(f"{r} {k}/{m}" for r, (k, m) in t.converged.items())
    lines = [
        f"Overall, the proposed controller ({label[c.proposed]}) ranks {t.ranks[c.proposed]} "
        f"of {t.ranks['of']} and the baseline ({label[c.baseline]}) {t.ranks[c.baseline]}. "
        f"Ratio of their overall scores (proposed / baseline): **{_g(ratio)}** (95 % "
        f"hierarchical interval {_g(lo)} to {_g(hi)}): the proposed controller is "
        f"**{t.verdict}**"
        + (
            " than the baseline."
            if t.verdict != "not distinguishable"
            else " from the baseline (no verdict)."
        )  # fmt: skip
        + f" Tunings converged before the cap: {conv}.",
        "",
        f"Per held-out family: better in {counts['better']}, worse in {counts['worse']}, not "
        f"distinguishable in {counts['not distinguishable']} of {n}.",
    ]
    if t.fair_excluded:
        kept = n - len(t.fair_excluded)
        lines += [
            "",
            f"Fair comparison, leaving out {', '.join(t.fair_excluded)} (the suite's "
            f"`[verdicts] fair_exclude`): better in {fair['better']}, worse in "
            f"{fair['worse']}, not distinguishable in {fair['not distinguishable']} of {kept}.",
        ]
    else:
        lines += ["", "Fair comparison: every held-out family of the track (it leaves none out)."]
    lines += [
        "",
        f"Zero steady-state error: **{outcome}** ({evidence}).",
        "",
        "| family | J proposed | J baseline | ratio [95 % interval] | proposed is | diverged "
        "(p / b) | steady-state RMS [mm] (p / b) | threshold [mm] |",
        "|---|---:|---:|---|---|---|---|---:|",
    ]
    for r in t.families.itertuples(index=False):
        lines.append(
            f"| {markdown(r.family)} | {_g(r.proposed_score, 4)} | {_g(r.baseline_score, 4)} | "
            f"{_g(r.ratio)} [{_g(r.ratio_lo)}, {_g(r.ratio_hi)}] | {r.verdict} | "
            f"{r.proposed_diverged} / {r.baseline_diverged} | "
            f"{_mm(r.proposed_rmse_ss_pos)} / {_mm(r.baseline_rmse_ss_pos)} | "
            f"{_mm(r.threshold)} |"
        )
    if len(t.ablations):
        lines += ["", "Ablations (ratio of overall scores, below 1 = the first is better):", ""]
        for r in t.ablations.itertuples(index=False):
            lines.append(
                f"- {code(r.a)} / {code(r.b)}, {markdown(r.what)}: {_g(r.ratio)} "
                f"[{_g(r.ratio_lo)}, {_g(r.ratio_hi)}], {r.verdict}."
            )
    else:
        lines += ["", "Ablations: the result has none of fuzzy_no_ff / backstepping_eq9."]
    return lines + [""]


def bench_section_v2(folder, source, claims) -> str:
    """The report's section on a bench v2 result, with its leaderboard and figure copied in.

    Parameters
    ----------
    folder : path-like
        The report folder.
    source : path-like
        The bench result folder.
    claims : wmrctl.bench.claims_v2.BenchClaimsV2

    Returns
    -------
    str
        Markdown, headed ``## The claims under equal tuning: bench ...``.
    """
    source, folder = Path(source), Path(folder)
    c = claims
    copies = (("leaderboard.md", LEADERBOARD), (f"ranking-{c.headline}.png", RANKING))
    for name, dest in copies:
        if (source / name).is_file():
            shutil.copyfile(source / name, folder / dest)
    label = {r: f"{markdown(get_controller(r).label)}, `{r}`" for r in (c.proposed, c.baseline)}
    heading = "equal tuning" if c.tuned else "the suite's gains"
    lines = [
        f"\n## The claims under {heading}: bench {markdown(c.suite)} (version "
        f"{markdown(c.suite_version)})",
        "",
        f"*From the bench result {code(source.name)} ({markdown(c.condition)}; "
        f"[leaderboard]({LEADERBOARD})). Every interval resamples the tuning seeds "
        f"({len(c.seeds)}), then the cases of each family. `wmrctl report` does not re-run it.*",
        "",
    ]
    order = [c.headline] + [t for t in c.tracks if t != c.headline]
    for name in order:
        head = " (headline)" if name == c.headline else ""
        lines += [f"### Track {markdown(name)}{head}", ""]
        lines += _track_lines(c, c.tracks[name], label)
    if (source / f"ranking-{c.headline}.png").is_file():
        lines += [f"![bench ranking, track {c.headline}]({RANKING})", ""]
    return "\n".join(lines)
