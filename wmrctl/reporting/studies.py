"""The linearisation studies drawn and written: CSV tables, PNG figures and README text.

:mod:`wmrctl.analysis.studies` computes the four studies and returns typed results
(:class:`~wmrctl.analysis.studies.Studies`); this module takes them and draws, writes and
describes them, as python-control's ``timeplot`` draws what ``timeresp`` computed. Nothing here
computes a study.

* :func:`write_studies` writes every table and figure and the README into a folder
  (``wmrctl linearize``, the report's ``linearization/``);
* :func:`summary_markdown` is the README text (every number in it comes from the results);
* one figure function per study (:func:`plant_figure`, :func:`error_dynamics_figure`,
  ``_eigenvalue_figure``, ``_rho_figure``, ``_confirm_figure``).

Tables have one row per controller and figures one curve per controller, labelled and styled
from the controller's ``label`` and ``style``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from ..analysis import studies as S
from ..analysis.studies import DT_SEARCH_MAX, NUMERIC_POINTS, PLANT_TOLERANCE
from ..registry import get_controller
from . import plots
from .text import markdown

__all__ = [
    "FILES",
    "boundary_text",
    "confirmation_title",
    "error_dynamics_figure",
    "no_design_lines",
    "plant_figure",
    "study_outputs",
    "summary_markdown",
    "write_studies",
    "write_study",
]

#: Colour of "no data" in the ρ maps (ρ = 1 is white there).
NO_DATA_COLOUR = "0.3"

#: The files of each study, in the order its README paragraph links them.
FILES = {
    "plant": ("plant_jacobian.csv", "plant_jacobian.png"),
    "error_dynamics": ("error_dynamics.csv", "error_dynamics.png"),
    "closed_loop": (
        "closed_loop_eigenvalues.csv",
        "closed_loop_modes.csv",
        "closed_loop_eigenvalues.png",
    ),
    "sampled": (
        "sampled_rho.csv",
        "sampled_boundary.csv",
        "sampled_loop_check.csv",
        "sampled_confirmation.csv",
        "sampled_rho.png",
        "sampled_confirmation.png",
    ),
}


def _label(controller):
    # For figures: a plug-in's label is the user's text, never mathtext.
    return plots.label(controller)


def _md_label(controller):
    # For the README: the label as literal Markdown.
    return markdown(get_controller(controller).label)


def _colour(controller):
    # The registry's colour, or the fixed fallback cycle for a controller that declares none.
    return plots.style(controller)["color"]


# --------------------------------------------------------------------------------------------
# Writing


def study_outputs(result) -> tuple[dict, dict]:
    """The tables and figures of one study result, by file name (:data:`FILES`).

    Parameters
    ----------
    result : PlantStudy, ErrorDynamicsStudy, ClosedLoopStudy or SampledDataStudy
        One result of :mod:`wmrctl.analysis.studies`.

    Returns
    -------
    tables : dict of str to pandas.DataFrame
    figures : dict of str to matplotlib.figure.Figure
        Made, not saved.
    """
    if isinstance(result, S.PlantStudy):
        return {"plant_jacobian.csv": result.table}, {"plant_jacobian.png": plant_figure(result)}
    if isinstance(result, S.ErrorDynamicsStudy):
        return (
            {"error_dynamics.csv": result.table},
            {"error_dynamics.png": error_dynamics_figure(result)},
        )
    if isinstance(result, S.ClosedLoopStudy):
        fig = _eigenvalue_figure(result.table, list(result.controllers), result.kind)
        return (
            {"closed_loop_eigenvalues.csv": result.table, "closed_loop_modes.csv": result.modes},
            {"closed_loop_eigenvalues.png": fig},
        )
    if isinstance(result, S.SampledDataStudy):
        r = result
        tables = {
            "sampled_rho.csv": r.rho,
            "sampled_boundary.csv": r.bounds,
            "sampled_loop_check.csv": r.loop_check,
            "sampled_confirmation.csv": r.confirm,
        }
        figures = {
            "sampled_rho.png": _rho_figure(r.rho, r.bounds, r.boundary, r.dt, r.kind, r.names),
            "sampled_confirmation.png": _confirm_figure(r.traces, r.boundary, r.names, r.confirm),
        }
        return tables, figures
    raise TypeError(f"study_outputs: not a study result: {type(result).__name__}")


def write_study(folder, result) -> list[str]:
    """Write one study's tables and figures into ``folder`` (an existing folder).

    Parameters
    ----------
    folder : path-like
    result : PlantStudy, ErrorDynamicsStudy, ClosedLoopStudy or SampledDataStudy

    Returns
    -------
    list of str
        The file names written, in the order of :data:`FILES`.
    """
    folder = Path(folder)
    tables, figures = study_outputs(result)
    for name, table in tables.items():
        table.to_csv(folder / name, index=False, float_format="%.10g")
    for name, fig in figures.items():
        plots.save(fig, folder / name)
    written = {**tables, **figures}
    return [name for files in FILES.values() for name in files if name in written]


def write_studies(folder, studies) -> None:
    """Write the four studies' tables, figures and ``README.md`` into ``folder``.

    Parameters
    ----------
    folder : path-like
        Created if missing.
    studies : wmrctl.analysis.studies.Studies
        :func:`wmrctl.analysis.studies.run_all`.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for result in (studies.plant, studies.error_dynamics, studies.closed_loop, studies.sampled):
        write_study(folder, result)
    (folder / "README.md").write_text(
        f"# Linearisation studies: {markdown(studies.scenario_name)}\n\n"
        + summary_markdown(studies)
        + "\n",
        encoding="utf-8",
    )


# --------------------------------------------------------------------------------------------
# 1. Plant


def plant_figure(study):
    """Study 1's figure: the largest differences from the analytic Jacobian along the reference.

    Parameters
    ----------
    study : wmrctl.analysis.studies.PlantStudy
    """
    table = study.table
    fig, ax = plots.subplots(figsize=(7.5, 4.0))
    for col, label in (
        ("max_abs_dA", "∂q̇/∂q (A)"), ("max_abs_dB", "∂q̇/∂u (B)"), ("max_abs_dBd", "∂q̇/∂d (I)")
    ):  # fmt: skip
        ax.semilogy(table["time"], np.maximum(table[col], 1e-17), "o-", ms=3, label=label)
    ax.axhline(PLANT_TOLERANCE, color="0.4", linestyle=":", label="tolerance 1e-6")
    ax.set_xlabel("time along the reference [s]")
    # The entries have the units of their partial derivative (1/s, m/(s·rad), -): SI throughout.
    ax.set_ylabel("largest |ct.linearize − analytic|\n(each entry in SI units)")
    # Room above the tolerance line, so that it is not drawn on the frame.
    ax.set_ylim(top=10.0 * max(PLANT_TOLERANCE, *study.worst.values()))
    ax.grid(True, which="both", alpha=0.3)
    plots.legend_below(fig, ax, ncol=4)
    ax.set_title("Study 1 — plant (eq. 1): control.linearize vs the analytic Jacobian")
    return fig


# --------------------------------------------------------------------------------------------
# 2. Error dynamics


def error_dynamics_figure(study):
    """Study 2's figure: velocities, singular values and rank along both references.

    Parameters
    ----------
    study : wmrctl.analysis.studies.ErrorDynamicsStudy
    """
    fig, axes = plots.subplots(3, 2, figsize=(11.5, 7.6), sharex="col")
    for col, (name, df) in enumerate(((study.kind, study.main), ("waypoints", study.stop))):
        ax = axes[0, col]
        ax.plot(df["time"], df["v_ref"], color="tab:blue", label="v_r [m/s]")
        ax.plot(df["time"], df["w_ref"], color="tab:orange", label="w_r [rad/s]")
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.set_ylabel("v_r [m/s], w_r [rad/s]")
        ax.set_title(f"{name} reference" + (" (starts from rest, stops)" if col else ""))
        ax = axes[1, col]
        for k, colour in zip((1, 2, 3), ("tab:purple", "tab:green", "tab:brown"), strict=True):
            ax.semilogy(df["time"], np.maximum(df[f"sv_{k}"], 1e-17), color=colour,
                        label=f"σ_{k}")  # fmt: skip
        ax.set_ylabel("singular values of [B AB A²B]\n(SI units)")
        # Round labels on a range of less than a decade (was: two labels, 10⁰ and 6×10⁻¹).
        plots.log_ticks(ax.yaxis, *ax.get_ylim())
        ax = axes[2, col]
        ax.step(df["time"], df["rank"], where="mid", color="k")
        ax.set_ylim(1.5, 3.5)
        ax.set_yticks([2, 3])
        ax.set_ylabel("controllability rank")
        ax.set_xlabel("time [s]")
        for a in axes[:, col]:
            a.grid(True, which="both", alpha=0.3)
    # Both columns show the same curves: one legend per row, right of the right column, where
    # it hides no data (inside, it covered σ_3 of the lemniscate).
    for row in (0, 1):
        axes[row, 1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                            frameon=False)  # fmt: skip
    fig.suptitle(
        "Study 2 — error dynamics (eq. 5) about zero error: linear controllability is lost "
        "where v_r = w_r = 0"
    )
    return fig


# --------------------------------------------------------------------------------------------
# 3. Closed loops, continuous


def _eigenvalue_figure(table, names, kind):
    """Study 3's figure: one complex plane per controller (six clouds on one plane hid each
    other), each with the stability boundary Re λ = 0 of the continuous-time loop, on shared
    axes; below, the real parts, natural frequencies and damping ratios over time."""
    from matplotlib.lines import Line2D

    if not names:
        # Every controller was skipped (no design at the scenario's dt): a figure that says so,
        # so that the study's files are the same set whatever the finding.
        fig = plots.figure(figsize=(8.0, 3.0), layout="constrained")
        ax = fig.add_subplot()
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no controller has a loop to linearise at the scenario's dt\n"
                "(see the study's README: no design)", ha="center", va="center")  # fmt: skip
        fig.suptitle(f"Study 3 — closed loops linearised about zero error along the {kind}")
        return fig
    cols = 3
    plane_rows = -(-len(names) // cols)
    fig = plots.figure(figsize=(12.0, 3.3 * plane_rows + 3.9), layout="constrained")
    grid = fig.add_gridspec(plane_rows + 1, cols)
    planes = []
    for i, c in enumerate(names):
        share = planes[0] if planes else None
        ax = fig.add_subplot(grid[i // cols, i % cols], sharex=share, sharey=share)
        d = table[table["controller"] == c]
        ax.scatter(d["real"], d["imag"], s=9, color=_colour(c), marker=plots.marker(c),
                   alpha=0.6, linewidths=0)  # fmt: skip
        ax.axvline(0.0, color="k", linewidth=1.0, linestyle="--")
        ax.axhline(0.0, color="0.6", linewidth=0.6)
        ax.set_title(f"{_label(c)}", fontsize=9)
        ax.set_xlabel("Re λ [1/s]", fontsize=8)
        ax.set_ylabel("Im λ [rad/s]", fontsize=8)
        ax.tick_params(labelsize=7)
        planes.append(ax)
    # The boundary in view: the clouds lie left of it, and a plane cut off at Re λ < 0 would
    # not show how far they are from it.
    lo, hi = planes[0].get_xlim()
    planes[0].set_xlim(lo, max(hi, 0.08 * (hi - lo)))
    series = [fig.add_subplot(grid[plane_rows, k]) for k in range(cols)]
    for ax, col, ylabel, title in (
        (series[0], "real", "Re λ [1/s]", "Real parts over time"),
        (series[1], "wn", "ω_n = |λ| [rad/s]", "Natural frequency of each mode"),
        (series[2], "zeta", "ζ = −Re λ / |λ| [–]", "Damping ratio of each mode"),
    ):
        for c in names:
            d = table[table["controller"] == c]
            ax.scatter(d["time"], d[col], s=8, color=_colour(c), marker=plots.marker(c),
                       alpha=0.6, linewidths=0, label=_label(c))  # fmt: skip
        ax.set_xlabel("time along the reference [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
    series[0].axhline(0.0, color="k", linewidth=1.0, linestyle="--")
    series[2].axhline(0.0, color="k", linewidth=1.0, linestyle="--")
    for ax in planes + series:
        ax.grid(True, alpha=0.3)
    boundary = Line2D(
        [],
        [],
        color="k",
        linestyle="--",
        linewidth=1.0,
        label="Re λ = 0 (ζ = 0): stability boundary of the continuous-time loop",
    )
    handles, labels = plots.legend_entries(series)
    fig.legend([*handles, boundary], [*labels, boundary.get_label()], loc="outside lower center",
               ncol=3, fontsize=9, markerscale=2.0, frameon=False)  # fmt: skip
    fig.suptitle(
        f"Study 3 — closed loops linearised about zero error along the {kind} (frozen time, "
        "nominal plant): eigenvalues at every point"
    )
    return fig


# --------------------------------------------------------------------------------------------
# 4. Sampled data


def _dt_star_text(dt_star, up_to=DT_SEARCH_MAX):
    return f"dt* = {dt_star:.3g} s" if np.isfinite(dt_star) else f"no dt* up to {up_to:g} s"


def boundary_text(dt_star, up_to, digits=4):
    """A boundary dt* for text: ``"0.1234 s"``, or ``"none found up to 10 s"`` (never "nan")."""
    if np.isfinite(dt_star):
        return f"{dt_star:.{digits}g} s"
    return f"none found up to {up_to:.{digits}g} s"


def _rho_figure(rho_table, bounds, boundary, dt0, kind, names):
    n = len(names)
    cols = min(3, n + 1)
    rows = -(-(n + 1) // cols)
    fig, axes = plots.subplots(rows, cols, figsize=(4.6 * cols + 0.8, 4.0 * rows + 0.9),
                               squeeze=False)  # fmt: skip
    axes = axes.ravel()
    free = axes[n + 1 :]
    for ax in free:
        ax.set_visible(False)
    axes = axes[: n + 1]
    ax = axes[0]
    for c in names:
        d = rho_table[(rho_table["controller"] == c) & (rho_table["gain_scale"] == 1.0)]
        # dt* in the controller's own entry: twelve entries (a curve and a dt* line each) made
        # a legend taller than the panel.
        ax.semilogx(d["dt"], d["rho_max"], label=f"{_label(c)}: {_dt_star_text(boundary[c])}",
                    **plots.style(c))  # fmt: skip
        if np.isfinite(boundary[c]):
            ax.axvline(boundary[c], color=_colour(c), linestyle="--", linewidth=0.9)
    ax.plot([], [], color="0.3", linestyle="--", linewidth=0.9,
            label="dashed vertical: dt* (in the controller's colour)")  # fmt: skip
    ax.axhline(1.0, color="k", linewidth=0.9, label="ρ = 1")
    ax.axvline(dt0, color="0.5", linestyle=":", label=f"scenario dt = {dt0:g} s")
    ax.set_xlabel("sample time dt [s]")
    ax.set_ylim(0.6, 1.6)
    ax.set_ylabel("max over the reference of ρ(Φ) [–]")
    ax.set_title("Spectral radius vs dt (scenario gains)", fontsize=10)
    mesh = None
    # ρ = 1 is the white middle of RdBu_r; "no data" (ρ not finite, or no point computed) is
    # dark grey, so that the boundary and a hole in the map cannot be confused (both were
    # white: the axes' background showed through the missing cells).
    rho_cmap = plots.get_cmap("RdBu_r").with_extremes(bad=NO_DATA_COLOUR)
    missing = False
    for ax, c in zip(axes[1:], names, strict=True):
        d = rho_table[rho_table["controller"] == c]
        scales = np.sort(d["gain_scale"].unique())
        grid = np.sort(d["dt"].unique())
        Z = d.pivot(index="gain_scale", columns="dt", values="rho_max").loc[scales, grid].to_numpy()
        # Linear colours centred on ρ = 1 and capped: what matters is which side of 1.
        mesh = ax.pcolormesh(grid, scales, np.ma.masked_invalid(Z), cmap=rho_cmap, vmin=0.5,
                             vmax=1.5, shading="nearest")  # fmt: skip
        ax.set_facecolor(NO_DATA_COLOUR)
        missing = missing or not np.isfinite(Z).all()
        b = bounds[bounds["controller"] == c]
        ax.plot(b["dt_star"], b["gain_scale"], "k.-", label="gain sweep: boundary ρ = 1")
        ax.set_xscale("log")
        ax.set_yscale("log", base=2)
        ax.set_xlabel("sample time dt [s]")
        ax.set_ylabel("gain factor g (output δu × g) [–]")
        ax.set_title(f"{_label(c)}: ρ_max", fontsize=10)
    if mesh is not None:
        # One colour bar for all the maps (they share the scale): one per map crowded them.
        no_data = "; dark grey: no data" if missing else ""
        label = f"ρ_max (> 1: unstable; colours capped at 1.5{no_data}) [–]"
        fig.colorbar(mesh, ax=list(axes[1:]), shrink=0.6, aspect=30, label=label)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    # In a free cell of the grid if there is one, else below the panels: inside a panel, the
    # legend covered the curves near ρ = 1 and the maps' corners.
    if len(free):
        plots.legend_in_slot(free[0], axes, fontsize=9)
    else:
        plots.legend_below(fig, axes, ncol=3, fontsize=8)
    fig.suptitle(
        f"Study 4 — sampled-data (ZOH) closed loops about zero error along the "
        f"{kind}: largest eigenvalue magnitude"
    )
    return fig


def confirmation_title(confirm) -> str:
    """The confirmation figure's title, computed from its runs (``sampled_confirmation.csv``):
    it says the prediction holds only when every run agrees, and otherwise how many do not
    (the title claimed agreement while 9 of 48 runs disagreed)."""
    head = "Study 4 — simulation near the boundary (nominal plant): "
    n = len(confirm)
    if not n:
        return head + "no dt* found, no runs"
    agree = int(confirm["agrees"].sum())
    if agree == n:
        return head + (
            f"a small initial perturbation decays below dt* and grows above it in all {n} runs"
        )
    bad = confirm[~confirm["agrees"]]
    who = ", ".join(
        f"{_label(c)} {int((bad['controller'] == c).sum())}"
        for c in dict.fromkeys(bad["controller"])
    )
    return head + (
        f"the prediction (decay below dt*, growth above) holds in {agree} of {n} runs; "
        f"{n - agree} disagree ({who})"
    )


def _confirm_figure(traces, boundary, names, confirm):
    cols = min(3, len(names))
    rows = -(-len(names) // cols)
    fig, axes = plots.subplots(rows, cols, figsize=(4.6 * cols + 1.0, 3.9 * rows + 0.8),
                               sharey=True, squeeze=False)  # fmt: skip
    axes = axes.ravel()
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    cmap = plots.get_cmap("coolwarm")
    initial = traces[0][3][0] if traces else None
    for ax, c in zip(axes[: len(names)], names, strict=True):
        mine = [tr for tr in traces if tr[0] == c]
        for _, f, t, sep in mine:
            colour = cmap(0.15 if f < 1 else 0.85)
            alpha = 0.4 + 0.6 * min(1.0, abs(f - 1.0) / 0.3)
            side = "stable" if f < 1 else "unstable"
            label = f"dt = {f:g}·dt* ({side} predicted)"
            ax.semilogy(t, np.maximum(sep, 1e-16), color=colour, alpha=alpha, label=label)
        if initial is not None:
            ax.axhline(initial, color="k", linewidth=0.8, linestyle=":",
                       label="initial separation")  # fmt: skip
        if not mine:
            # Without a boundary there is nothing to run on either side of it: say so, rather
            # than leave an empty frame.
            ax.text(0.5, 0.5, "no dt* found in the sweep:\nno runs on either side of it",
                    transform=ax.transAxes, ha="center", va="center", fontsize=9,
                    color="0.3")  # fmt: skip
            if traces:
                ax.set_xlim(0.0, max(float(tr[2][-1]) for tr in traces))
        ax.set_xlabel("time [s]")
        ax.set_ylabel("|e_perturbed − e| [m, rad]")
        ax.set_title(f"{_label(c)}: {_dt_star_text(boundary.get(c, float('nan')))}",
                     fontsize=10)  # fmt: skip
        ax.grid(True, which="both", alpha=0.3)
    # Every panel runs the same factors: one legend, below, so that it hides no curve.
    plots.legend_below(fig, axes[: len(names)], ncol=3, fontsize=8)
    fig.suptitle("\n".join(textwrap.wrap(confirmation_title(confirm), 110)))
    return fig


# --------------------------------------------------------------------------------------------
# The README text


def _links(files, prefix):
    return ", ".join(f"[`{f}`]({prefix}{f})" for f in files)


def _g(v, digits=3):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a" if v is None or np.isnan(v) else "∞"
    return f"{v:.{digits}g}"


def _disagreement_note(confirm, notes):
    """A sentence on the simulations that disagree with the zero-error prediction, if any.

    Each controller that disagrees may explain why in its own ``linearization_notes``.
    """
    if not len(confirm) or confirm["agrees"].all():
        return ""
    bad = confirm[~confirm["agrees"]]
    runs = ", ".join(f"{_md_label(r.controller)} at {r.factor:g}·dt*" for r in bad.itertuples())
    text = f"**Disagreements**: {runs}. "
    for name in dict.fromkeys(bad["controller"]):
        why = notes.get(name, {}).get("disagreement")
        if why:
            text += why + " "
    return text


def summary_markdown(studies, prefix=""):
    """The studies' README text: what each found, with its numbers and links to its files.

    Parameters
    ----------
    studies : wmrctl.analysis.studies.Studies
    prefix : str
        Prepended to every file link (the report's ``linearization/``).

    Returns
    -------
    str
        Markdown, one ``###`` section per study.
    """
    p, e, c, s = studies.plant, studies.error_dynamics, studies.closed_loop, studies.sampled
    lines = []
    w = p.worst
    lines += [
        "### 1. Plant (eq. 1): `control.linearize` vs the analytic Jacobian",
        "",
        f"At {p.points} points along the reference (reference pose and velocities, the "
        "scenario's Δ), the largest differences are "
        f"{_g(w['max_abs_dA'])} in ∂q̇/∂q, {_g(w['max_abs_dB'])} in ∂q̇/∂u and "
        f"{_g(w['max_abs_dBd'])} in ∂q̇/∂d: "
        + ("within" if p.within_tolerance else "**beyond**")
        + f" the {PLANT_TOLERANCE:g} tolerance (python-control's forward difference, step 1e-6). "
        + _links(FILES["plant"], prefix),
        "",
        "### 2. Error dynamics (eq. 5) about zero error; controllability",
        "",
        "A(t) = [[0, w_r, 0], [−w_r, 0, v_r], [0, 0, 0]], B = [[−1, 0], [0, 0], [0, −1]]; "
        "against a central finite-difference linearisation of the simulated error map (sampled "
        f"plant step, then eq. 4) the largest differences are {_g(e.fd_worst_A)} (A) and "
        f"{_g(e.fd_worst_B)} (B). Along the {e.kind} the Kalman rank of [B AB A²B] is "
        f"{e.min_rank_main} everywhere (smallest singular value {_g(e.min_sv_main)}). "
        f"Along a waypoint reference that starts from rest and stops at "
        f"t = {_g(e.stop_time, 4)} s, the rank drops to 2 at {e.stop_dropped} of "
        f"{e.stop_points} points, and v_r = w_r = 0 at {e.stop_still}: "
        + (
            "the rank drops exactly where the reference stands still"
            if e.drop_exactly_where_still
            else "**the drop and the standstill do not coincide**"
        )
        + (
            f"; the direction lost is e_y (|components| e_x, e_y, e_θ: "
            f"{', '.join(_g(v) for v in e.stop_direction)}): a sideways error cannot be "
            "corrected to first order by v and w when the reference does not move, the "
            "nonholonomic constraint."
            if e.stop_direction is not None
            else "."
        )
        + " "
        + _links(FILES["error_dynamics"], prefix),
        "",
        "### 3. Closed loops about zero error along the reference (continuous, frozen time)",
        "",
        "| controller | states | max Re λ [1/s] | dominant ω_n [rad/s] | dominant ζ | "
        "min ζ (all modes) | analytic vs `control.linearize` | command − (v_r, w_r) at zero "
        "error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, d in c.controllers.items():
        lines.append(
            f"| {d.label} ({d.model}) | {', '.join(d.states)} | "
            f"{_g(d.max_real)} | {_g(d.dominant_wn[0])} … {_g(d.dominant_wn[1])} | "
            f"{_g(d.dominant_zeta[0])} … {_g(d.dominant_zeta[1])} | {_g(d.min_zeta)} | "
            f"{_g(c.ct_check[name])} | {_g(d.equilibrium_residual)} |"
        )
    for name, why in c.no_design.items():
        lines.append(f"| {_label(name)} | {why} at the scenario's dt: no loop to linearise |"
                     + " |" * 6)  # fmt: skip
    own = " ".join(
        d.notes["closed_loop"] for d in c.controllers.values() if d.notes.get("closed_loop")
    )
    lines += [
        "",
        (own + " " if own else "")
        + "Each controller is linearised about zero error (nominal loop on the reference): "
        "analytically where it declares a linearisation, else by `control.linearize` of its "
        "python-control block. The dominant mode is the eigenvalue with the largest real part at "
        "each point; 'analytic vs control.linearize' is the largest distance from an eigenvalue "
        "of the analytic sampled model at the scenario's dt to the nearest eigenvalue of the "
        "model from `control.linearize` of the controller's block (n/a: no analytic one). The "
        "last column is the largest difference between the command at perfect tracking and the "
        "reference's velocities: O(dt·|dv_r/dt|) for a law whose zero error is an equilibrium "
        "of the frozen-time loop (the reference changes within a sample), O(1) for one that has "
        "no trajectory at zero error, whose linearisation is then indicative only. "
        + _links(FILES["closed_loop"], prefix),
        "",
        "### 4. Sampled data (zero-order hold): largest eigenvalue magnitude vs dt and gains",
        "",
        "| controller | ρ_max at the scenario's dt | dt* (ρ_max = 1) | dt* of the ZOH model | "
        "simulations near dt* |",
        "|---|---|---|---|---|",
    ]
    conf = s.confirm
    for name in s.boundary:
        d = conf[conf["controller"] == name] if len(conf) else conf
        if len(d):
            sims = "; ".join(
                f"{r.factor:g}·dt*: growth {_g(r.growth)} ({r.observed})" for r in d.itertuples()
            )
            agree = int(d["agrees"].sum())
            sims += f" — {agree} of {len(d)} agree with the prediction"
        else:
            sims = "no boundary found: no runs on either side of it"
        dt_max = s.dt_max
        loop = s.boundary[name]
        missing = s.boundary_missing.get(name, f"none found up to {dt_max:g} s")
        lines.append(
            f"| {_md_label(name)} | {_g(s.rho_at_dt[name], 6)} | "
            f"{boundary_text(loop, dt_max) if np.isfinite(loop) else missing} | "
            f"{boundary_text(s.boundary_zoh[name], dt_max)} | {sims} |"
        )
    bounds = s.bounds
    dt_max = s.dt_max
    per_gain = "; ".join(
        f"{_md_label(n)}: "
        + ", ".join(
            f"g = {r.gain_scale:g} → {boundary_text(r.dt_star, dt_max, 3)}"
            for r in bounds[bounds["controller"] == n].itertuples()
        )
        for n in s.boundary
    )
    own = " ".join(d["sampled"] for d in s.notes.values() if d.get("sampled"))
    lines += [
        "",
        f"Scenario dt = {s.dt:g} s. ρ_max at the scenario's dt is that of the one "
        "linearisation of the sampled loop (`control.linearize` of the python-control closed "
        "loop about perfect tracking by the nominal loop, Δ = 0, d = 0, in error coordinates: "
        "the map behind the `unstable` run status), maximised over its check samples; dt* is "
        "where the same map, maximised over "
        f"{NUMERIC_POINTS} points spread along the reference and those of extreme v_r, |w_r|, "
        "reaches ρ = 1. Φ is the ZOH model of the "
        "same loop about the same point (frozen time, the reference's turn within a sample "
        "ignored), maximised over the points along the reference; it gives the gain sweep. "
        "Boundary dt* of Φ for a common factor g on the "
        f"linearised controller output (δu = g (D δe + H ζ)): {per_gain}. "
        + (own + " " if own else "")
        + "The loop's own linearisation gives the same spectral radius as Φ to "
        f"{_g(s.loop_check_worst_small_dt)} at the scenario's dt and "
        f"{_g(s.loop_check_worst)} at worst (at 0.8·dt*, where the reference turns "
        "noticeably within one sample). Simulations: the nominal loop at dt = f·dt*, from the "
        "reference pose and from 1 mm, 1 mm, 1 mrad off it; growth = largest separation of "
        "the two runs' errors over the final quarter / their initial separation (< 1: the "
        "perturbation decays, locally stable). "
        + _disagreement_note(conf, s.notes)
        + _no_design_note(s.no_design)
        + _links(FILES["sampled"], prefix),
    ]
    return "\n".join(lines)


def no_design_lines(no_design):
    """One line per controller with a dt of no design: the first such dt's finding, and how
    many dt of the study had none (``{controller: {dt: message}}``, study 4's ``no_design``)."""
    out = []
    for name, found in no_design.items():
        first = next(iter(found.values()))
        more = f" (and at {len(found) - 1} more dt of the study)" if len(found) > 1 else ""
        out.append(f"{name}: {first}{more}")
    return out


def _no_design_note(no_design):
    """A sentence on the dt at which a controller has no design, if any (a finding)."""
    if not no_design:
        return ""
    parts = []
    for name, found in no_design.items():
        dts = ", ".join(f"{dt:.4g} s" for dt in found)
        parts.append(f"{_label(name)} at dt = {dts} ({next(iter(found.values()))})")
    return (
        "**No design**: "
        + "; ".join(parts)
        + ". There the controller cannot be built (its ρ is left blank in the tables and "
        "figures): a property of that dt, on neither side of a boundary. "
    )
