"""The leaderboard of a bench v2 result in words: the terminal tables and ``leaderboard.md``.

Per track (the headline track first): rank, controller, overall score with its hierarchical
interval, the seed-to-seed spread of the overall score, whether its tunings converged before
the cap (seeds converged / seeds), the tunables that ended at a bound (with the number of seeds),
wins, failures and parameters; then the pairs that are not distinguishable, the gains over the
seeds and the families' ratios. Both take a
:class:`wmrctl.bench.procedure_v2.BenchResultV2`.
"""

from __future__ import annotations

import numpy as np

from .._version import __version__
from ..bench.bootstrap import LEVEL
from ..registry import get_controller
from .bench_leaderboard import _g
from .text import markdown

__all__ = ["bounds_text", "format_leaderboard_v2", "gains_text", "leaderboard_markdown_v2"]


def _tracks(result):
    head = result.suite.headline
    return [head] + [t for t in result.suite.tracks if t is not head]


def bounds_text(result, track, controller) -> str:
    """``ky upper 5/5, kx lower 1/5`` or ``none``: the tunables at a bound over the seeds."""
    flags = result.bound_flags(track, controller)
    n = len(result.seeds)
    parts = [
        f"{k} {side} {count}/{n}"
        for k, sides in flags.items()
        for side, count in sorted(sides.items())
    ]
    return ", ".join(parts) if parts else "none"


def gains_text(result, track, controller) -> str:
    """The gains over the seeds: ``name = median [least, largest] unit``."""
    mine = [result.tuned[(track, controller, s)] for s in result.seeds]
    if not mine[0].parameters:
        return "none"
    values = np.stack([t.values for t in mine])
    out = []
    for j, p in enumerate(mine[0].parameters):
        v = values[:, j]
        text = f"{p.name} = {_g(float(np.median(v)))}"
        if len(v) > 1 and v.min() != v.max():
            text += f" [{_g(float(v.min()))}, {_g(float(v.max()))}]"
        out.append(text + (f" {p.unit}" if p.unit else ""))
    return ", ".join(out)


def _converged(result, track, controller) -> str:
    mine = [result.tuned[(track, controller, s)] for s in result.seeds]
    if not any(t.tuned for t in mine):
        return "not tuned"
    k, n = result.converged(track, controller)
    return f"{'yes' if k == n else 'no'} ({k}/{n})"


def format_leaderboard_v2(result, track, markdown=False) -> str:
    """The ranking table of one track (aligned columns, or a Markdown table).

    Parameters
    ----------
    result : wmrctl.bench.procedure_v2.BenchResultV2
    track : str
    markdown : bool

    Returns
    -------
    str
    """
    board = result.scores.board(track)
    pct = f"{100 * LEVEL:g} %"
    head = ["rank", "controller", "overall", f"{pct} interval", "seed spread (sd; min-max)",
            "converged", "at a bound", "wins", "failures", "params"]  # fmt: skip
    rows = []
    for r in board.itertuples(index=False):
        t = result.tuned[(track, r.controller, result.seeds[0])]
        rows.append(
            [str(r.rank), r.controller, _g(r.overall), f"[{_g(r.overall_lo)}, {_g(r.overall_hi)}]",
             f"{_g(r.seed_sd, 2)}; {_g(r.seed_min)}-{_g(r.seed_max)}",
             _converged(result, track, r.controller), bounds_text(result, track, r.controller),
             f"{r.wins}/{r.families}", f"{r.failures}/{r.runs}", str(len(t.parameters))]
        )  # fmt: skip
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(out)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True))  # noqa: E731
    return "\n".join([fmt(head), *(fmt(r) for r in rows)])


def _pairs_text(result, track) -> str:
    same = result.scores.indistinguishable(track)
    if not same:
        return "Every pair of controllers is distinguishable (no pairwise interval contains 1)."
    return (
        "**Not distinguishable** (the hierarchical interval of the ratio of their overall "
        "scores contains 1): "
        + "; ".join(f"{a} and {b} ({_g(lo)} to {_g(hi)})" for a, b, lo, hi in same)
        + "."
    )


def leaderboard_markdown_v2(result) -> str:
    """The text of ``leaderboard.md`` of a :class:`~wmrctl.bench.procedure_v2.BenchResultV2`."""
    suite = result.suite
    s = result.settings
    obj = result.objective
    seeds = ", ".join(str(k) for k in result.seeds)
    lines = [
        f"# Leaderboard: suite {markdown(suite.name)}, version {markdown(suite.version)}",
        "",
        markdown(suite.description),
        "",
    ]
    if s["tune"]:
        caps = sorted(set(s["budgets"].values()))
        lines += [
            f"On each track every controller was tuned on the track's training family by "
            f"differential evolution, once per optimiser seed ({seeds}), with the same "
            f"objective, {markdown(obj.text())}, population {s['population']} and a cap of "
            f"{'/'.join(str(c) for c in caps)} candidate evaluations (per controller in "
            "`bench.toml`); *converged*: tunings that met the suite's convergence criterion "
            "before the cap. *at a bound*: tunables that ended within 2 % of the search range "
            "from a bound (seeds flagged / seeds).",
        ]
    else:
        lines += ["No tuning (`--no-tune`): every controller ran with the suite's gains."]
    lines += [
        "",
        "Each seed's gains were scored on the track's held-out families (the same cases for "
        "every controller and seed). A family's score is the mean of the tuning objective J "
        "over its cases and seeds (a diverged run counts with its penalty); *overall* is the "
        "geometric mean over the families of the score divided by the family's best. "
        f"Intervals: {100 * LEVEL:g} % percentile intervals of a hierarchical paired bootstrap "
        f"({s['bootstrap']} resamples, seed {s['bootstrap_seed']}): the tuning seeds, then the "
        "cases of each family, the same draws for every controller. *seed spread*: the overall "
        "score of each seed's gains alone (standard deviation; least and largest).",
        "",
    ]
    for t in _tracks(result):
        lines += [
            f"## Track {markdown(t.name)}" + (" (headline)" if t is suite.headline else ""),
            "",
            markdown(t.description),
            "",
            format_leaderboard_v2(result, t.name, markdown=True),
            "",
            _pairs_text(result, t.name),
            "",
        ]
        skipped = [(f, why) for (tr, f), why in result.skipped.items() if tr == t.name]
        lines += [f"**Skipped family** {markdown(f)}: {markdown(why)}." for f, why in skipped]
        if skipped:
            lines.append("")
        lines += ["| controller | gains over the seeds: median [least, largest] |", "|---|---|"]
        lines += [f"| {c} | {gains_text(result, t.name, c)} |" for c in result.controllers]
        fam = result.scores.families
        fam = fam[fam["track"] == t.name]
        order = list(result.scores.board(t.name)["controller"])
        lines += ["", "| family | " + " | ".join(order) + " |", "|---|" + "---|" * len(order)]
        for f in result.families[t.name]:
            cells = []
            for c in order:
                row = fam[(fam["family"] == f) & (fam["controller"] == c)].iloc[0]
                text = (f"{_g(row['ratio'], 3)} [{_g(row['ratio_lo'], 3)}, "
                        f"{_g(row['ratio_hi'], 3)}]")  # fmt: skip
                if row["diverged"]:
                    text += f", {int(row['diverged'])} div"
                cells.append(f"**{text}**" if row["best"] else text)
            lines.append(f"| {markdown(f)} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "| family | description |",
            "|---|---|",
            *(
                f"| {markdown(f.name)} | {markdown(f.description)} |"
                for f in (t.training, *t.families)
            ),  # fmt: skip
            "",
        ]
    lines += [
        "## Versions",
        "",
        f"wmrctl {__version__}; suite {markdown(suite.name)} version {markdown(suite.version)}; "
        "controllers: "
        + ", ".join(f"{c} {get_controller(c).version}" for c in result.controllers)
        + ". Per tuning: `tuning.csv` (converged, why it stopped, evaluations, bound flags), "
        "`history/TRACK/CONTROLLER-seedK.csv` (per generation: best, median, spread) and "
        "`tuned/TRACK/CONTROLLER-seedK.toml`.",
        "",
    ]
    return "\n".join(lines)
