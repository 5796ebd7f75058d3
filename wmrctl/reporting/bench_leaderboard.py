"""The leaderboard of a bench result in words: the terminal table and ``leaderboard.md``.

:func:`format_leaderboard` is the ranking table (rank, controller, overall score with its
interval, wins, failures, number of parameters), for the terminal or as Markdown;
:func:`leaderboard_markdown` the whole ``leaderboard.md`` (the procedure in words, the ranking,
which pairs are not distinguishable, skipped families, the gains scored, the families' ratios
per controller and the versions). Both take a :class:`wmrctl.bench.procedure.BenchResult`.
"""

from __future__ import annotations

import math

from .._version import __version__
from ..analysis.objective import Objective, objective_from_settings
from ..bench.bootstrap import LEVEL
from ..registry import get_controller
from .text import markdown

__all__ = ["format_leaderboard", "leaderboard_markdown", "params_text"]


def _g(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞"
    return f"{v:.{digits}g}"


def params_text(tuned) -> str:
    """A controller's scored gains with their units (``none`` without tunables)."""
    if not tuned.parameters:
        return "none"
    return ", ".join(
        f"{p.name} = {_g(float(v))}" + (f" {p.unit}" if p.unit else "")
        for p, v in zip(tuned.parameters, tuned.values, strict=True)
    )


def format_leaderboard(result, markdown=False) -> str:
    """The ranking table (for the terminal, or a Markdown table for ``leaderboard.md``).

    Parameters
    ----------
    result : wmrctl.bench.procedure.BenchResult
    markdown : bool
        A Markdown table instead of aligned columns.

    Returns
    -------
    str
    """
    board = result.scores.overall
    pct = f"{100 * LEVEL:g} %"
    head = ["rank", "controller", "overall", f"{pct} interval", "wins", "failures", "params"]
    rows = []
    for r in board.itertuples(index=False):
        t = result.tuned[r.controller]
        rows.append(
            [str(r.rank), r.controller, _g(r.overall), f"[{_g(r.overall_lo)}, {_g(r.overall_hi)}]",
             f"{r.wins}/{r.families}", f"{r.failures}/{r.runs}",
             f"{len(t.parameters)}" + ("" if t.tuned else " (not tuned)")]
        )  # fmt: skip
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(out)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True))  # noqa: E731
    return "\n".join([fmt(head), *(fmt(r) for r in rows)])


def leaderboard_markdown(result) -> str:
    """The text of ``leaderboard.md`` for a :class:`wmrctl.bench.procedure.BenchResult`."""
    s = result.settings
    suite = result.suite
    sc = result.scores
    train = suite.training
    obj = objective_from_settings(s.as_dict())
    # v1's text is unchanged; v2 states its objective where the score is defined (also untuned).
    scored_by = "" if type(obj) is Objective else f", {obj.text()}"
    n_fam = len(result.families)
    cases = sorted({suite.family(f).runs for f in result.families})
    case_text = "/".join(str(c) for c in cases)
    lines = [
        f"# Leaderboard: suite {markdown(suite.name)}, version {markdown(suite.version)}",
        "",
        markdown(suite.description),
        "",
    ]
    if s.tune:
        lines += [
            f"Every controller was tuned on the training family ({markdown(train.description)}; "
            f"{train.runs} Monte Carlo cases, seed {train.seed}) by differential evolution with "
            f"the same objective, {obj.text()}, the same budget of **{s.budget} candidate "
            f"evaluations**, {s.population} per generation, and the same optimiser seed "
            f"{s.seed}, whatever its number of parameters (column *params*).",
        ]
    else:
        lines += [
            "No tuning (`--no-tune`): every controller ran with the gains the suite's scenarios "
            "give (the controllers' defaults where the suite sets none).",
        ]
    lines += [
        "",
        f"Then it was scored on {n_fam} held-out families of {case_text} cases each (the same "
        "cases for every controller). The score of a family is the mean over its cases of the "
        f"tuning objective J{scored_by} (a diverged run counts with its divergence penalty); "
        "*overall* is "
        "the geometric mean over the families of each controller's score divided by the best "
        f"score of that family (1 = best everywhere). Intervals: {100 * LEVEL:g} % percentile "
        f"intervals of a paired bootstrap over the cases of each family ({s.bootstrap} "
        f"resamples, seed {s.seed}). *wins*: families where the controller has the best "
        "score; *failures*: its scored runs that are no result (diverged, or unstable or "
        "inaccurate by the checks of `wmrctl simulate`).",
        "",
        format_leaderboard(result, markdown=True),
        "",
    ]
    same = sc.indistinguishable()
    if same:
        lines.append(
            "**Not distinguishable** (the interval of the ratio of their overall scores "
            "contains 1): "
            + "; ".join(f"{a} and {b} ({_g(lo)} to {_g(hi)})" for a, b, lo, hi in same)
            + "."
        )
    else:
        lines.append(
            "Every pair of controllers is distinguishable (no pairwise interval contains 1)."
        )
    if result.skipped:
        lines += [""] + [
            f"**Skipped family** {markdown(f)}: {markdown(why)}."
            for f, why in result.skipped.items()
        ]
    lines += ["", "## Gains scored", "", "| controller | parameters |", "|---|---|"]
    for c in result.controllers:
        t = result.tuned[c]
        note = "" if t.tuned else " (as given, not tuned)"
        if t.tuned:
            note = f" (training J {_g(t.start_objective)} → {_g(t.best_objective)})"
        lines.append(f"| {c} | {params_text(t)}{note} |")
    lines += ["", "## Families", ""]
    fam = sc.families
    order = list(sc.overall["controller"])
    lines.append("| family | " + " | ".join(order) + " |")
    lines.append("|---|" + "---|" * len(order))
    for f in result.families:
        cells = []
        for c in order:
            row = fam[(fam["family"] == f) & (fam["controller"] == c)].iloc[0]
            text = f"{_g(row['ratio'], 3)} [{_g(row['ratio_lo'], 3)}, {_g(row['ratio_hi'], 3)}]"
            if row["diverged"]:
                text += f", {int(row['diverged'])} div"
            cells.append(f"**{text}**" if row["best"] else text)
        lines.append(f"| {markdown(f)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Ratio of each controller's family score to the family's best (bold: the best), with "
        "its interval and the diverged runs; the scores, their parts, p95 and worst cases are "
        "in `families.csv`, every run in `runs.csv`.",
        "",
        "| family | description |",
        "|---|---|",
    ]
    lines += [
        f"| {markdown(f.name)} | {markdown(f.description)} |"
        for f in (suite.training, *suite.families)
    ]
    lines += [
        "",
        "## Versions",
        "",
        f"wmrctl {__version__}; suite {markdown(suite.name)} version {markdown(suite.version)}; "
        "controllers: "
        + ", ".join(f"{c} {get_controller(c).version}" for c in result.controllers)
        + ". Two results compare only for the same suite version and controller versions "
        "(`wmrctl.bench.compare_manifests`).",
        "",
    ]
    return "\n".join(lines)
