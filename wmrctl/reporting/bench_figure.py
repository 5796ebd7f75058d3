"""The ranking figure of a bench result (``ranking.png``).

The families × controllers heat map of each controller's family score over the family's best,
beside the overall scores with their bootstrap intervals; it takes a
:class:`wmrctl.bench.procedure.BenchResult`.
"""

from __future__ import annotations

import textwrap

import numpy as np

from ..bench.bootstrap import LEVEL
from . import plots

__all__ = ["ranking_figure", "ranking_title"]


def ranking_title(result, n_controllers, n_families) -> str:
    """The ranking figure's title. The suite's version is spelled out: a suite name may end in
    a version of its own (``wmr-track-v1``), and "wmr-track-v1 v1" read as a stutter."""
    s = result.settings
    # A v2 result states each controller's own cap (str); v1 one budget for all (int).
    each = s.budget if isinstance(s.budget, str) else f"budget {s.budget} each"
    how = f"tuned with {each}" if s.tune else "not tuned (--no-tune)"
    return (
        f"wmrctl bench: suite {result.suite.name} (version {result.suite.version}), "
        f"{n_controllers} controllers {how}, {n_families} held-out families"
    )


def ranking_figure(result):
    """Families × controllers heat map of the ratio, and the overall scores with intervals.

    Parameters
    ----------
    result : wmrctl.bench.procedure.BenchResult
        With at least one held-out family.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import LogNorm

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
