"""The files of a bench result, its manifest, and the comparison of two results.

:func:`write_bench` writes into an (empty, staged) folder:

* ``leaderboard.md``: the ranking in words and tables (rank, controller, overall score with its
  interval, wins, failures, tuned parameters with values and units), which pairs are not
  distinguishable, the families (ratio per controller), skipped families and the versions;
* ``leaderboard.csv``: one row per controller, ranked; ``families.csv``: one row per (family,
  controller), every score and its interval; ``runs.csv``: every scored run;
* ``tuned/<controller>.toml``: the training scenario with the controller's gains as scored;
* ``ranking.png``: the families × controllers heat map of the ratio and the overall scores with
  their intervals;
* ``suite.toml``: the suite file as run (``--suite`` takes it back);
* ``bench.toml``: the manifest (suite name and version, wmrctl version, every controller's code
  version, the options), read by :func:`compare_manifests`.

Nothing in them depends on the time, the machine's speed or the execution backend: the same
inputs give the same bytes (timings go to the terminal only).
"""

from __future__ import annotations

import json
import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np

from .._version import __version__
from ..analysis.tuning import Objective
from ..registry import get_controller
from ..reporting.text import markdown
from .bootstrap import LEVEL

__all__ = [
    "IncomparableError",
    "compare_manifests",
    "format_leaderboard",
    "manifest",
    "ranking_figure",
    "read_manifest",
    "write_bench",
]

MANIFEST = "bench.toml"
#: Version of the manifest's layout.
MANIFEST_FORMAT = 1
_FLOAT_FORMAT = "%.12g"


class IncomparableError(ValueError):
    """Two bench results that cannot be compared (one line saying why)."""


def _q(text) -> str:
    # A JSON string is a valid TOML basic string.
    return json.dumps(str(text), ensure_ascii=False)


def manifest(result) -> dict:
    """The manifest of a result as a dict (what ``bench.toml`` holds)."""
    import numpy
    import scipy

    s = result.settings
    return {
        "bench": {
            "format": MANIFEST_FORMAT,
            "suite": result.suite.name,
            "suite_version": result.suite.version,
            "wmrctl_version": __version__,
            "controllers": list(result.controllers),
            "families": list(result.families),
            "skipped": list(result.skipped),
            **s,
        },
        "environment": {"numpy": numpy.__version__, "scipy": scipy.__version__},
        "controllers": {
            c: {
                "version": str(get_controller(c).version),
                "tuned": bool(result.tuned[c].tuned),
                "parameters": len(result.tuned[c].parameters),
            }
            for c in result.controllers
        },
    }


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return _q(v)


def manifest_toml(data) -> str:
    """``bench.toml`` text of a :func:`manifest` dict."""
    lines = ["# Manifest of a wmrctl bench result (wmrctl/bench/output.py)."]
    for table in ("bench", "environment"):
        lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in data[table].items()]
    for name, values in data["controllers"].items():
        lines += ["", f"[controllers.{_q(name)}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def read_manifest(where) -> dict:
    """The manifest of a result folder (or of a ``bench.toml`` file)."""
    path = Path(where)
    if path.is_dir():
        path = path / MANIFEST
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise IncomparableError(
            f"{path}: cannot read the manifest: {exc.strerror or exc}"
        ) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise IncomparableError(f"{path}: not a bench manifest: {exc}") from None


def compare_manifests(a, b) -> tuple[str, ...]:
    """Check that two bench results can be compared; return the controllers they share.

    Comparable: the same suite name and version, the same procedure (budget, population, seed
    of the optimiser, tuned or not, objective weights) and, for every controller both ran, the
    same code version (``Controller.version``).

    Parameters
    ----------
    a, b : dict or path
        Manifests (:func:`manifest`) or result folders / ``bench.toml`` files.

    Raises
    ------
    IncomparableError
        One line naming the first difference.
    """
    a = a if isinstance(a, dict) else read_manifest(a)
    b = b if isinstance(b, dict) else read_manifest(b)
    try:
        ba, bb = a["bench"], b["bench"]
        if ba["suite"] != bb["suite"]:
            raise IncomparableError(f"different suites: {ba['suite']} and {bb['suite']}")
        if ba["suite_version"] != bb["suite_version"]:
            raise IncomparableError(
                f"suite {ba['suite']}: version {ba['suite_version']} and version "
                f"{bb['suite_version']} are different suites"
            )
        for key in ("budget", "population", "tune", "effort_weight", "limit_weight"):
            if ba[key] != bb[key]:
                raise IncomparableError(
                    f"different procedures: {key} = {ba[key]!r} and {bb[key]!r}"
                )
        shared = tuple(c for c in ba["controllers"] if c in bb["controllers"])
        for c in shared:
            va, vb = a["controllers"][c]["version"], b["controllers"][c]["version"]
            if va != vb:
                raise IncomparableError(
                    f"controller {c}: code version {va} and version {vb} are different controllers"
                )
    except KeyError as exc:
        raise IncomparableError(f"not a bench manifest: no {exc}") from None
    return shared


# ----------------------------------------------------------------------------------------------
# The leaderboard


def _g(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "∞"
    return f"{v:.{digits}g}"


def _params_text(tuned) -> str:
    if not tuned.parameters:
        return "none"
    return ", ".join(
        f"{p.name} = {_g(float(v))}" + (f" {p.unit}" if p.unit else "")
        for p, v in zip(tuned.parameters, tuned.values, strict=True)
    )


def format_leaderboard(result, markdown=False) -> str:
    """The ranking table (for the terminal, or a Markdown table for ``leaderboard.md``)."""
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


def _leaderboard_md(result) -> str:
    s = result.settings
    suite = result.suite
    sc = result.scores
    train = suite.training
    obj = Objective(s["effort_weight"], s["limit_weight"])
    n_fam = len(result.families)
    cases = sorted({suite.family(f).runs for f in result.families})
    case_text = "/".join(str(c) for c in cases)
    lines = [
        f"# Leaderboard: suite {markdown(suite.name)}, version {markdown(suite.version)}",
        "",
        markdown(suite.description),
        "",
    ]
    if s["tune"]:
        lines += [
            f"Every controller was tuned on the training family ({markdown(train.description)}; "
            f"{train.runs} Monte Carlo cases, seed {train.seed}) by differential evolution with "
            f"the same objective, {obj.text()}, the same budget of **{s['budget']} candidate "
            f"evaluations**, {s['population']} per generation, and the same optimiser seed "
            f"{s['seed']}, whatever its number of parameters (column *params*).",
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
        "tuning objective J (a diverged run counts with its divergence penalty); *overall* is "
        "the geometric mean over the families of each controller's score divided by the best "
        f"score of that family (1 = best everywhere). Intervals: {100 * LEVEL:g} % percentile "
        f"intervals of a paired bootstrap over the cases of each family ({s['bootstrap']} "
        f"resamples, seed {s['seed']}). *wins*: families where the controller has the best "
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
        lines.append(f"| {c} | {_params_text(t)}{note} |")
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


def ranking_title(result, n_controllers, n_families) -> str:
    """The ranking figure's title. The suite's version is spelled out: a suite name may end in
    a version of its own (``wmr-track-v1``), and "wmr-track-v1 v1" read as a stutter."""
    s = result.settings
    how = f"tuned with budget {s['budget']} each" if s["tune"] else "not tuned (--no-tune)"
    return (
        f"wmrctl bench: suite {result.suite.name} (version {result.suite.version}), "
        f"{n_controllers} controllers {how}, {n_families} held-out families"
    )


def ranking_figure(result):
    """Families × controllers heat map of the ratio, and the overall scores with intervals."""
    from matplotlib.colors import LogNorm

    from ..reporting import plots

    sc = result.scores
    order = list(sc.overall["controller"])
    fams = list(result.families)
    fam = sc.families.set_index(["family", "controller"])
    R = np.array([[fam.loc[(f, c), "ratio"] for c in order] for f in fams], dtype=float)
    width = max(8.0, 1.2 * len(order) + 5.0)
    fig, (ax, ax2) = plots.subplots(
        1, 2, figsize=(width, 1.0 + 0.42 * max(len(fams), 6)),
        gridspec_kw={"width_ratios": [max(len(order), 2), 3]},
    )  # fmt: skip
    finite = R[np.isfinite(R)]
    top = max(2.0, float(finite.max()) if finite.size else 2.0)
    shown = np.where(np.isfinite(R), R, top)
    im = ax.imshow(shown, cmap=plots.get_cmap("viridis_r"), norm=LogNorm(1.0, top),
                   aspect="auto")  # fmt: skip
    for i in range(len(fams)):
        for j in range(len(order)):
            v = R[i, j]
            dark = shown[i, j] > top**0.5
            ax.text(j, i, "∞" if not np.isfinite(v) else f"{v:.2f}", ha="center", va="center",
                    fontsize=7, color="white" if dark else "black")  # fmt: skip
    ax.set_xticks(range(len(order)), order, rotation=30, ha="right", rotation_mode="anchor")
    ax.set_yticks(range(len(fams)), [plots.text(f) for f in fams])
    ax.set_xlabel("controller (ranked)")
    ax.set_ylabel("held-out family")
    ax.set_title("family score / best of the family [–]", fontsize=10)
    cb = fig.colorbar(im, ax=ax, shrink=0.8)
    cb.set_label("ratio [–] (log scale)")
    # Round, plain labels at 1, 2, 5, 10, ... (matplotlib labelled 1 and 10 only).
    plots.log_ticks(cb.ax.yaxis, 1.0, top)
    y = np.arange(len(order))
    board = sc.overall
    for k, r in enumerate(board.itertuples(index=False)):
        color = plots.style(r.controller).get("color", "k")
        ax2.errorbar(r.overall, k, xerr=[[r.overall - r.overall_lo], [r.overall_hi - r.overall]],
                     fmt="o", color=color, capsize=3)  # fmt: skip
    ax2.axvline(1.0, color="0.5", linestyle=":", linewidth=1)
    ax2.set_yticks(y, order)
    ax2.invert_yaxis()
    ax2.set_xlabel(f"overall score [–]\n(geometric mean of the ratios;\nbar: {100 * LEVEL:g} % "
                   "bootstrap interval)")  # fmt: skip
    ax2.set_title("overall (1 = best on every family)", fontsize=10)
    ax2.grid(True, axis="x", alpha=0.3)
    # The suite's name is the user's text: drawn literally, never as mathtext.
    # Wrapped to the figure's width (about 11 characters an inch at 11 pt): a bench of two
    # controllers is 8 inches wide and its one-line title ran off both sides.
    title = textwrap.fill(ranking_title(result, len(order), len(fams)), width=int(11 * width))
    fig.suptitle(plots.text(title), fontsize=11)
    return fig


def write_bench(result, folder) -> None:
    """Write every file of a bench result into ``folder`` (see the module docstring)."""
    from ..reporting import plots
    from ..scenario import scenario_to_toml

    folder = Path(folder)
    sc = result.scores
    (folder / "leaderboard.md").write_text(_leaderboard_md(result), encoding="utf-8")
    board = sc.overall.copy()
    board["parameters"] = [len(result.tuned[c].parameters) for c in board["controller"]]
    board["tuned"] = [result.tuned[c].tuned for c in board["controller"]]
    board["gains"] = [_params_text(result.tuned[c]) for c in board["controller"]]
    board["version"] = [str(get_controller(c).version) for c in board["controller"]]
    board.to_csv(folder / "leaderboard.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.families.to_csv(folder / "families.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.pairs.to_csv(folder / "pairs.csv", index=False, float_format=_FLOAT_FORMAT)
    result.runs.to_csv(folder / "runs.csv", index=False, float_format=_FLOAT_FORMAT)
    (folder / "tuned").mkdir()
    for c in result.controllers:
        t = result.tuned[c]
        (folder / "tuned" / f"{c}.toml").write_text(
            t.header + scenario_to_toml(t.scenario), encoding="utf-8"
        )
    if result.families:
        plots.save(ranking_figure(result), folder / "ranking.png")
    (folder / "suite.toml").write_text(result.suite.text, encoding="utf-8")
    (folder / MANIFEST).write_text(manifest_toml(manifest(result)), encoding="utf-8")
