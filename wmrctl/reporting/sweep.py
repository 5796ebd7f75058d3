"""Sweep presentation: the robustness maps, the printed summary and the files of a sweep.

The computation is :func:`wmrctl.analysis.sweep.run_sweep`, which returns a
:class:`wmrctl.analysis.sweep.Sweep` and neither draws nor writes. This module takes it:

* :func:`map_figure` / :func:`map_panels`: the heat map of one metric, one panel per
  controller (and per value of a third grid), on one colour scale (:func:`shared_norm`);
* :func:`format_sweep`: the printed summary (grids, batches, divergences);
* :func:`write_sweep`: ``points.csv``, ``summary.csv``, ``map_<metric>.png`` per chosen metric
  and ``scenario.toml``. The files depend on the sweep only, not on the executor.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..analysis.sweep import DERIVED_METRICS, check_metrics
from .montecarlo import not_ok_lines

__all__ = [
    "format_sweep",
    "key_unit",
    "map_figure",
    "map_panels",
    "metric_unit",
    "shared_norm",
    "write_sweep",
]

_FLOAT_FORMAT = "%.10g"


def key_unit(scenario, grid) -> str:
    """The unit of a grid's key from the scenario's key metadata ("" when dimensionless)."""
    section, _, name = grid.key.partition(".")
    obj = getattr(scenario, section, None)
    if obj is None or not dataclasses.is_dataclass(obj):
        return ""
    for f in dataclasses.fields(obj):
        if f.name == name:
            unit = f.metadata.get("unit", "")
            parts = [u.strip() for u in unit.split(",")]
            if grid.element is not None and len(parts) > 1:
                return parts[grid.element] if grid.element < len(parts) else ""
            return unit
    return ""


def metric_unit(metric: str) -> str:
    """The unit of a metric of :data:`METRICS` ("-" for a fraction)."""
    if metric in DERIVED_METRICS:
        return DERIVED_METRICS[metric][1]
    if metric == "effort_v":
        return "m²/s"
    if metric == "effort_w":
        return "rad²/s"
    kind, _, signal = metric.partition("_")
    if kind == "rmse" and signal.startswith("ss_"):
        kind, signal = "rmse_ss", signal[3:]
    q = "rad" if signal == "e_theta" else "m"
    return {"iae": f"{q}·s", "ise": f"{q}²·s", "itae": f"{q}·s²", "rmse": q, "maxabs": q,
            "rmse_ss": q, "settle": "s"}[kind]  # fmt: skip


_KINDS = {
    "iae": "IAE", "ise": "ISE", "itae": "ITAE", "rmse": "RMS", "maxabs": "max |·|",
    "rmse_ss": "steady-state RMS", "settle": "settling time",
}  # fmt: skip


def _metric_title(metric):
    if metric in DERIVED_METRICS:
        return DERIVED_METRICS[metric][0]
    if metric.startswith("effort_"):
        return f"control effort ∫{metric[-1]}² dt"
    for kind in ("rmse_ss", "maxabs", "settle", "itae", "iae", "ise", "rmse"):
        if metric.startswith(kind + "_"):
            return f"{_KINDS[kind]} of {metric[len(kind) + 1 :]}"
    return metric


def _axis_label(scenario, grid):
    unit = key_unit(scenario, grid)
    return f"{grid.label} [{unit}]" if unit else f"{grid.label} [-]"


def _log_axis(grid):
    """Draw a grid's axis logarithmic: a ``log:`` grid, or a list of positive values spanning
    a decade or more whose ratios are more even than their differences (``0.01,0.03,0.1,0.3``)."""
    if grid.log:
        return True
    v = np.sort(np.asarray(grid.values, dtype=float))
    if v.size < 3 or v[0] <= 0 or v[-1] / v[0] < 10:
        return False
    d, r = np.diff(v), np.diff(np.log(v))
    return bool(np.std(r) / np.mean(r) < np.std(d) / np.mean(d))


def _edges(grid, log=False):
    """Cell edges of a grid's sorted values: midpoints (geometric ones on a log axis)."""
    v = np.sort(np.asarray(grid.values, dtype=float))
    if log:
        if v.size == 1:
            return np.array([v[0] / 1.5, v[0] * 1.5])
        mid = np.sqrt(v[1:] * v[:-1])
        return np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])
    if v.size == 1:
        half = 0.5 * abs(v[0]) if v[0] != 0 else 0.5
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _cells(sub, gx, gy, column):
    """A (ny, nx) array of ``column`` of ``sub`` on the sorted values of the two grids."""
    xs, ys = np.sort(gx.values), np.sort(gy.values)
    ix = {float(v): k for k, v in enumerate(xs)}
    iy = {float(v): k for k, v in enumerate(ys)}
    out = np.full((len(ys), len(xs)), np.nan)
    for x, y, value in zip(sub[gx.label], sub[gy.label], sub[column], strict=True):
        out[iy[float(y)], ix[float(x)]] = value
    return out


def _value_column(metric):
    return "diverged_fraction" if metric == "diverged" else f"{metric}_mean"


def shared_norm(sweep, metric="rmse_ss_pos"):
    """The one colour scale of a metric's map, shared by every panel: 0 to 1 for ``diverged``;
    else linear over the finite cell means, or logarithmic when they (all > 0) span more than
    a factor of 50."""
    from matplotlib.colors import LogNorm, Normalize

    if metric == "diverged":
        return Normalize(0.0, 1.0)
    v = sweep.summary[_value_column(metric)].to_numpy(float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(v.min()), float(v.max())
    if lo > 0 and hi / lo > 50:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + max(abs(lo), 1.0) * 1e-9)


def _statistic_text(sweep):
    if sweep.sampled:
        return (f"mean over {sweep.seeds} seeds per cell (the runs that did not diverge), "
                f"sampled from [montecarlo]: " + ", ".join(sweep.sampled))  # fmt: skip
    return "one run per cell (no seeds sampled)"


def map_panels(sweep, metric="rmse_ss_pos", norm=None):
    """The heat map of one metric: see :func:`map_figure`.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : numpy.ndarray of Axes, shape (rows, controllers)
        Row r is the r-th value (sorted) of the third grid (one row for two grids), column c
        the c-th controller of ``sweep.controllers``; the axes are in grid units (for callers
        that draw on top, such as ``analyses/stability_map.py``).
    """
    import textwrap

    from matplotlib.colors import ListedColormap, LogNorm
    from matplotlib.patches import Patch

    from . import plots

    check_metrics([metric])
    gx, gy = sweep.grids[0], sweep.grids[1]
    gz = sweep.grids[2] if len(sweep.grids) > 2 else None
    rows = tuple(np.sort(gz.values)) if gz is not None else (None,)
    ncol = len(sweep.controllers)
    nx, ny = len(gx.values), len(gy.values)
    # Panels shrink with more controllers so that six fit on a page-wide figure (~16 in).
    pw = float(min(np.clip(1.2 + 0.3 * nx, 2.6, 4.2), 14.0 / ncol))
    ph = float(np.clip(1.0 + 0.25 * ny, 2.0, 3.4))
    fig, axes = plots.subplots(
        len(rows), ncol, figsize=(pw * ncol + 1.4, ph * len(rows) + 1.6), squeeze=False,
        sharex=True, sharey=True,
    )  # fmt: skip
    norm = shared_norm(sweep, metric) if norm is None else norm
    cmap = plots.get_cmap("Reds" if metric == "diverged" else "viridis").with_extremes(bad="0.85")
    column = _value_column(metric)
    xlog, ylog = _log_axis(gx), _log_axis(gy)
    X, Y = np.meshgrid(_edges(gx, xlog), _edges(gy, ylog))
    mesh = None
    hatched = partly = blank = False
    for r, zv in enumerate(rows):
        for c, name in enumerate(sweep.controllers):
            ax = axes[r, c]
            sub = sweep.summary[sweep.summary["controller"] == name]
            if gz is not None:
                sub = sub[sub[gz.label] == zv]
            value = _cells(sub, gx, gy, column)
            frac = _cells(sub, gx, gy, "diverged_fraction")
            shown = np.where(np.isfinite(value), value, np.nan)
            blank |= bool((~np.isfinite(value) & (frac < 1.0)).any())
            mesh = ax.pcolormesh(X, Y, np.ma.masked_invalid(shown), norm=norm, cmap=cmap)
            # Hatching: one collection per kind (a patch per cell would not scale to 100 x 100).
            every = frac >= 1.0
            some = (frac > 0) & ~every
            if every.any():
                hatched = True
                ax.pcolor(X, Y, np.ma.masked_where(~every, np.ones_like(frac)),
                          cmap=ListedColormap(["0.6"]), hatch="xx", edgecolor="0.25",
                          linewidth=0.0)  # fmt: skip
            if some.any() and metric != "diverged":
                partly = True
                ax.pcolor(X, Y, np.ma.masked_where(~some, np.ones_like(frac)),
                          facecolor="none", hatch="///", edgecolor="white", linewidth=0.0,
                          cmap=ListedColormap(["none"]))  # fmt: skip
            if xlog:
                ax.set_xscale("log")
            if ylog:
                ax.set_yscale("log")
            ax.set_xlim(X[0, 0], X[0, -1])
            ax.set_ylim(Y[0, 0], Y[-1, 0])
            _grid_ticks(ax.xaxis, gx, xlog, X[0, 0], X[0, -1])
            _grid_ticks(ax.yaxis, gy, ylog, Y[0, 0], Y[-1, 0])
            if metric == "diverged" and np.isfinite(frac).any() and np.nanmax(frac) == 0:
                # An all-zero map is one flat colour: say what it means.
                ax.text(0.5, 0.5, "none diverged", transform=ax.transAxes, ha="center",
                        va="center", fontsize=9, color="0.2",
                        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})  # fmt: skip
            ax.tick_params(labelsize=7)
            if nx > 5:
                ax.tick_params(axis="x", labelrotation=45)
            if r == len(rows) - 1:
                ax.set_xlabel(_axis_label(sweep.scenario, gx), fontsize=8)
            if c == 0:
                ax.set_ylabel(_axis_label(sweep.scenario, gy), fontsize=8)
            title = plots.label(name)
            if gz is not None:
                unit = key_unit(sweep.scenario, gz)
                title += f"\n{gz.label} = {zv:.4g}" + (f" {unit}" if unit else "")
            ax.set_title(title, fontsize=8)
    unit = metric_unit(metric)
    bar = fig.colorbar(mesh, ax=axes.ravel().tolist(), shrink=0.9, pad=0.02)
    what = _metric_title(metric)
    # The full name is in the title; the bar says which column of summary.csv it shows.
    # Words on the bar, not the summary.csv column (diverged_fraction, rmse_ss_pos_mean).
    bar_text = "fraction of the runs that diverged" if metric == "diverged" else f"mean {what}"
    bar.set_label("\n".join(textwrap.wrap(f"{bar_text} [{unit}]", 40)), fontsize=8)
    bar.ax.tick_params(labelsize=7)
    if isinstance(norm, LogNorm):
        plots.log_ticks(bar.ax.yaxis, norm.vmin, norm.vmax)
    handles = []
    if hatched:
        handles.append(Patch(facecolor="0.6", hatch="xx", edgecolor="0.25",
                             label="every run diverged"))  # fmt: skip
    if partly:
        handles.append(Patch(facecolor="tab:green", hatch="///", edgecolor="white",
                             label="some runs diverged (mean over the others)"))  # fmt: skip
    if blank:
        handles.append(Patch(facecolor="0.85", label="no finite value (e.g. never settles)"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=7,
                   frameon=False)  # fmt: skip
    stat_text = ("fraction of the runs per cell that diverged" if metric == "diverged"
                 else _statistic_text(sweep))  # fmt: skip
    width = max(40, int(15 * fig.get_figwidth()))
    fig.suptitle(
        "\n".join(textwrap.wrap(
            f"{what} [{unit}] ({metric}), scenario {plots.text(sweep.scenario.name)}", width=width
        ) + textwrap.wrap(stat_text, width=width)),
        fontsize=9,
    )  # fmt: skip
    return fig, axes


def _null_locator():
    from matplotlib.ticker import NullLocator

    return NullLocator()


def _round_values(values) -> bool:
    """Every value has at most two significant digits (0.3, 1, 25, 0.05; not 0.646)."""
    v = np.asarray(values, dtype=float)
    return bool(np.all([float(f"{x:.2g}") == x for x in v]))


def _grid_ticks(axis, grid, log, lo, hi):
    """Ticks of a map's axis: at the grid values when they are few and round (each cell's
    centre then has its label), else at round values (a ``log:0.3:3:4`` grid's 0.646 and
    1.39 read as noise): the 1-2-5 values of a log axis, or a linear axis' own locator."""
    from matplotlib.ticker import MaxNLocator

    from . import plots

    values = np.sort(np.asarray(grid.values, dtype=float))
    if values.size <= 8 and _round_values(values):
        axis.set_ticks(values, [f"{v:g}" for v in values])
        axis.set_minor_locator(_null_locator())
    elif log:
        plots.log_ticks(axis, lo, hi)
    else:
        axis.set_major_locator(MaxNLocator(6, steps=[1, 2, 2.5, 5, 10]))


def map_figure(sweep, metric="rmse_ss_pos", norm=None):
    """The heat map of one metric, one figure for every controller.

    One panel per controller (columns) and, for a third grid, one row of panels per value of
    it; the first grid on x, the second on y, in their units (log axes for ``log:`` grids and
    for lists of positive values spread evenly in log, e.g. ``0.01,0.03,0.1,0.3``),
    cells centred on the grid values. The colour is the cell's mean over the seeds that did
    not diverge (``<metric>_mean`` of ``summary.csv``), or the diverged fraction for
    ``diverged``, on one colour scale for every panel (:func:`shared_norm`, one colour bar).
    Cells where every run diverged are grey and cross-hatched, cells where some did are
    hatched with white lines over their colour.
    """
    return map_panels(sweep, metric, norm)[0]


def write_sweep(sweep, folder) -> None:
    """Write ``points.csv``, ``summary.csv``, ``map_<metric>.png`` for every chosen metric and
    ``scenario.toml``.

    Use an empty folder, e.g. the one of :func:`wmrctl.output.staged_folder`.
    """
    from pathlib import Path

    from ..scenario import scenario_to_toml
    from . import plots

    folder = Path(folder)
    sweep.points.to_csv(folder / "points.csv", index=False, float_format=_FLOAT_FORMAT)
    sweep.summary.to_csv(folder / "summary.csv", index=False, float_format=_FLOAT_FORMAT)
    for m in sweep.metrics:
        plots.save(map_figure(sweep, m), folder / f"map_{m}.png")
    (folder / "scenario.toml").write_text(scenario_to_toml(sweep.scenario), encoding="utf-8")


def format_sweep(sweep) -> str:
    """The printed summary: the grids, the batches, divergences per controller."""
    n_points = int(np.prod([len(g.values) for g in sweep.grids]))
    lines = [
        f"scenario: {sweep.scenario.name}; {n_points} grid points × {sweep.seeds} "
        f"{'seeds' if sweep.seeds > 1 else 'run'} × {len(sweep.controllers)} controllers "
        f"in {sweep.batches} batch(es)",
        "grids: " + "; ".join(f"{g.label} ({len(g.values)} values)" for g in sweep.grids),
        "sampled per seed: " + (", ".join(sweep.sampled) if sweep.sampled else "nothing"),
    ]
    total = n_points * sweep.seeds
    lines.append("diverged: " + ", ".join(f"{c} {n}/{total}" for c, n in sweep.n_diverged.items()))
    lines += not_ok_lines(sweep.status_counts, total)
    return "\n".join(lines)
