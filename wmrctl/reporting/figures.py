"""The paper's figures and the fuzzy controllers made visible, for the reproduction report.

Every function takes results of :func:`wmrctl.engines.simulate.simulate` (or a section of the
paper's controller) and returns a :class:`matplotlib.figure.Figure` made without pyplot
(:func:`wmrctl.reporting.plots.subplots`); :func:`wmrctl.reporting.plots.save` writes it. The
style (colours, line widths, controller labels) is :mod:`wmrctl.reporting.plots`', from the
registry, so that the report's figures and those of ``wmrctl compare`` look alike for any set of
controllers. Figure numbers in titles refer to the paper (Figs. 4-7).

The FLC figures are of the paper's controller (:mod:`wmrctl.controllers.fuzzy`) and take its
scenario section (``scenario.controller_config(name)``, a ``FuzzyConfig``). They show both the
normalised universe on which Tables I-II and eq. (12) live and the physical units the loop sees:
``v_fb = TABLE_SIGN·k_v·FLC1(e_x/s_ex, ∫e_x/s_iex)`` [m/s] and
``w_fb = TABLE_SIGN·k_w·FLC2(e_y/s_ey, e_θ/s_eθ)`` [rad/s].
"""

from __future__ import annotations

import numpy as np

from ..controllers.fuzzy import TABLE_SIGN, make_flcs
from ..core.fuzzy import TERMS
from . import plots
from .plots import get_cmap, legend_below, subplots

# The four FLC inputs: (symbol, unit, index into [fuzzy] input_scale).
FLC_INPUTS = (
    ("e_x", "m", 0),
    ("∫e_x dt", "m·s", 1),
    ("e_y", "m", 2),
    ("e_θ", "rad", 3),
)


def _finish(ax, xlabel, ylabel, legend=True):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(loc="best", fontsize=8)


def reference_velocities_figure(result):
    """Fig. 4: the reference linear and angular velocities v_r (eq. 6) and w_r (eq. 7)."""
    ts = result.timeseries
    fig, axes = subplots(2, 1, figsize=(7.5, 5.0), sharex=True)
    for ax, col, ylabel, name in (
        (axes[0], "v_ref", "v_r [m/s]", "v_r (eq. 6)"),
        (axes[1], "w_ref", "w_r [rad/s]", "w_r (eq. 7)"),
    ):
        ax.plot(ts["time"], ts[col], label=name, **plots.REFERENCE_STYLE)
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        _finish(ax, "", ylabel)
    axes[-1].set_xlabel("time [s]")
    kind = result.scenario.reference.kind
    fig.suptitle(f"Fig. 4 — reference velocities of the {kind}")
    return fig


def path_figure(results):
    """Fig. 5: the reference path and every robot's path, start and direction marked."""
    kind = results[0].scenario.reference.kind
    return plots.path_figure(
        results, title=f"Fig. 5 — tracking of the {kind} under disturbance and uncertainty"
    )


def disturbance_figure(result):
    """Fig. 6: the disturbance d(t) of eq. (1), at the sample times."""
    ts = result.timeseries
    fig, axes = subplots(2, 1, figsize=(7.5, 5.0), sharex=True)
    axes[0].plot(ts["time"], ts["d_x"], label="d_x", color="tab:green", linewidth=1.4)
    axes[0].plot(ts["time"], ts["d_y"], label="d_y", color="tab:purple", linewidth=1.4)
    _finish(axes[0], "", "d_x, d_y [m/s]")
    axes[1].plot(ts["time"], ts["d_theta"], label="d_θ", color="tab:brown", linewidth=1.4)
    _finish(axes[1], "time [s]", "d_θ [rad/s]")
    kind = result.scenario.disturbance.kind
    fig.suptitle(f"Fig. 6 — disturbance signals d(t) ({kind})")
    return fig


def error_figure(results, column, ylabel, title):
    """One error signal of every controller against time (Figs. 7a, 7b and e_θ).

    Top: the whole run, with the settling band of the metrics (``[metrics] band`` [m] for the
    position errors, ``band_theta`` [rad] for e_θ). Below: the final ``steady_fraction`` of
    the run zoomed (the steady state the claims rest on;
    :func:`wmrctl.reporting.plots.steady_zoom`). ``ylabel`` says the frame of the error.
    """
    fig, (ax, zoom) = subplots(2, 1, figsize=(7.5, 6.6), height_ratios=[1.5, 1.0])
    plots.error_panel(ax, results, column, ylabel)
    plots.steady_zoom(zoom, results, column)
    zoom.set_ylabel(ylabel.split("\n")[0])
    ax.set_xlabel("time [s]")
    zoom.set_xlabel("time [s]")
    legend_below(fig, ax)
    fig.suptitle(title, fontsize=11)
    ax.set_title(plots.plant_note(results), fontsize=9, color="0.3")
    return fig


def commands_figure(results):
    """The commands v, w of every controller against v_r, w_r and the ``[robot]`` limits."""
    return plots.commands_figure(results, title="Velocity commands sent")


def feedforward_feedback_figure(result):
    """The paper's controller's command split into its feed-forward and fuzzy feedback parts.

    ``result`` is a run of the paper's controller (its time series logs v_ff, w_ff, v_fb, w_fb).
    """
    ts = result.timeseries
    fig, axes = subplots(2, 1, figsize=(7.5, 5.5), sharex=True)
    for ax, sym, unit in ((axes[0], "v", "m/s"), (axes[1], "w", "rad/s")):
        ax.plot(ts["time"], ts[f"{sym}_ref"], label=f"{sym}_r", **plots.REFERENCE_STYLE)
        ax.plot(ts["time"], ts[f"{sym}_ff"], label=f"{sym}_ff (eq. 9)", color="tab:green", lw=1.3)
        ax.plot(ts["time"], ts[f"{sym}_fb"], label=f"{sym}_fb (FLC)", color="tab:orange", lw=1.3)
        colour = plots.style(result.controller).get("color")
        ax.plot(ts["time"], ts[sym], label=f"{sym} = {sym}_ff + {sym}_fb", color=colour, lw=1)
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        _finish(ax, "", f"{sym} [{unit}]")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(
        "Feed-forward and fuzzy feedback parts of the command (eq. 8)\n"
        f"{plots.label(result.controller)}, {plots.plant_note([result])}",
        fontsize=11,
    )
    return fig


def _input_scales(config):
    return [float(v) for v in config.input_scale]


def membership_figure(config):
    """Membership functions (eq. 13) of the four FLC inputs, in physical units.

    Each panel's bottom axis is the physical input, its top axis the normalised universe
    [-1, 1]; beyond the universe the input is clipped, which the shaded margins show.

    Parameters
    ----------
    config : wmrctl.controllers.fuzzy.FuzzyConfig
        The paper's controller's section of the scenario.
    """
    flc = make_flcs(config)[0]  # both FLCs share σ and heights (make_flcs)
    scales = _input_scales(config)
    fig, axes = subplots(2, 2, figsize=(9.0, 6.2))
    xn = np.linspace(-1.25, 1.25, 501)
    mu = flc.membership(np.clip(xn, -1.0, 1.0))
    colours = get_cmap("coolwarm")(np.linspace(0.0, 1.0, len(TERMS)))
    for ax, (sym, unit, k) in zip(axes.flat, FLC_INPUTS, strict=True):
        s = scales[k]
        for j, term in enumerate(TERMS):
            ax.plot(xn * s, mu[:, j], color=colours[j], linewidth=1.4, label=term)
        for side in (-1, 1):
            ax.axvspan(side * s, side * 1.25 * s, color="0.9", zorder=0)
        ax.set_xlim(-1.25 * s, 1.25 * s)
        ax.set_ylim(0.0, 1.08)
        flc_no = 1 if k < 2 else 2
        ax.set_title(f"FLC {flc_no} input {sym} (scale {s:g} {unit})", fontsize=10)
        _finish(ax, f"{sym} [{unit}]", "membership μ", legend=False)
        top = ax.secondary_xaxis("top", functions=(lambda x, s=s: x / s, lambda x, s=s: x * s))
        top.set_xlabel("normalised input", fontsize=8)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center", fontsize=8, title="term")
    sigma = config.sigma
    fig.suptitle(
        f"Gaussian membership functions of the FLC inputs (eq. 13), σ = {sigma:g} normalised\n"
        "shaded: beyond the universe [-1, 1], where the input is clipped"
    )
    return fig


def _surface_axes(fig, pos, x1, x2, f, xlabel, ylabel, zlabel, title, azim):
    from matplotlib.ticker import MaxNLocator

    ax = fig.add_subplot(2, 2, pos, projection="3d")
    surf = ax.plot_surface(x1, x2, f, cmap="viridis", linewidth=0, antialiased=True, alpha=0.95)
    ax.set_xlabel(xlabel, fontsize=8, labelpad=4)
    ax.set_ylabel(ylabel, fontsize=8, labelpad=4)
    ax.set_zlabel(zlabel, fontsize=8, labelpad=4)
    # Five ticks per axis at round values: the default eight or nine ran together at this size.
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5, steps=[1, 2, 2.5, 5, 10]))
    ax.tick_params(labelsize=7, pad=0)
    ax.set_title(title, fontsize=10)
    ax.view_init(elev=48, azim=azim)
    ax.set_box_aspect(None, zoom=0.8)
    # The colour is the output: its bar gives the value where the 3-D axis is hard to read.
    bar = fig.colorbar(surf, ax=ax, shrink=0.55, pad=0.08)
    bar.set_label(zlabel, fontsize=8)
    bar.ax.tick_params(labelsize=7)
    return ax


# The 3-D view with the first input increasing to the right and the second into the page, as
# on the maps below (x right, y up): the two rows read the same way.
SURFACE_AZIMUTH = -70.0


def _surface_map(fig, pos, x1, x2, f, xlabel, ylabel, zlabel, title):
    """The physical surface as a filled contour map: the inputs on plain x and y axes."""
    ax = fig.add_subplot(2, 2, pos)
    lim = float(np.max(np.abs(f))) or 1.0
    levels = np.linspace(-lim, lim, 17)
    filled = ax.contourf(x1, x2, f, levels=levels, cmap="viridis")
    lines = ax.contour(x1, x2, f, levels=levels[::4], colors="k", linewidths=0.6)
    ax.clabel(lines, fontsize=7, fmt="%.2g")
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.tick_params(labelsize=8)
    ax.set_title(title, fontsize=10)
    bar = fig.colorbar(filled, ax=ax, shrink=0.85)
    bar.set_label(zlabel, fontsize=8)
    bar.ax.tick_params(labelsize=7)
    return ax


def surfaces_figure(config, n=41):
    """Control surfaces of FLC 1 and FLC 2: the normalised surfaces in 3-D (gensurf-style),
    and below them the physical commands as contour maps.

    ``config`` is the paper's controller's section (see :func:`membership_figure`). The bottom
    row is drawn as maps (first input along x, second along y, as the 3-D axes above are
    labelled): a 3-D view of the physical surface, which TABLE_SIGN < 0 turns upside down,
    had to be seen from the opposite corner, which reversed its axes against the top row.
    """
    flc_v, flc_w = make_flcs(config)
    scales = _input_scales(config)
    kv, kw = float(config.kv), float(config.kw)
    fig = plots.figure(figsize=(11.0, 9.6), layout="constrained")
    for col, (flc, (a, b), gain, out, unit) in enumerate(
        (
            (flc_v, (FLC_INPUTS[0], FLC_INPUTS[1]), kv, "v_fb", "m/s"),
            (flc_w, (FLC_INPUTS[2], FLC_INPUTS[3]), kw, "w_fb", "rad/s"),
        )
    ):
        x1, x2, f = flc.surface(n)
        no = col + 1
        tilde = "ṽ_fb" if no == 1 else "w̃_fb"
        _surface_axes(
            fig, 1 + col, x1, x2, f, f"{a[0]} (normalised)", f"{b[0]} (normalised)",
            f"{tilde} (normalised)", f"FLC {no} (Table {'I' * no}), normalised universe",
            SURFACE_AZIMUTH,
        )  # fmt: skip
        sa, sb = scales[a[2]], scales[b[2]]
        k = "k_v" if no == 1 else "k_w"
        _surface_map(
            fig, 3 + col, x1 * sa, x2 * sb, TABLE_SIGN * gain * f, f"{a[0]} [{a[1]}]",
            f"{b[0]} [{b[1]}]", f"{out} [{unit}]",
            f"{out} = {'−' if TABLE_SIGN < 0 else ''}{k}·FLC {no} ({k} = {gain:g} {unit}), "
            "physical units",
        )  # fmt: skip
    fig.suptitle(
        "Fuzzy control surfaces, eq. (12): normalised (top), and the commands with the sign "
        "and gains of eqs. 10-11 (bottom)",
        fontsize=11,
    )
    return fig


def firing_instant(result):
    """A transient instant worth showing: the first sample where the position error has halved.

    Returns the sample index (0 if the error never halves).
    """
    ts = result.timeseries
    err = np.hypot(ts["err_x"].to_numpy(), ts["err_y"].to_numpy())
    below = np.flatnonzero(err <= 0.5 * err[0]) if err[0] > 0 else np.array([], int)
    return int(below[0]) if below.size else 0


def firing_figure(config, e, int_ex, time):
    """Which rules fire, and how strongly, at one instant: both FLCs' normalised firing maps.

    An input beyond the universe is clipped to ±1 before fuzzification (as the FLC does); the
    axis label then shows the clipped value the rules see and the value before the clip.

    Parameters
    ----------
    config : wmrctl.controllers.fuzzy.FuzzyConfig
        The paper's controller's section of the scenario.
    e : array_like, shape (3,)
        Posture error ``[e_x, e_y, e_θ]`` at the instant [m, m, rad].
    int_ex : float
        ∫e_x dt at the instant [m·s].
    time : float
        The instant [s] (for the title).
    """
    flc_v, flc_w = make_flcs(config)
    s = _input_scales(config)
    kv, kw = float(config.kv), float(config.kw)
    e = np.asarray(e, dtype=float)
    cases = (
        (flc_v, (e[0] / s[0], int_ex / s[1]), ("e_x", "∫e_x"), (e[0], int_ex), ("m", "m·s"),
         TABLE_SIGN * kv, "v_fb", "m/s"),
        (flc_w, (e[1] / s[2], e[2] / s[3]), ("e_y", "e_θ"), (e[1], e[2]), ("m", "rad"),
         TABLE_SIGN * kw, "w_fb", "rad/s"),
    )  # fmt: skip
    fig, axes = subplots(1, 2, figsize=(11.0, 5.4))
    for no, (ax, (flc, xn, names, phys, units, gain, out, unit)) in enumerate(
        zip(axes, cases, strict=True), start=1
    ):
        w = flc.firing(*xn)
        # NL at the bottom and the left, PL at the top and the right: both axes increase
        # away from the origin as on any plot (the rows ran PL at the bottom: backwards).
        im = ax.imshow(w, cmap="Blues", vmin=0.0, vmax=max(w.max(), 1e-12), origin="lower")
        for i in range(len(TERMS)):
            for j in range(len(TERMS)):
                strong = w[i, j] > 0.5 * w.max()
                ax.text(
                    j, i, f"{flc.table[i][j]}\n{w[i, j]:.2f}", ha="center", va="center",
                    fontsize=7, color="white" if strong else "0.2",
                )  # fmt: skip
        ax.set_xticks(range(len(TERMS)), TERMS)
        ax.set_yticks(range(len(TERMS)), TERMS)
        ax.set_xlabel(f"{names[1]} term ({_input_text(names[1], xn[1], phys[1], units[1])})")
        ax.set_ylabel(f"{names[0]} term ({_input_text(names[0], xn[0], phys[0], units[0])})")
        value = flc.evaluate(*xn)
        ax.set_title(
            f"FLC {no}: output {value:+.3f} → {out} = {gain * value:+.3f} {unit}", fontsize=10
        )
        fig.colorbar(im, ax=ax, shrink=0.8, label="normalised firing strength ξ (eq. 12)")
    fig.suptitle(
        f"Rule firing at t = {time:.2f} s (cell: consequent term and its share of the output)"
    )
    return fig


def _input_text(name, normalised, physical, unit):
    """``e_x = +0.310 m, normalised +0.62``: the input the loop sees first, then what the
    rules see; beyond the universe, the clipped value too."""
    clipped = float(np.clip(normalised, -1.0, 1.0))
    if clipped == normalised:
        return f"{name} = {physical:+.3f} {unit}, normalised {normalised:+.2f}"
    where = f"clipped to {clipped:+.0f} normalised (was {normalised:+.2f})"
    return f"{name} = {physical:+.3f} {unit}, {where}"
