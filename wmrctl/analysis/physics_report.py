"""Kinematic plant vs MuJoCo physics plant, side by side, for any registered controllers.

The paper's plant is the kinematic unicycle of eq. (1); the MuJoCo plant
(:mod:`wmrctl.systems.mujoco_plant`) adds mass, wheel servos of finite gain and torque, and
frictional contacts that can slip. This module runs (or takes) controllers (by default the
paper's pair) on both plants of one scenario and shows them side by side: a table
(:func:`comparison_table`, one row per controller and plant) and a figure
(:func:`comparison_figure`: paths, position error and sideways speed, one column per
controller). :func:`write_comparison` writes both into an output folder;
``wmrctl compare --plant mujoco`` and the report call it.

Besides the tracking metrics of :mod:`wmrctl.core.metrics`, the table has ``lateral_speed_rms``
[m/s], the RMS sideways speed of the axle midpoint estimated from consecutive poses. A robot
whose wheels roll without slipping has none, so on the MuJoCo plant it measures wheel slip
(plus whatever sideways push the disturbance force achieves against friction); on the
kinematic plant it is exactly the sideways part of the velocity disturbance d(t), which that
model adds to the motion directly.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..registry import controller_names, default_controllers, get_controller
from ..scenario import with_overrides

__all__ = [
    "PLANTS",
    "TABLE_COLUMNS",
    "comparison_figure",
    "comparison_table",
    "lateral_speed",
    "plant_scenario",
    "report_section",
    "run_comparison",
    "summary",
    "write_comparison",
]

#: The two plants, in table and legend order.
PLANTS = ("kinematic", "mujoco")
PLANT_LABELS = {"kinematic": "kinematic plant (eq. 1)", "mujoco": "MuJoCo physics plant"}
PLANT_STYLE = {
    "kinematic": {"color": "tab:blue", "linewidth": 1.5},
    "mujoco": {"color": "tab:orange", "linewidth": 1.5, "linestyle": (0, (5, 1.5))},
}

#: Metric columns of the side-by-side table, after ``controller, plant, status``.
TABLE_COLUMNS = (
    "rmse_err_x",
    "rmse_err_y",
    "maxabs_err_x",
    "maxabs_err_y",
    "rmse_ss_err_x",
    "rmse_ss_err_y",
    "settle_err_x",
    "settle_err_y",
    "iae_e_theta",
    "effort_v",
    "effort_w",
    "lateral_speed_rms",
)


def plant_scenario(scenario, plant):
    """``scenario`` with ``[plant] model`` set to ``plant``; every other key unchanged."""
    return with_overrides(scenario, {"plant.model": plant})


def lateral_speed(timeseries) -> np.ndarray:
    """Sideways speed [m/s] of the axle midpoint over each sample, from consecutive poses.

    The displacement between samples k and k+1 projected on the left-pointing normal of the
    mean heading, divided by the sample time. Shape (K − 1,).
    """
    t = timeseries["time"].to_numpy()
    x, y, th = (timeseries[c].to_numpy() for c in ("x", "y", "theta"))
    mid = 0.5 * (th[1:] + th[:-1])
    return (-np.sin(mid) * np.diff(x) + np.cos(mid) * np.diff(y)) / np.diff(t)


def _plant(result) -> str:
    return result.scenario.plant.model


def _ordered(results):
    """Results sorted by controller (registration order), then plant (:data:`PLANTS`)."""
    order = {name: i for i, name in enumerate(controller_names())}

    def rank(r):
        # A controller no longer registered (a plug-in removed since its run) goes last.
        return (order.get(r.controller, len(order)), PLANTS.index(_plant(r)))

    return sorted(results, key=rank)


def run_comparison(scenario, controllers=None, engine="direct"):
    """Simulate every controller on both plants of ``scenario``, one after the other.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Its ``[plant] model`` is overridden; everything else (Δ, disturbance, ``[mujoco]``) is
        shared by the two plants.
    controllers : sequence of str, optional
        Registered controllers; default the paper's pair
        (:func:`wmrctl.registry.default_controllers`).
    engine : {"direct", "interconnect"}
        Both give the same time series (tests check it); the direct loop is faster.

    Returns
    -------
    list of wmrctl.simulate.SimulationResult
        In the order of :func:`comparison_table`.
    """
    from ..engines.simulate import simulate

    names = (
        default_controllers()
        if controllers is None
        else [get_controller(c).name for c in controllers]
    )
    results = [
        simulate(plant_scenario(scenario, plant), c, engine=engine)
        for c in names
        for plant in PLANTS
    ]
    return _ordered(results)


def comparison_table(results) -> pd.DataFrame:
    """One row per (controller, plant): ``controller, plant, status`` and :data:`TABLE_COLUMNS`.

    Units: m for ``*_err_*``, s for ``settle_*``, rad·s for ``iae_e_theta``, m²/s and rad²/s for
    the efforts, m/s for ``lateral_speed_rms``. A diverged run has NaN metrics.
    """
    rows = []
    for r in _ordered(results):
        row = {"controller": r.controller, "plant": _plant(r), "status": r.status}
        row.update({k: r.metrics.get(k, np.nan) for k in TABLE_COLUMNS[:-1]})
        lateral = lateral_speed(r.timeseries)
        row["lateral_speed_rms"] = float(np.sqrt(np.mean(lateral**2))) if r.ok else np.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=["controller", "plant", "status", *TABLE_COLUMNS])


#: Largest number of controller columns of :func:`comparison_figure`; more wrap into further
#: rows of panels (six side by side made a figure 31 inches wide, unreadable on a page).
FIGURE_COLUMNS = 3


def comparison_figure(results, title=None):
    """Kinematic vs MuJoCo plant: one column per controller; paths, position error, sideways speed.

    Row 1: reference and robot paths (x, y); row 2: position error |q_ref − q| on a log scale
    (the start-up transient and the millimetre steady state in one view); row 3: sideways speed
    of the axle midpoint (wheel slip on the MuJoCo plant, see the module docstring). More than
    :data:`FIGURE_COLUMNS` controllers wrap into further blocks of these three rows. The error
    panels share their y axis, and so do the sideways-speed panels, so that the controllers
    compare at a glance.
    """
    from ..reporting import plots

    ordered = _ordered(results)
    controllers = list(dict.fromkeys(r.controller for r in ordered))
    ncols = min(FIGURE_COLUMNS, len(controllers))
    blocks = -(-len(controllers) // ncols)
    fig, grid = plots.subplots(
        3 * blocks,
        ncols,
        figsize=(5.2 * ncols, 8.6 * blocks + 1.0),
        squeeze=False,
        gridspec_kw={"height_ratios": [1.5, 1.0, 1.0] * blocks},
    )
    for ax in grid.flat:
        ax.set_visible(False)
    columns = [
        grid[3 * (i // ncols) : 3 * (i // ncols) + 3, i % ncols] for i in range(len(controllers))
    ]
    for controller, (ax_path, ax_err, ax_lat) in zip(controllers, columns, strict=True):
        mine = [r for r in ordered if r.controller == controller]
        for ax in (ax_path, ax_err, ax_lat):
            ax.set_visible(True)
        if ax_err is not columns[0][1]:
            ax_err.sharey(columns[0][1])
            ax_lat.sharey(columns[0][2])
        ts0 = mine[0].timeseries
        ax_path.plot(ts0["x_ref"], ts0["y_ref"], label="reference", **plots.STYLE["reference"])
        ax_path.plot(*ts0[["x", "y"]].iloc[0], "s", color="k", label="robot start")
        for r in mine:
            ts, plant = r.timeseries, _plant(r)
            label = PLANT_LABELS[plant] + ("" if r.ok else " (diverged)")
            style = PLANT_STYLE[plant]
            ax_path.plot(ts["x"], ts["y"], label=label, **style)
            err = np.hypot(ts["err_x"], ts["err_y"])
            # A log axis cannot show an exact zero (the first sample on the reference).
            ax_err.semilogy(ts["time"], np.maximum(err, 1e-6), label=label, **style)
            ax_lat.plot(ts["time"].to_numpy()[1:], lateral_speed(ts), label=label, **style)
        # "box": the panel shrinks to the path's aspect ("datalim" lost to the constrained
        # layout, which sized the panels first: one metre in x was longer than one in y).
        ax_path.set_aspect("equal", adjustable="box")
        ax_path.set_title(plots.label(controller))
        for ax, xlabel, ylabel in (
            (ax_path, "x [m]", "y [m]"),
            (ax_err, "time [s]", "position error |q_ref − q| [m]"),
            (ax_lat, "time [s]", "sideways speed [m/s]"),
        ):
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3, which="both" if ax is ax_err else "major")
    # One legend for all panels, below them: inside the axes it would hide a lobe of the path.
    # Every panel has the same entries (a diverged run's label differs: merge them all).
    plots.legend_below(fig, [c[0] for c in columns], ncol=6, fontsize=9)
    scenario = ordered[0].scenario
    mj = scenario.mujoco
    fig.suptitle(
        title
        or (
            f"Kinematic vs MuJoCo plant, {plots.text(scenario.name)}: "
            f"Δ = {scenario.plant.uncertainty:g}, "
            f"d(t) {scenario.disturbance.kind}, floor friction {mj.floor_friction:g}, "
            f"servo gain {mj.servo_gain:g} N·m·s/rad"
        )
    )
    return fig


def write_comparison(folder, results, dpi=120) -> pd.DataFrame:
    """Write ``plants.csv`` (:func:`comparison_table`) and ``plants.png`` into ``folder``.

    Parameters
    ----------
    folder : path-like
        An existing folder (e.g. the staged output folder of a command).
    results : sequence of wmrctl.simulate.SimulationResult
        Both plants for each controller (e.g. :func:`run_comparison`).

    Returns
    -------
    pandas.DataFrame
        The table that was written.
    """
    from pathlib import Path

    from ..reporting import plots

    folder = Path(folder)
    table = comparison_table(results)
    table.to_csv(folder / "plants.csv", index=False, float_format="%.10g")
    plots.save(comparison_figure(results), folder / "plants.png", dpi=dpi)
    return table


#: Columns of the report's markdown table: (column, heading, unit).
REPORT_COLUMNS = (
    ("rmse_err_x", "RMS x_r − x", "m"),
    ("rmse_err_y", "RMS y_r − y", "m"),
    ("rmse_ss_err_x", "steady-state RMS x", "m"),
    ("rmse_ss_err_y", "steady-state RMS y", "m"),
    ("settle_err_x", "settling x", "s"),
    ("settle_err_y", "settling y", "s"),
    ("effort_w", "effort ∫w² dt", "rad²/s"),
    ("lateral_speed_rms", "RMS sideways speed", "m/s"),
)


def _markdown_table(table) -> str:
    head = ["controller", "plant", "status"] + [f"{h} [{u}]" for _, h, u in REPORT_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table.itertuples(index=False):
        values = [f"{getattr(row, c):.4g}" for c, _, _ in REPORT_COLUMNS]
        plant = PLANT_LABELS.get(row.plant, row.plant)
        lines.append("| " + " | ".join([row.controller, plant, row.status, *values]) + " |")
    return "\n".join(lines)


def report_section(folder, results, engine="direct", subfolder="physics") -> str:
    """The report's "kinematic vs physics plant" section: run, write files, return markdown.

    Parameters
    ----------
    folder : path-like
        The report's folder; ``plants.csv`` and ``plants.png`` go into ``folder/subfolder``.
    results : sequence of wmrctl.simulate.SimulationResult
        The report's runs of its controllers on one plant; the same scenario is run here on
        the other plant (so the report's own runs are not repeated).
    engine : {"direct", "interconnect"}
        Engine of the runs made here (they give the same time series).
    subfolder : str
        Sub-folder of ``folder`` for the files (created).

    Returns
    -------
    str
        Markdown: a ``##`` heading, what the physics plant is, the table and the figure, with
        links relative to ``folder``. Without the optional ``mujoco`` package, a short section
        saying so (the rest of the report does not need it).
    """
    from pathlib import Path

    from ..core.mujoco_robot import MujocoNotInstalledError
    from ..engines.simulate import simulate

    heading = "## Kinematic vs MuJoCo physics plant"
    results = list(results)
    scenario = results[0].scenario
    other = "kinematic" if scenario.plant.model == "mujoco" else "mujoco"
    try:
        extra = [
            simulate(plant_scenario(scenario, other), r.controller, engine=engine) for r in results
        ]
    except MujocoNotInstalledError as exc:
        return f"{heading}\n\nNot run: {exc}.\n"
    out = Path(folder) / subfolder
    out.mkdir(parents=True, exist_ok=True)
    table = write_comparison(out, results + extra)
    mj = scenario.mujoco
    text = [
        heading,
        "",
        f"{'Both controllers' if len(results) == 2 else 'The controllers'}, unchanged, on the "
        "kinematic unicycle of eq. (1) and on a MuJoCo rigid-body robot "
        "(`wmrctl/systems/mujoco_plant.py`): a "
        f"{mj.chassis_mass:g} kg chassis on two {mj.wheel_mass:g} kg wheels of radius "
        f"{mj.wheel_radius:g} m, {mj.track_width:g} m apart, driven by velocity servos "
        f"(gain {mj.servo_gain:g} N·m·s/rad, torque limit {mj.torque_limit:g} N·m) on a floor "
        f"of friction {mj.floor_friction:g}. On the physics plant Δ = "
        f"{scenario.plant.uncertainty:g} is a wheel-radius mismatch (the controller assumes "
        "r / (1 + Δ)) and d(t) is a force and torque on the chassis "
        f"({mj.disturbance_force_gain:g} N per m/s, {mj.disturbance_torque_gain:g} N·m per "
        "rad/s), which friction and the servos resist, where the kinematic plant adds d(t) "
        "to the velocity. The sideways speed of the axle midpoint measures wheel slip on the "
        "physics plant; on the kinematic plant it is the sideways part of d(t).",
        "",
        _markdown_table(table),
        "",
        f"All metric columns: [`{subfolder}/plants.csv`]({subfolder}/plants.csv).",
        "",
        f"![Kinematic vs MuJoCo plant]({subfolder}/plants.png)",
        "",
    ]
    return "\n".join(text)


def summary(table) -> str:
    """The table as text, one column per (controller, plant), for the terminal."""
    wide = table.set_index(["controller", "plant"]).T
    return wide.to_string(float_format=lambda v: f"{v:.4g}")
