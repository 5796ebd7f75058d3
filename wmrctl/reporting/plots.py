"""Figures of simulated runs: one consistent style, any number of registered controllers.

Every figure has a title, labelled axes with units and a legend; functions take
:class:`wmrctl.engines.simulate.SimulationResult` objects and return a
:class:`matplotlib.figure.Figure` (use :func:`save` to write a PNG).

No global state: importing this module selects no backend, and the figures are made with
:func:`figure` / :func:`subplots` (plain ``Figure`` objects with an Agg canvas, never registered
with pyplot), so they neither pop up nor leak in a Jupyter session, whatever its backend, and
nothing depends on the command line having chosen one.

A controller's label and line style come from the registry at call time (``spec.label``,
``spec.style``); a controller that declares no colour gets the next one of a fixed cycle, in
registration order (:func:`style`), so its colour is the same in every figure of a session.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..registry import controllers, get_controller
from .text import figure as text

__all__ = [
    "LABELS",
    "REFERENCE_BAND",
    "ERROR_LABELS",
    "REFERENCE_STYLE",
    "STYLE",
    "commands_figure",
    "error_panel",
    "errors_figure",
    "figure",
    "get_cmap",
    "label",
    "legend_below",
    "legend_entries",
    "legend_in_slot",
    "log_ticks",
    "marker",
    "path_figure",
    "plant_note",
    "save",
    "settling_band",
    "steady_zoom",
    "style",
    "subplots",
    "text",
]

#: The reference's line style (every figure draws the reference alike): black, which no
#: controller uses, finely dashed, and above the robots' lines (it was grey and dashed under
#: them: buried where they track it, and like the dashed LQR and linear lines).
REFERENCE_STYLE = {"color": "k", "linestyle": (0, (3, 1.5)), "linewidth": 1.1, "zorder": 5}
#: A wide light band under a reference path: where the robots' lines cover the path, the band
#: still shows where it runs (and how far off a robot is, against its width).
REFERENCE_BAND = {"color": "0.55", "linewidth": 7.0, "alpha": 0.25, "zorder": 0.5,
                  "solid_capstyle": "round"}  # fmt: skip

# Colours for controllers that declare none: the tab10 colours in a fixed order, skipping those
# a registered controller declares (so a plug-in never takes the blue of the proposed one).
_FALLBACK_COLOURS = (
    "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan",
    "tab:gray", "tab:blue", "tab:red",
)  # fmt: skip
# Line styles cycled once the colours run out (a 12th controller is still distinguishable).
_FALLBACK_DASHES = ("-", (0, (5, 1.5)), (0, (1, 1.2)), (0, (6, 1.5, 1, 1.5)))
# Scatter markers in registration order: where the points of six controllers overlap (the
# eigenvalue clouds of the closed-loop study), the shape tells them apart where colour cannot.
_MARKERS = ("o", "s", "^", "v", "D", "P", "X", "<", ">", "*")


def figure(**kwargs) -> Figure:
    """A new :class:`~matplotlib.figure.Figure` with an Agg canvas, not managed by pyplot."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


_SUBPLOTS_KEYS = ("sharex", "sharey", "squeeze", "width_ratios", "height_ratios", "subplot_kw",
                  "gridspec_kw")  # fmt: skip


def subplots(nrows=1, ncols=1, *, layout="constrained", **kwargs):
    """Like ``pyplot.subplots``, without pyplot: returns ``(fig, axes)`` (see :func:`figure`).

    Keyword arguments of ``Figure.subplots`` (``sharex``, ``gridspec_kw``, ...) go there, the
    others (``figsize``, ``dpi``, ...) to the ``Figure``.
    """
    grid = {k: kwargs.pop(k) for k in _SUBPLOTS_KEYS if k in kwargs}
    fig = figure(layout=layout, **kwargs)
    axes = fig.subplots(nrows, ncols, **grid)
    return fig, axes


def get_cmap(name):
    """A registered colormap by name (``pyplot.get_cmap`` without pyplot)."""
    import matplotlib

    return matplotlib.colormaps[name]


def style(controller) -> dict:
    """Line style (matplotlib keyword arguments) of a registered controller.

    ``spec.style``, with a colour from a fixed cycle if it declares none (see the module
    docstring) and a line width of 1.5 unless it sets one.

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        If ``controller`` is not registered.
    """
    spec = get_controller(controller)
    out = {"linewidth": 1.5, **dict(spec.style)}
    if "color" in out or "c" in out:
        return out
    taken = {s.style.get("color") for s in controllers()}
    free = [c for c in _FALLBACK_COLOURS if c not in taken] or list(_FALLBACK_COLOURS)
    unstyled = [s.name for s in controllers() if "color" not in s.style and "c" not in s.style]
    i = unstyled.index(spec.name)
    out["color"] = free[i % len(free)]
    out.setdefault("linestyle", _FALLBACK_DASHES[(i // len(free)) % len(_FALLBACK_DASHES)])
    return out


def marker(controller) -> str:
    """Scatter marker of a registered controller: a fixed cycle in registration order.

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        If ``controller`` is not registered.
    """
    name = get_controller(controller).name
    i = [s.name for s in controllers()].index(name)
    return _MARKERS[i % len(_MARKERS)]


def label(controller) -> str:
    """Figure label of a registered controller: ``spec.label`` as literal figure text
    (:func:`text`; a plug-in's label is the user's, never mathtext). Markdown takes
    ``spec.label`` through :func:`wmrctl.reporting.text.markdown` instead."""
    return text(get_controller(controller).label)


class _Live(Mapping):
    """A read-only mapping controller name -> value, built from the registry at each access."""

    def __init__(self, value, extra=None):
        self._value = value
        self._extra = dict(extra or {})

    def __getitem__(self, name):
        if name in self._extra:
            return self._extra[name]
        if not any(s.name == name for s in controllers()):
            raise KeyError(name)
        return self._value(name)

    def __iter__(self):
        yield from self._extra
        yield from (s.name for s in controllers())

    def __len__(self):
        return len(self._extra) + len(controllers())


#: Line styles by controller name (and ``"reference"``), derived from the registry at each access.
STYLE: Mapping[str, dict] = _Live(style, {"reference": REFERENCE_STYLE})
#: Labels by controller name, derived from the registry at each access.
LABELS: Mapping[str, str] = _Live(label)


def plant_note(results) -> str:
    """Which plant the runs are on, for a figure's title (kinematic or MuJoCo)."""
    plants = sorted({r.scenario.plant.model for r in results})
    names = {"kinematic": "kinematic plant (eq. 1)", "mujoco": "MuJoCo physics plant"}
    return ", ".join(names.get(p, f"{p} plant") for p in plants)


def legend_entries(axes):
    """``(handles, labels)`` of every axes in ``axes``, merged: the first of equal labels wins."""
    handles, labels = {}, []
    for ax in np.atleast_1d(axes).flat:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in handles:
                handles[lab] = h
                labels.append(lab)
    return [handles[lab] for lab in labels], labels


def legend_below(fig, axes, ncol=None, fontsize=8, **kwargs):
    """One legend for the whole figure, below the axes (never over the data).

    Entries of every axes in ``axes`` are merged (:func:`legend_entries`); with many
    controllers the legend wraps into up to three columns. Further keyword arguments
    (``markerscale``, ...) go to ``Figure.legend``.
    """
    handles, labels = legend_entries(axes)
    if not labels:
        return None
    # Three columns at most: six controllers with their long labels fit a 9-inch figure.
    ncol = ncol or min(3, max(1, (len(labels) + 1) // 2))
    return fig.legend(
        handles, labels, loc="outside lower center", ncol=ncol, fontsize=fontsize,
        frameon=False, **kwargs,
    )  # fmt: skip


def legend_in_slot(slot, axes, fontsize=8, **kwargs):
    """The merged legend of ``axes`` (:func:`legend_entries`) drawn in ``slot``, an unused axes
    of a grid (its frame and ticks hidden): a free cell of the figure, where it covers no data.
    """
    slot.set_visible(True)
    slot.axis("off")
    handles, labels = legend_entries(axes)
    if not labels:
        return None
    return slot.legend(
        handles, labels, loc="center", fontsize=fontsize, frameon=False, **kwargs,
    )  # fmt: skip


def log_ticks(axis, lo=None, hi=None, min_labels=3):
    """Label a log-scaled ``axis`` (an axis or a colour bar's) at round values, at least
    ``min_labels`` of them: matplotlib labels only the powers of ten, which on a range under
    two decades is one or two labels (``10⁰``, ``6×10⁻¹``) or none.

    Over less than three decades the labels are 1, 2, 5 (or every digit, over less than one
    decade) times the powers of ten, written as plain numbers (``0.5``, ``2``, ``50``); wider
    ranges keep the powers of ten. ``lo``, ``hi``: the range to label (default the view).
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    if lo is None or hi is None:
        lo, hi = sorted(axis.get_view_interval())
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0 or hi <= lo:
        return
    decades = np.log10(hi / lo)
    if decades >= 3:
        axis.set_major_locator(LogLocator(base=10, numticks=8))
        return
    for subs in ((1.0,), (1.0, 2.0, 5.0), (1.0, 2.0, 3.0, 5.0), tuple(range(1, 10))):
        ticks = LogLocator(base=10, subs=subs).tick_values(lo, hi)
        if np.sum((ticks >= lo * (1 - 1e-9)) & (ticks <= hi * (1 + 1e-9))) >= min_labels:
            break
    axis.set_major_locator(LogLocator(base=10, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
    axis.set_minor_formatter(NullFormatter())


def path_figure(results, title=None):
    """Reference path and robot paths (start marked, arrows for the direction of travel)."""
    fig, ax = subplots(figsize=(7.0, 6.4))
    ts0 = results[0].timeseries
    ax.plot(ts0["x_ref"], ts0["y_ref"], **REFERENCE_BAND)
    ax.plot(ts0["x_ref"], ts0["y_ref"], label="reference", **REFERENCE_STYLE)
    for r in results:
        ts = r.timeseries
        st = style(r.controller)
        ax.plot(ts["x"], ts["y"], label=label(r.controller), **st)
        _arrows(ax, ts["x"].to_numpy(), ts["y"].to_numpy(), st.get("color"))
    ax.plot(*ts0[["x_ref", "y_ref"]].iloc[0], "o", color="k", label="reference start", zorder=6)
    ax.plot(*ts0[["x", "y"]].iloc[0], "s", color="0.4", label="robot start", zorder=6)
    _arrows(ax, ts0["x_ref"].to_numpy(), ts0["y_ref"].to_numpy(), "k")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    legend_below(fig, ax)
    kind = results[0].scenario.reference.kind
    # The title above, the plant below it (as a subtitle: it was above the title).
    fig.suptitle(title or f"Tracking of the {kind} reference", fontsize=11)
    ax.set_title(plant_note(results), fontsize=9, color="0.3")
    return fig


def _arrows(ax, x, y, color, n=6):
    """Small arrows along a path showing its direction of travel."""
    finite = np.isfinite(x) & np.isfinite(y)
    if finite.sum() < 3:
        return
    x, y = x[finite], y[finite]
    idx = np.linspace(0, x.size - 2, n + 2, dtype=int)[1:-1]
    # Each arrow spans 2 % of the path's extent: a fixed share of the samples would draw chords
    # across the figure on a long run (1 h at dt = 0.01 s: 1800 samples, half a lap).
    step = np.hypot(np.diff(x), np.diff(y))
    arc = np.concatenate([[0.0], np.cumsum(step)])
    extent = np.hypot(np.max(x) - np.min(x), np.max(y) - np.min(y))
    for i in idx:
        j = int(np.searchsorted(arc, arc[i] + 0.02 * extent))
        j = min(max(j, i + 1), x.size - 1)
        ax.annotate(
            "", xy=(x[j], y[j]), xytext=(x[i], y[i]),
            arrowprops={"arrowstyle": "->", "color": color, "lw": 1.2},
        )  # fmt: skip


#: What each error column is, for axis labels: the frame it is measured in.
ERROR_LABELS = {
    "err_x": "x_ref − x [m]\n(world frame)",
    "err_y": "y_ref − y [m]\n(world frame)",
    "e_x": "e_x [m]\n(robot frame, eq. 4)",
    "e_y": "e_y [m]\n(robot frame, eq. 4)",
    "e_theta": "e_θ = θ_r − θ [rad]\n(heading)",
}


def settling_band(scenario, column):
    """``(band, unit)`` of the metrics' settling band for an error column: ``[metrics] band``
    [m] for the position errors, ``[metrics] band_theta`` [rad] for e_θ."""
    metrics = scenario.metrics
    if column == "e_theta":
        return metrics.band_theta, "rad"
    return metrics.band, "m"


def _draw_band(ax, band, unit, label=True):
    ax.axhspan(-band, band, color="0.5", alpha=0.12, linewidth=0, zorder=0)
    for sign in (-1, 1):
        ax.axhline(sign * band, color="0.45", linewidth=0.8, linestyle=":", zorder=1)
    if label:
        ax.plot([], [], color="0.45", linestyle=":", label=f"settling band ±{band:g} {unit}")


def error_panel(ax, results, column, ylabel=None):
    """One error signal of every run against time, with the settling band and a zero line."""
    for r in results:
        ts = r.timeseries
        ax.plot(ts["time"], ts[column], label=label(r.controller), **style(r.controller))
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    _draw_band(ax, *settling_band(results[0].scenario, column))
    ax.set_ylabel(ylabel or ERROR_LABELS.get(column, column))
    ax.grid(True, alpha=0.3)


def steady_zoom(ax, results, column):
    """The final ``[metrics] steady_fraction`` of the run, where the steady-state metrics and
    claims are measured, with the y range of that window (the initial error sets the range of
    the full panel and leaves the steady state a sliver). Returns ``(t0, t1)`` of the window."""
    sc = results[0].scenario
    frac = sc.metrics.steady_fraction
    band, unit = settling_band(sc, column)
    t = results[0].timeseries["time"].to_numpy()
    t0 = t[-1] - frac * (t[-1] - t[0])
    peak = 0.0
    for r in results:
        ts = r.timeseries
        window = ts["time"].to_numpy() >= t0
        ax.plot(ts["time"][window], ts[column][window], **style(r.controller))
        v = np.abs(ts[column].to_numpy()[window])
        v = v[np.isfinite(v)]
        peak = max(peak, float(v.max()) if v.size else 0.0)
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    _draw_band(ax, band, unit, label=False)
    # The window's own range, never narrower than the band (so the band is always in view).
    top = 1.15 * max(peak, band)
    ax.set_ylim(-top, top)
    ax.set_xlim(t0, t[-1])
    ax.grid(True, alpha=0.3)
    ax.set_title(f"steady state: final {frac:.0%} of the run (zoomed)", fontsize=9)
    return t0, t[-1]


def errors_figure(results, title=None):
    """World-frame errors x_ref − x, y_ref − y (the paper's Fig. 7) and the heading error,
    each with its settling band, and beside each the steady-state window zoomed
    (:func:`steady_zoom`)."""
    fig, axes = subplots(3, 2, figsize=(10.5, 8.0), sharex="col", width_ratios=[2.2, 1.0])
    for row, col in zip(axes, ("err_x", "err_y", "e_theta"), strict=True):
        error_panel(row[0], results, col)
        steady_zoom(row[1], results, col)
    for ax in axes[1:, 1]:
        ax.set_title("")
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    legend_below(fig, axes[:, 0])
    fig.suptitle(f"{title or 'Tracking errors'} — {plant_note(results)}")
    return fig


def commands_figure(results, title=None):
    """Commands v, w sent to the robot against v_ref, w_ref, with the ``[robot]`` limits.

    The commands plotted are those sent (after the limits); a dotted line at ±v_max, ±w_max
    shows where a command sits on a limit.
    """
    fig, axes = subplots(2, 1, figsize=(7.5, 6.2), sharex=True)
    ts0 = results[0].timeseries
    robot = results[0].scenario.robot
    rows = (("v", "v_ref", "v [m/s]", robot.v_max, "v_max", "m/s"),
            ("w", "w_ref", "w [rad/s]", robot.w_max, "w_max", "rad/s"))  # fmt: skip
    for ax, (col, ref, ylabel, limit, lim_name, unit) in zip(axes, rows, strict=True):
        ax.plot(ts0["time"], ts0[ref], label="reference", **REFERENCE_STYLE)
        for r in results:
            ts = r.timeseries
            ax.plot(ts["time"], ts[col], label=label(r.controller), **style(r.controller))
        if limit is not None:
            for sign in (-1, 1):
                ax.axhline(sign * limit, color="k", linewidth=0.9, linestyle=":")
            # One legend entry for both panels' limit lines (legend_below merges equal labels).
            ax.plot([], [], color="k", linewidth=0.9, linestyle=":", label="[robot] limits")
            ax.text(
                1.0, 1.0, f"{lim_name} = {limit:g} {unit}", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3",
            )  # fmt: skip
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    legend_below(fig, axes)
    fig.suptitle(f"{title or 'Velocity commands sent'} — {plant_note(results)}")
    return fig


def save(fig, path, dpi=120):
    """Write ``fig`` as a PNG and release it.

    A figure made by pyplot (by a caller's own code) is closed there too, so that a loop of
    figures does not accumulate in pyplot's figure manager.
    """
    import sys
    import warnings

    fig.savefig(path, dpi=dpi)
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close(fig)
    with warnings.catch_warnings():
        # Matplotlib < 3.11.2 resets a shared log axis to (0, 1) while clearing it and warns
        # about its own non-positive limit; the figure is already written and discarded.
        warnings.filterwarnings("ignore", "Attempt to set non-positive", UserWarning)
        fig.clear()
