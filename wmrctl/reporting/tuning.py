"""Tuning presentation: the printed result, the convergence figure and the files of a tuning.

The computation is :func:`wmrctl.analysis.tuning.tune`, which returns a
:class:`wmrctl.analysis.tuning.TuningResult` and neither draws nor writes. This module takes it:

* :func:`format_tuning`: what ``wmrctl tune`` prints (the objective before and after, the
  values with their bounds);
* :func:`convergence_figure`: the objective of every candidate and the best so far;
* :func:`write_tuning`: ``tuned.toml`` (the tuned scenario after the comment header of
  :func:`wmrctl.analysis.tuning.header`), ``history.csv`` and ``convergence.png``; for a
  tuning with an option of issue 20 (convergence, ``"auto"`` population, ``tunables``,
  ``bounds``: :attr:`wmrctl.analysis.tuning.TuningResult.extended`) also ``generations.csv``,
  one row per generation (best, median, spread, ...: ``history.csv`` stays one row per
  candidate, so that the files of a default tuning are the same bytes as before);
* :func:`write_seeds`: the tunings of several optimiser seeds, one folder each, and
  ``seeds.csv`` (the best objective per seed and whether it converged).
"""

from __future__ import annotations

import numpy as np

from ..analysis.objective import objective_from_settings
from ..analysis.tuning import TuningResult, bound_text, header, stop_text
from ..scenario import scenario_to_toml

__all__ = [
    "VIEW_FACTOR",
    "convergence_figure",
    "format_tuning",
    "write_seeds",
    "write_tuning",
    "written_files",
]

_FLOAT_FORMAT = "%.12g"


def _plural(n, word):
    return f"{n} {word}" + ("" if n == 1 else "s")


def format_tuning(result) -> str:
    """A few printable lines: the objective before and after, the values with their bounds.

    Parameters
    ----------
    result : wmrctl.analysis.tuning.TuningResult
        A finished tuning (:func:`wmrctl.analysis.tuning.tune`).

    Returns
    -------
    str
        What ``wmrctl tune`` prints.
    """
    s = result.settings
    if result.extended:
        # A convergence rule may stop before the budget: the candidates run and the cap.
        ran = len(result.generations) - 1 if len(result.generations) else s["generations"]
        counted = (
            f"{len(result.history)} candidates of a cap of {s['budget']} "
            f"({s['population']} per generation, {_plural(ran, 'generation')} "
        )
    else:
        counted = (
            f"{s['budget']} candidates "
            f"({s['population']} per generation, {_plural(s['generations'], 'generation')} "
        )
    lines = [
        f"tuned {result.controller} on {result.base.name}: {counted}"
        f"after the initial population), seed {s['seed']}; training set "
        f"{_plural(s['training_runs'], 'case')} "
        f"(seed {s['training_seed']}), {result.base.simulation.duration:g} s each",
        f"objective: {objective_from_settings(s).text()}",
        f"start {result.start_objective:.6g} -> best {result.best_objective:.6g} "
        f"({100 * (1 - result.best_objective / result.start_objective):.1f} % lower)",
        f"{'parameter':<14}{'unit':<7}{'start':>10}{'tuned':>10}   bounds",
    ]
    extended = result.extended
    for p, a, b in zip(result.parameters, result.start, result.best, strict=True):
        scale = "log" if p.log else "lin"
        flag = result.at_bound.get(p.name) if extended else None
        lines.append(
            f"{p.name:<14}{p.unit:<7}{a:>10.4g}{b:>10.4g}   [{p.lower:g}, {p.upper:g}] {scale}"
            + (f"  AT {flag.upper()} BOUND" if flag else "")
        )
    if extended:
        lines += [stop_text(result), bound_text(result)]
    return "\n".join(lines)


#: The convergence figure's objective axis stops at this factor times the largest start
#: objective (:func:`convergence_figure`).
VIEW_FACTOR = 20.0


def convergence_figure(results):
    """Objective of every evaluated candidate and the best so far, against evaluations.

    Parameters
    ----------
    results : TuningResult or list of TuningResult
        One tuning, or several (e.g. several controllers on the same budget) on one axes; each
        is drawn with its controller's label and colour (:func:`wmrctl.reporting.plots.style`).
        The legend is below the axes, one row per controller, so that it covers no candidate.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.ticker import MaxNLocator

    from . import plots

    results = [results] if isinstance(results, TuningResult) else list(results)
    fig, ax = plots.subplots(figsize=(7.5, 4.9 + 0.22 * len(results)))
    # One legend row per controller: matplotlib fills a legend column by column, so the
    # entries go in by kind (candidates, bests, starts), each kind a column.
    kinds = ([], [], [])
    for r in results:
        h = r.history
        name = plots.label(r.controller)
        style = plots.style(r.controller)
        color = style["color"]
        (cand,) = ax.semilogy(h["evaluation"], h["objective"], ".", color=color, alpha=0.3,
                              markersize=4)  # fmt: skip
        (best,) = ax.semilogy(h["evaluation"], h["best_so_far"], color=color,
                              linestyle=style.get("linestyle", "-"), linewidth=1.8)  # fmt: skip
        start = ax.axhline(r.start_objective, color=color, linestyle=":", linewidth=1.2)
        kinds[0].append((cand, f"{name}: candidate"))
        kinds[1].append((best, f"best so far, {r.best_objective:.4g}"))
        kinds[2].append((start, f"start (scenario's gains), {r.start_objective:.4g}"))
    handles, labels = zip(*(entry for kind in kinds for entry in kind), strict=True)
    # A few wild candidates (J up to 1e5 where the bests are near 10) would squeeze every
    # best-so-far curve into one band: the axis stops at 20 times the largest start, and the
    # candidates above it are counted in the title.
    top = VIEW_FACTOR * max(max(r.start_objective, r.best_objective) for r in results)
    objectives = np.concatenate([r.history["objective"].to_numpy(dtype=float) for r in results])
    finite = objectives[np.isfinite(objectives)]
    above = int(np.sum(finite > top))
    not_finite = int(objectives.size - finite.size)
    if finite.size and finite.max() <= top:
        top = None
    bottom = 0.7 * min(r.best_objective for r in results)
    ax.set_ylim(bottom if np.isfinite(bottom) and bottom > 0 else None,
                top * 1.25 if top is not None else None)  # fmt: skip
    # Round labels (1, 2, 5 × 10ⁿ) where the range is under three decades: matplotlib
    # labelled one or two powers of ten.
    plots.log_ticks(ax.yaxis, *ax.get_ylim())
    hidden = []
    if above:
        hidden.append(f"{_plural(above, 'candidate')} above J = {top * 1.25:.3g} not shown, "
                      f"the largest {finite.max():.3g}")  # fmt: skip
    if not_finite:
        hidden.append(f"{_plural(not_finite, 'candidate')} with J not finite not shown")
    s = results[0].settings
    pop = s["population"]
    for g in range(1, s["generations"] + 1):
        ax.axvline(g * pop - 0.5, color="0.88", linewidth=0.5, zorder=0)
    # Candidates are counted: whole numbers only on the axis.
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    generations = (
        f"generations of {pop}: thin vertical lines"
        if s["generations"]
        else f"one initial population of {pop}"
    )
    ax.set_xlabel(f"candidates evaluated [–] ({generations})")
    ax.set_ylabel("training objective J [m·s²] (log scale)")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    # Below the axes, one row of three entries per controller: inside, the legend covered the
    # candidates of the first generations (they scatter over the whole height).
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=7, frameon=False)
    which = (
        f"the {plots.label(results[0].controller)} controller"
        if len(results) == 1
        else f"{'both' if len(results) == 2 else len(results)} controllers "
        "(same objective, budget and training set)"
    )
    ax.set_title(
        f"Tuning of {which}\nbudget {s['budget']}, seed {s['seed']}, "
        f"{_plural(s['training_runs'], 'training case')} (seed {s['training_seed']}) of "
        f"{plots.text(results[0].base.name)}" + ("".join(f"\n({h})" for h in hidden)),
        fontsize=10,
    )
    return fig


def write_tuning(result, folder) -> None:
    """Write ``tuned.toml``, ``history.csv`` and ``convergence.png`` into ``folder``.

    Parameters
    ----------
    result : wmrctl.analysis.tuning.TuningResult
        A finished tuning (:func:`wmrctl.analysis.tuning.tune`).
    folder : str or pathlib.Path
        An empty folder, e.g. the one of :func:`wmrctl.output.staged_folder`.
    """
    from pathlib import Path

    from . import plots

    folder = Path(folder)
    text = header(result) + scenario_to_toml(result.scenario)
    (folder / "tuned.toml").write_text(text, encoding="utf-8")
    result.history.to_csv(folder / "history.csv", index=False, float_format=_FLOAT_FORMAT)
    if result.extended:
        result.generations.to_csv(
            folder / "generations.csv", index=False, float_format=_FLOAT_FORMAT
        )
    plots.save(convergence_figure(result), folder / "convergence.png")


def written_files(result) -> tuple[str, ...]:
    """The names of the files :func:`write_tuning` writes for ``result``."""
    extra = ("generations.csv",) if result.extended else ()
    return ("tuned.toml", "history.csv", *extra, "convergence.png")


def write_seeds(results, folder) -> None:
    """Write each tuning of :func:`wmrctl.analysis.tuning_seeds.tune_seeds` into
    ``folder/seed_<seed>/`` (:func:`write_tuning`) and ``folder/seeds.csv``.

    Parameters
    ----------
    results : sequence of wmrctl.analysis.tuning.TuningResult
        One controller's tunings under several optimiser seeds.
    folder : str or pathlib.Path
        An empty folder.

    Notes
    -----
    ``seeds.csv`` has one row per seed: ``seed``, ``start``, ``best`` (training objectives),
    ``converged``, ``stop_reason``, ``generations`` (run, after the initial population),
    ``evaluations``, ``at_bound`` (``name:side`` items separated by spaces) and the tuned
    values, one column per parameter.
    """
    from pathlib import Path

    import pandas as pd

    folder = Path(folder)
    rows = []
    for r in results:
        seed = int(r.settings["seed"])
        sub = folder / f"seed_{seed}"
        sub.mkdir()
        write_tuning(r, sub)
        g = r.generations
        rows.append(
            {
                "seed": seed,
                "start": r.start_objective,
                "best": r.best_objective,
                "converged": bool(r.converged),
                "stop_reason": r.stop_reason,
                "generations": int(g["generation"].iloc[-1]) if len(g) else 0,
                "evaluations": len(r.history),
                "at_bound": " ".join(f"{k}:{v}" for k, v in r.at_bound.items()),
                **{p.name: float(v) for p, v in zip(r.parameters, r.best, strict=True)},
            }
        )
    pd.DataFrame(rows).to_csv(folder / "seeds.csv", index=False, float_format=_FLOAT_FORMAT)
