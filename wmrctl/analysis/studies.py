"""The four linearisation studies (``wmrctl linearize``, ``analyses/lin_*.py``, the report).

Each study computes with :mod:`wmrctl.analysis.linearize`, writes its CSV tables and PNG
figures into a folder and returns a summary dict (the numbers that its README paragraph quotes,
and its file names):

1. :func:`plant_study`: ``control.linearize`` of the continuous plant along the reference
   against the analytic Jacobian of eq. (1).
2. :func:`error_dynamics_study`: A(t), B(t) of eq. (5) about zero error along the scenario's
   reference and along a reference that starts from rest and stops (the built-in waypoints), the
   finite-difference check against the simulated error map, and the controllability rank.
3. :func:`closed_loop_study`: eigenvalues of every registered controller's closed loop along
   the reference (analytic model where the controller has one, else ``control.linearize`` of
   its block; the two are checked against each other where both exist), with the local natural
   frequency and damping.
4. :func:`sampled_data_study`: the ZOH closed loop's spectral radius against dt and a common
   gain factor, the dt beyond which each controller loses local stability, a check against the
   one linearisation of the sampled loop (:func:`wmrctl.analysis.stability.sampled_error_map`,
   the map of the ``unstable`` run status, same operating point: perfect tracking by the
   nominal loop), and simulations on both sides of the boundary.

Tables have one row per controller and figures one curve per controller, labelled and styled
from the controller's ``label`` and ``style``; a controller's own remarks on its linearisation
come from its optional ``linearization_notes`` hook. No controller is known here by name.

:func:`run_all` runs all four; :func:`summary_markdown` turns their summaries into the README
text. Every number in that text comes from the summaries.

Decisions
---------
* Points along the reference: 121 (31 with ``quick``) evenly over the run's duration.
* Gain sweep: one common factor g on the linearised controller's output, δu = g (D δe + H ζ)
  (for the paper's pair: every feedback gain, k_x, k_y, k_θ or k_v, k_w); g in 0.25 … 4
  (0.5 … 2 with ``quick``).
* Confirmation by simulation: near the boundary dt*, at dt = f·dt* for f on both sides, the
  nominal loop is run twice, from the reference pose and from 1 mm, 1 mm, 1 mrad off it (every
  coordinate, so that every mode is excited). Local stability means the two runs' posture
  errors converge: the *growth* (largest separation over the final quarter of the run divided
  by the initial separation) is < 1. Comparing two runs, rather than one
  run against zero error, measures stability of the orbit the sampled loop actually follows (at
  large dt even a stable loop keeps a tracking error from holding the command while the
  reference turns).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pandas as pd

from ..controllers.guarded import guard
from ..core.trajectory import _STILL_SPEED_SQ as STILL_SPEED_SQ
from ..core.trajectory import make_reference
from ..registry import controller_names, get_controller
from ..reporting import plots
from ..reporting.text import markdown
from ..scenario import with_overrides
from ..scenario.schema import NoDesignError
from ..systems.diagram import closed_loop
from . import linearize as L
from . import stability as S

#: Initial pose offset [m, m, rad] of the perturbed confirmation run: every coordinate, so that
#: every mode is excited (on a straight reference e_x decouples from e_y, e_θ).
PERTURBATION = (1e-3, 1e-3, 1e-3)
#: dt factors f (dt = f·dt*) of the confirmation runs.
CONFIRM_FACTORS = (0.7, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.3)
QUICK_CONFIRM_FACTORS = (0.8, 1.2)
GAIN_SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)
QUICK_GAIN_SCALES = (0.5, 1.0, 2.0)
#: The plant linearisation must match the analytic Jacobian to this [1/s, -].
PLANT_TOLERANCE = 1e-6
#: Largest sample time [s] of study 4's dt sweep: "no boundary found up to" this.
DT_SEARCH_MAX = 10.0
#: Colour of "no data" in the ρ maps (ρ = 1 is white there).
NO_DATA_COLOUR = "0.3"


def _points(scenario, quick):
    return np.linspace(0.0, scenario.simulation.duration, 31 if quick else 121)


def _save(fig, folder, name):
    plots.save(fig, Path(folder) / name)
    return name


def _csv(df, folder, name):
    df.to_csv(Path(folder) / name, index=False, float_format="%.10g")
    return name


def _specs(controllers):
    """The controllers studied: the given names (each checked) or every registered one."""
    names = controller_names() if controllers is None else controllers
    return [get_controller(c) for c in names]


def _label(controller):
    # For figures: a plug-in's label is the user's text, never mathtext.
    return plots.label(controller)


def _md_label(controller):
    # For the README: the label as literal Markdown.
    return markdown(get_controller(controller).label)


def _colour(controller):
    # The registry's colour, or the fixed fallback cycle for a controller that declares none.
    return plots.style(controller)["color"]


#: Largest number of points a controller without an analytic linearisation is studied at in
#: the dt sweeps (each point costs one control.linearize per dt).
NUMERIC_POINTS = 16


def _sweep_points(spec, times):
    if spec.analysis.linearization is not None or times.size <= NUMERIC_POINTS:
        return times
    return times[np.linspace(0, times.size - 1, NUMERIC_POINTS).round().astype(int)]


def _notes(spec, scenario, times):
    """The controller's own remarks on its linearisation (``spec.analysis.notes``)."""
    if spec.analysis.notes is None:
        return {}
    r = L.reference_of(scenario)(times)
    _, g = L._gains(spec, scenario, None)
    setup = L._setup(spec, scenario, scenario.simulation.dt)
    v = np.broadcast_to(r.v, times.shape)
    w = np.broadcast_to(r.w, times.shape)
    return dict(guard(spec, "linearization_notes", spec.analysis.notes, g, setup, v, w))


# --------------------------------------------------------------------------------------------
# 1. Plant


def plant_study(scenario, folder, quick=False):
    """Study 1: the continuous plant linearised by python-control vs eq. (1)'s Jacobian."""
    times = np.linspace(0.0, scenario.simulation.duration, 13 if quick else 25)
    table = L.plant_linearization(scenario, times)
    files = [_csv(table, folder, "plant_jacobian.csv")]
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
    worst = {c: float(table[c].max()) for c in ("max_abs_dA", "max_abs_dB", "max_abs_dBd")}
    ax.set_ylim(top=10.0 * max(PLANT_TOLERANCE, *worst.values()))
    ax.grid(True, which="both", alpha=0.3)
    plots.legend_below(fig, ax, ncol=4)
    ax.set_title("Study 1 — plant (eq. 1): control.linearize vs the analytic Jacobian")
    files.append(_save(fig, folder, "plant_jacobian.png"))
    return {"points": len(table), "worst": worst, "files": files}


# --------------------------------------------------------------------------------------------
# 2. Error dynamics


def stopping_reference(scenario):
    """A reference that starts from rest and stops: the built-in waypoints, 5 s past the stop."""
    stop = with_overrides(scenario, {"reference": {"kind": "waypoints"}})
    ref = make_reference(stop.reference, 1.0)
    horizon = ref.end_time + 5.0
    return make_reference(stop.reference, horizon), horizon


def error_dynamics_study(scenario, folder, quick=False):
    """Study 2: A(t), B(t) of eq. (5), their FD check and the controllability rank."""
    n = 31 if quick else 121
    substeps = scenario.simulation.substeps
    ref = L.reference_of(scenario)
    main = L.error_dynamics_table(
        ref, _points(scenario, quick), scenario.reference.kind, substeps, 1 if quick else 4
    )
    stop_ref, horizon = stopping_reference(scenario)
    # Include the instants where the waypoint reference starts (t = 0) and stops exactly.
    t_stop = np.union1d(np.linspace(0.0, horizon, n), [stop_ref.end_time])
    stop = L.error_dynamics_table(
        stop_ref, t_stop, "waypoints (stops)", substeps, 1 if quick else 4
    )
    table = pd.concat([main, stop], ignore_index=True)
    files = [_csv(table, folder, "error_dynamics.csv")]

    fig, axes = plots.subplots(3, 2, figsize=(11.5, 7.6), sharex="col")
    for col, (name, df) in enumerate(((scenario.reference.kind, main), ("waypoints", stop))):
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
    files.append(_save(fig, folder, "error_dynamics.png"))

    # "Stands still" as the reference defines it (below its speed threshold w_r is set to 0).
    still = (stop["v_ref"] ** 2 <= STILL_SPEED_SQ) & (stop["w_ref"] == 0)
    dropped = stop["rank"] < 3
    return {
        "kind": scenario.reference.kind,
        "min_rank_main": int(main["rank"].min()),
        "min_sv_main": float(main["sv_3"].min()),
        "stop_points": int(len(stop)),
        "stop_dropped": int(dropped.sum()),
        "stop_still": int(still.sum()),
        "drop_exactly_where_still": bool((dropped == still).all()),
        "stop_time": float(stop_ref.end_time),
        "stop_direction": stop.loc[dropped, ["dir_e_x", "dir_e_y", "dir_e_theta"]]
        .abs()
        .max()
        .tolist()
        if dropped.any()
        else None,
        "fd_worst_A": float(np.nanmax(table["fd_max_abs_dA"])),
        "fd_worst_B": float(np.nanmax(table["fd_max_abs_dB"])),
        "files": files,
    }


# --------------------------------------------------------------------------------------------
# 3. Closed loops, continuous


def closed_loop_study(scenario, folder, quick=False, controllers=None):
    """Study 3: eigenvalues, natural frequency and damping of every linearised closed loop.

    ``controllers``: names (default every registered controller). A controller with an analytic
    linearisation is checked against ``control.linearize`` of its own block
    (:func:`wmrctl.analysis.linearize.numeric_linearization`): the largest distance from an
    eigenvalue of the analytic sampled model Φ at the scenario's dt to the nearest of the
    numeric one, over the points.
    """
    times = _points(scenario, quick)
    r = L.reference_of(scenario)(times)
    v_ref, w_ref = np.broadcast_to(r.v, times.shape), np.broadcast_to(r.w, times.shape)
    dt = scenario.simulation.dt
    specs = _specs(controllers)
    rows, summary, checks, no_design = [], {}, {}, {}
    for spec in specs:
        c = spec.name
        try:
            M = L.closed_loop_matrix(scenario, c, times)
            if spec.analysis.linearization is not None:
                Pa = L.sampled_closed_loop(scenario, c, times, dt)
                Pn = L.sampled_closed_loop(scenario, c, times, dt, numeric=True)
                checks[c] = max(L.match_eigenvalues(a, n) for a, n in zip(Pa, Pn, strict=True))
            else:
                checks[c] = float("nan")
            residual = L.equilibrium_residual(scenario, c, times)
        except NoDesignError as exc:
            # No design at the scenario's dt (e.g. no stabilising LQR): a finding, said in the
            # text; the controller has no loop to linearise here.
            no_design[c] = str(exc)
            continue
        lam = L.sorted_eigenvalues(M)
        wn, zeta = L.modes(lam)
        for j in range(lam.shape[1]):
            rows.append(
                pd.DataFrame(
                    {
                        "controller": c, "time": times, "v_ref": v_ref, "w_ref": w_ref, "mode": j,
                        "real": lam[:, j].real, "imag": lam[:, j].imag, "wn": wn[:, j],
                        "zeta": zeta[:, j],
                    }
                )
            )  # fmt: skip
        dom = np.argmax(lam.real, axis=1)
        pick = np.arange(times.size)
        with np.errstate(all="ignore"):
            summary[c] = {
                "label": spec.label,
                "model": "analytic"
                if spec.analysis.linearization is not None
                else "control.linearize",
                "max_real": float(lam.real.max()),
                "dominant_wn": (float(wn[pick, dom].min()), float(wn[pick, dom].max())),
                "dominant_zeta": (_nanmin(zeta[pick, dom]), _nanmax(zeta[pick, dom])),
                "min_zeta": _nanmin(zeta),
                "wn": (float(wn.min()), float(wn.max())),
                "states": L.state_labels(c, scenario),
                "notes": _notes(spec, scenario, times),
                "equilibrium_residual": residual,
            }
    columns = ["controller", "time", "v_ref", "w_ref", "mode", "real", "imag", "wn", "zeta"]
    table = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=columns)
    files = [_csv(table, folder, "closed_loop_eigenvalues.csv")]
    modes = pd.DataFrame(
        [
            {
                "controller": c, "states": " ".join(s["states"]), "max_real_eig": s["max_real"],
                "dominant_wn_min": s["dominant_wn"][0], "dominant_wn_max": s["dominant_wn"][1],
                "dominant_zeta_min": s["dominant_zeta"][0],
                "dominant_zeta_max": s["dominant_zeta"][1], "min_zeta_all_modes": s["min_zeta"],
                "model": s["model"], "max_eig_analytic_minus_ct_linearize": checks[c],
                "command_residual_at_perfect_tracking": s["equilibrium_residual"],
            }
            for c, s in summary.items()
        ]
    )  # fmt: skip
    files.append(_csv(modes, folder, "closed_loop_modes.csv"))

    fig = _eigenvalue_figure(table, list(summary), scenario.reference.kind)
    files.append(_save(fig, folder, "closed_loop_eigenvalues.png"))
    return {"controllers": summary, "ct_check": checks, "no_design": no_design, "files": files}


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


def _confirm_scenario(scenario, dt, offset):
    """The nominal loop at sample time dt, starting ``offset`` (3,) from the reference pose."""
    r0 = make_reference(scenario.reference, scenario.simulation.duration)(0.0)
    n = max(8, round(scenario.simulation.duration / dt))
    return with_overrides(
        L.nominal(scenario),
        {
            "simulation.dt": dt,
            "simulation.duration": n * dt,
            "simulation.initial_pose": [
                float(r0.x) + offset[0],
                float(r0.y) + offset[1],
                float(r0.theta) + offset[2],
            ],
        },
    )


def _nanmin(a):
    a = np.asarray(a, dtype=float)
    return float(np.nanmin(a)) if np.isfinite(a).any() else float("nan")


def _nanmax(a):
    a = np.asarray(a, dtype=float)
    return float(np.nanmax(a)) if np.isfinite(a).any() else float("nan")


def perturbation_growth(scenario, controller, dt, engine="interconnect"):
    """Growth of a small initial perturbation of the sampled nominal loop at sample time dt.

    Returns
    -------
    growth : float
        Largest separation of the two runs' posture errors over the final quarter of the run,
        divided by their initial separation (:data:`PERTURBATION`; inf if a run diverged).
    time : numpy.ndarray
    separation : numpy.ndarray
        |e_perturbed − e_on_reference| at every sample [m, rad combined].
    statuses : tuple of str
    """
    from ..engines.simulate import simulate

    runs = [
        simulate(_confirm_scenario(scenario, dt, off), controller, engine=engine)
        for off in ((0.0, 0.0, 0.0), PERTURBATION)
    ]
    e = [r.timeseries[["e_x", "e_y", "e_theta"]].to_numpy() for r in runs]
    sep = np.linalg.norm(e[1] - e[0], axis=1)
    t = runs[0].timeseries["time"].to_numpy()
    final = t >= t[-1] - 0.25 * (t[-1] - t[0])
    diverged = any(r.status == "diverged" for r in runs) or not np.all(np.isfinite(sep[final]))
    growth = float("inf") if diverged else float(np.max(sep[final]) / sep[0])
    return growth, t, sep, tuple(r.status for r in runs)


def _loop_boundary(scenario, controller, times, dt_zoh):
    """dt* of the one sampled-loop map, searched around the ZOH model's ``dt_zoh``.

    The map is evaluated at :data:`NUMERIC_POINTS` of the study's points spread over the run
    plus those of extreme v_r, |w_r|, among the points at least one (largest searched) sample
    from the start and two from the end of the run.
    """
    if not np.isfinite(dt_zoh):
        return float("nan")
    for lo, hi in ((0.8, 1.25), (0.5, 2.0)):
        lo, hi = lo * dt_zoh, hi * dt_zoh
        end = scenario.simulation.duration
        inner = times[(times >= hi) & (times <= end - 2 * hi)]
        if inner.size == 0:
            return float("nan")
        if inner.size > NUMERIC_POINTS:
            # Spread, plus the points of extreme v_r, |w_r| (where the boundary usually is).
            r = L.reference_of(scenario)(inner)
            v = np.abs(np.broadcast_to(r.v, inner.shape))
            w = np.abs(np.broadcast_to(r.w, inner.shape))
            pick = np.linspace(0, inner.size - 1, NUMERIC_POINTS).round().astype(int)
            extremes = [np.argmax(v), np.argmin(v), np.argmax(w), np.argmax(v * w)]
            inner = inner[np.unique(np.concatenate([pick, extremes]))]
        dt_star = S.stability_boundary(scenario, controller, inner, lo, hi)
        if np.isfinite(dt_star):
            return dt_star
    return float("nan")


def sampled_data_study(scenario, folder, quick=False, engine="interconnect", controllers=None):
    """Study 4: local stability of the sampled loops against dt and the gains.

    ``controllers``: names (default every registered controller). The dt sweep uses the
    frozen-time ZOH model (:func:`wmrctl.analysis.linearize.sampled_closed_loop`, analytic or
    numeric controller model; at most :data:`NUMERIC_POINTS` points for a numeric one) and
    gives the gain-sweep boundaries and a first dt*. The boundary dt* reported (``boundary``)
    and ρ at the scenario's dt are those of the one linearisation of the sampled loop
    (:func:`wmrctl.analysis.stability.stability_boundary`, searched around the ZOH dt*;
    :func:`wmrctl.analysis.stability.sampled_stability`, the number behind the ``unstable`` run
    status); the ZOH dt* is ``boundary_zoh``, and the ZOH model is checked against the loop map
    at the scenario's dt and at 0.8·dt*.
    """
    times = _points(scenario, quick)
    reference = L.reference_of(scenario)
    dt0 = scenario.simulation.dt
    grid = np.geomspace(min(0.005, dt0), DT_SEARCH_MAX, 25 if quick else 90)
    scales = QUICK_GAIN_SCALES if quick else GAIN_SCALES
    specs = _specs(controllers)
    rho_rows, bound_rows = [], []
    boundary, boundary_zoh, at_dt, at_dt_zoh, notes = {}, {}, {}, {}, {}
    # {controller: {dt: message}}: the dt at which it has no design (e.g. no stabilising LQR),
    # findings about those dt; their ρ is NaN and they are on neither side of a boundary.
    no_design = {}
    for spec in specs:
        c = spec.name
        pts = _sweep_points(spec, times)
        for g in scales:
            dt_star, rho = L.stability_boundary(scenario, c, pts, grid, g, reference)
            rho_rows.append(
                pd.DataFrame({"controller": c, "gain_scale": g, "dt": grid, "rho_max": rho})
            )
            bound_rows.append({"controller": c, "gain_scale": g, "dt_star": dt_star})
            if g == 1.0:
                boundary[c] = dt_star
                no_design[c] = L.design_failures(scenario, c, pts, grid[np.isnan(rho)])
        boundary_zoh[c] = boundary[c]
        boundary[c] = _loop_boundary(scenario, c, times, boundary_zoh[c])
        at_dt_zoh[c] = float(np.max(L.rho_along(scenario, c, pts, dt0, 1.0, reference)))
        try:
            stab = S.sampled_stability(scenario, c)
            at_dt[c] = stab.worst[1] if stab is not None else float("nan")
            notes[c] = _notes(spec, scenario, times)
        except NoDesignError as exc:
            at_dt[c] = float("nan")
            notes[c] = {}
            no_design[c][float(dt0)] = str(exc)
    rho_table = pd.concat(rho_rows, ignore_index=True)
    bounds = pd.DataFrame(bound_rows)
    files = [
        _csv(rho_table, folder, "sampled_rho.csv"),
        _csv(bounds, folder, "sampled_boundary.csv"),
    ]

    # The one linearisation of the sampled loop against the ZOH model, same operating point.
    check_rows = []
    check_times = times[:: max(1, times.size // (6 if quick else 12))]
    for spec in specs:
        c = spec.name
        for dt in (dt0, 0.8 * boundary[c]) if np.isfinite(boundary[c]) else (dt0,):
            n = max(2, round(scenario.simulation.duration / dt))
            sc = with_overrides(
                S.nominal(scenario), {"simulation.dt": dt, "simulation.duration": dt * n}
            )
            try:
                # The loop's first-use check runs the law once: no design there is a finding.
                loop = closed_loop(sc, c)
            except NoDesignError as exc:
                no_design[c][float(dt)] = str(exc)
                continue
            ref_sc = L.reference_of(sc)
            for t in check_times:
                k = int(round(t / dt))
                if not 1 <= k < sc.n_samples - 1:
                    continue
                try:
                    rho_loop = S.spectral_radius(S.sampled_error_map(sc, c, k, loop=loop,
                                                                     reference=ref_sc))  # fmt: skip
                except NoDesignError as exc:
                    no_design[c][float(dt)] = str(exc)
                    break
                rho_zoh = float(L.rho_along(scenario, c, [k * dt], dt, 1.0, reference)[0])
                check_rows.append(
                    {"controller": c, "dt": dt, "time": k * dt, "rho_loop": rho_loop,
                     "rho_zoh": rho_zoh, "abs_diff": abs(rho_loop - rho_zoh)}
                )  # fmt: skip
    check = pd.DataFrame(check_rows, columns=["controller", "dt", "time", "rho_loop", "rho_zoh",
                                              "abs_diff"])  # fmt: skip
    files.append(_csv(check, folder, "sampled_loop_check.csv"))

    # Simulations on both sides of the boundary.
    factors = QUICK_CONFIRM_FACTORS if quick else CONFIRM_FACTORS
    confirm_rows, traces = [], []
    for spec in specs:
        c = spec.name
        if not np.isfinite(boundary[c]):
            continue
        for f in factors:
            dt = f * boundary[c]
            try:
                growth, t, sep, statuses = perturbation_growth(scenario, c, dt, engine)
            except NoDesignError as exc:
                no_design[c][float(dt)] = str(exc)
                continue
            predicted = "stable" if f < 1 else "unstable"
            observed = "stable" if growth < 1 else "unstable"
            confirm_rows.append(
                {"controller": c, "factor": f, "dt": dt, "predicted": predicted,
                 "growth": growth, "observed": observed, "agrees": predicted == observed,
                 "status_on_reference": statuses[0], "status_perturbed": statuses[1]}
            )  # fmt: skip
            traces.append((c, f, t, sep))
    confirm = pd.DataFrame(
        confirm_rows,
        columns=["controller", "factor", "dt", "predicted", "growth", "observed", "agrees",
                 "status_on_reference", "status_perturbed"],
    )  # fmt: skip
    files.append(_csv(confirm, folder, "sampled_confirmation.csv"))

    names = [spec.name for spec in specs]
    files.append(
        _save(
            _rho_figure(rho_table, bounds, boundary, dt0, scenario, names),
            folder,
            "sampled_rho.png",
        )  # fmt: skip
    )
    files.append(
        _save(_confirm_figure(traces, boundary, names, confirm), folder, "sampled_confirmation.png")
    )
    small = check.loc[check["dt"] == dt0, "abs_diff"]
    return {
        "dt": dt0,
        "dt_max": float(grid[-1]),
        "boundary": boundary,
        "boundary_missing": {
            c: _missing_boundary(boundary_zoh[c], float(grid[-1]), scenario)
            for c in boundary
            if not np.isfinite(boundary[c])
        },
        "no_design": {c: dict(sorted(d.items())) for c, d in no_design.items() if d},
        "boundary_zoh": boundary_zoh,
        "rho_at_dt": at_dt,
        "rho_zoh_at_dt": at_dt_zoh,
        "notes": notes,
        "bounds": bounds,
        "loop_check_worst": float(check["abs_diff"].max()) if len(check) else float("nan"),
        "loop_check_worst_small_dt": float(small.max()) if len(small) else float("nan"),
        "confirm": confirm,
        "files": files,
    }


def _missing_boundary(dt_zoh, dt_max, scenario):
    """Why the loop map's dt* is missing, for text: where it was searched and found none."""
    if not np.isfinite(dt_zoh):
        return f"no boundary found up to {dt_max:.4g} s"
    text = f"no boundary found within 0.5–2 × the ZOH model's dt* = {dt_zoh:.4g} s"
    if scenario.simulation.duration < 6.0 * dt_zoh:
        # _loop_boundary needs points one searched sample from the start, two from the end.
        text += f" (the {scenario.simulation.duration:g} s run is short for that search)"
    return text


def _dt_star_text(dt_star, up_to=DT_SEARCH_MAX):
    return f"dt* = {dt_star:.3g} s" if np.isfinite(dt_star) else f"no dt* up to {up_to:g} s"


def boundary_text(dt_star, up_to, digits=4):
    """A boundary dt* for text: ``"0.1234 s"``, or ``"none found up to 10 s"`` (never "nan")."""
    if np.isfinite(dt_star):
        return f"{dt_star:.{digits}g} s"
    return f"none found up to {up_to:.{digits}g} s"


def _rho_figure(rho_table, bounds, boundary, dt0, scenario, names):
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
        f"{scenario.reference.kind}: largest eigenvalue magnitude"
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
# All four, and their text


def run_all(scenario, folder, quick=False, engine="interconnect", progress=None, controllers=None):
    """Run the four studies into ``folder`` (created if missing); return their summaries.

    ``controllers``: the names studied in studies 3 and 4 (default every registered one).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    out = {}
    say("study 1: plant")
    out["plant"] = plant_study(scenario, folder, quick)
    say("study 2: error dynamics")
    out["error_dynamics"] = error_dynamics_study(scenario, folder, quick)
    say("study 3: closed loops")
    out["closed_loop"] = closed_loop_study(scenario, folder, quick, controllers)
    say("study 4: sampled data")
    out["sampled"] = sampled_data_study(scenario, folder, quick, engine, controllers)
    (folder / "README.md").write_text(
        f"# Linearisation studies: {markdown(scenario.name)}\n\n" + summary_markdown(out) + "\n",
        encoding="utf-8",
    )
    return out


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


def summary_markdown(summary, prefix=""):
    """The studies' README text: what each found, with its numbers and links to its files."""
    p, e, c, s = (summary[k] for k in ("plant", "error_dynamics", "closed_loop", "sampled"))
    lines = []
    w = p["worst"]
    ok = max(w.values()) <= PLANT_TOLERANCE
    lines += [
        "### 1. Plant (eq. 1): `control.linearize` vs the analytic Jacobian",
        "",
        f"At {p['points']} points along the reference (reference pose and velocities, the "
        "scenario's Δ), the largest differences are "
        f"{_g(w['max_abs_dA'])} in ∂q̇/∂q, {_g(w['max_abs_dB'])} in ∂q̇/∂u and "
        f"{_g(w['max_abs_dBd'])} in ∂q̇/∂d: "
        + ("within" if ok else "**beyond**")
        + f" the {PLANT_TOLERANCE:g} tolerance (python-control's forward difference, step 1e-6). "
        + _links(p["files"], prefix),
        "",
        "### 2. Error dynamics (eq. 5) about zero error; controllability",
        "",
        "A(t) = [[0, w_r, 0], [−w_r, 0, v_r], [0, 0, 0]], B = [[−1, 0], [0, 0], [0, −1]]; "
        "against a central finite-difference linearisation of the simulated error map (sampled "
        f"plant step, then eq. 4) the largest differences are {_g(e['fd_worst_A'])} (A) and "
        f"{_g(e['fd_worst_B'])} (B). Along the {e['kind']} the Kalman rank of [B AB A²B] is "
        f"{e['min_rank_main']} everywhere (smallest singular value {_g(e['min_sv_main'])}). "
        f"Along a waypoint reference that starts from rest and stops at "
        f"t = {_g(e['stop_time'], 4)} s, the rank drops to 2 at {e['stop_dropped']} of "
        f"{e['stop_points']} points, and v_r = w_r = 0 at {e['stop_still']}: "
        + (
            "the rank drops exactly where the reference stands still"
            if e["drop_exactly_where_still"]
            else "**the drop and the standstill do not coincide**"
        )
        + (
            f"; the direction lost is e_y (|components| e_x, e_y, e_θ: "
            f"{', '.join(_g(v) for v in e['stop_direction'])}): a sideways error cannot be "
            "corrected to first order by v and w when the reference does not move, the "
            "nonholonomic constraint."
            if e["stop_direction"] is not None
            else "."
        )
        + " "
        + _links(e["files"], prefix),
        "",
        "### 3. Closed loops about zero error along the reference (continuous, frozen time)",
        "",
        "| controller | states | max Re λ [1/s] | dominant ω_n [rad/s] | dominant ζ | "
        "min ζ (all modes) | analytic vs `control.linearize` | command − (v_r, w_r) at zero "
        "error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, d in c["controllers"].items():
        lines.append(
            f"| {d['label']} ({d['model']}) | {', '.join(d['states'])} | "
            f"{_g(d['max_real'])} | {_g(d['dominant_wn'][0])} … {_g(d['dominant_wn'][1])} | "
            f"{_g(d['dominant_zeta'][0])} … {_g(d['dominant_zeta'][1])} | {_g(d['min_zeta'])} | "
            f"{_g(c['ct_check'][name])} | {_g(d['equilibrium_residual'])} |"
        )
    for name, why in c.get("no_design", {}).items():
        lines.append(f"| {_label(name)} | {why} at the scenario's dt: no loop to linearise |"
                     + " |" * 6)  # fmt: skip
    own = " ".join(
        d["notes"]["closed_loop"]
        for d in c["controllers"].values()
        if d["notes"].get("closed_loop")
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
        + _links(c["files"], prefix),
        "",
        "### 4. Sampled data (zero-order hold): largest eigenvalue magnitude vs dt and gains",
        "",
        "| controller | ρ_max at the scenario's dt | dt* (ρ_max = 1) | dt* of the ZOH model | "
        "simulations near dt* |",
        "|---|---|---|---|---|",
    ]
    conf = s["confirm"]
    for name in s["boundary"]:
        d = conf[conf["controller"] == name] if len(conf) else conf
        if len(d):
            sims = "; ".join(
                f"{r.factor:g}·dt*: growth {_g(r.growth)} ({r.observed})" for r in d.itertuples()
            )
            agree = int(d["agrees"].sum())
            sims += f" — {agree} of {len(d)} agree with the prediction"
        else:
            sims = "no boundary found: no runs on either side of it"
        # Summaries written before these keys existed searched up to 10 s.
        dt_max = s.get("dt_max", DT_SEARCH_MAX)
        loop = s["boundary"][name]
        missing = s.get("boundary_missing", {}).get(name, f"none found up to {dt_max:g} s")
        lines.append(
            f"| {_md_label(name)} | {_g(s['rho_at_dt'][name], 6)} | "
            f"{boundary_text(loop, dt_max) if np.isfinite(loop) else missing} | "
            f"{boundary_text(s['boundary_zoh'][name], dt_max)} | {sims} |"
        )
    bounds = s["bounds"]
    dt_max = s.get("dt_max", DT_SEARCH_MAX)
    per_gain = "; ".join(
        f"{_md_label(n)}: "
        + ", ".join(
            f"g = {r.gain_scale:g} → {boundary_text(r.dt_star, dt_max, 3)}"
            for r in bounds[bounds["controller"] == n].itertuples()
        )
        for n in s["boundary"]
    )
    own = " ".join(d["sampled"] for d in s["notes"].values() if d.get("sampled"))
    lines += [
        "",
        f"Scenario dt = {s['dt']:g} s. ρ_max at the scenario's dt is that of the one "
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
        f"{_g(s['loop_check_worst_small_dt'])} at the scenario's dt and "
        f"{_g(s['loop_check_worst'])} at worst (at 0.8·dt*, where the reference turns "
        "noticeably within one sample). Simulations: the nominal loop at dt = f·dt*, from the "
        "reference pose and from 1 mm, 1 mm, 1 mrad off it; growth = largest separation of "
        "the two runs' errors over the final quarter / their initial separation (< 1: the "
        "perturbation decays, locally stable). "
        + _disagreement_note(conf, s["notes"])
        + _no_design_note(s.get("no_design", {}))
        + _links(s["files"], prefix),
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
