"""Kinematic vs MuJoCo physics plant, side by side: the table, the figure and the report's section.

:mod:`wmrctl.analysis.physics_report` runs the controllers on both plants and computes the
table (:func:`~wmrctl.analysis.physics_report.comparison_table`); this module draws
(:func:`comparison_figure`: paths, position error and sideways speed, one column per
controller), writes (:func:`write_comparison`: ``plants.csv`` and ``plants.png``) and describes
(:func:`report_section`, the report's Markdown; :func:`summary`, the terminal's) the runs it is
given. Nothing here simulates.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.physics_report import PLANTS, comparison_table, lateral_speed, ordered
from . import plots

__all__ = [
    "FIGURE_COLUMNS",
    "PLANT_LABELS",
    "comparison_figure",
    "report_section",
    "summary",
    "write_comparison",
]

PLANT_LABELS = {"kinematic": "kinematic plant (eq. 1)", "mujoco": "MuJoCo physics plant"}
PLANT_STYLE = {
    "kinematic": {"color": "tab:blue", "linewidth": 1.5},
    "mujoco": {"color": "tab:orange", "linewidth": 1.5, "linestyle": (0, (5, 1.5))},
}
assert set(PLANT_LABELS) == set(PLANTS) == set(PLANT_STYLE)


def _plant(result) -> str:
    return result.scenario.plant.model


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
    runs = ordered(results)
    controllers = list(dict.fromkeys(r.controller for r in runs))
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
        mine = [r for r in runs if r.controller == controller]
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
    scenario = runs[0].scenario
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


def write_comparison(folder, results, dpi=120):
    """Write ``plants.csv`` and ``plants.png`` into ``folder``.

    ``plants.csv`` is :func:`~wmrctl.analysis.physics_report.comparison_table`.

    Parameters
    ----------
    folder : path-like
        An existing folder (e.g. the staged output folder of a command).
    results : sequence of wmrctl.engines.simulate.SimulationResult
        Both plants for each controller (e.g.
        :func:`~wmrctl.analysis.physics_report.run_comparison`).

    Returns
    -------
    pandas.DataFrame
        The table that was written.
    """
    from pathlib import Path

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


def report_section(folder, plants, subfolder="physics") -> str:
    """The report's "kinematic vs physics plant" section: write its files, return Markdown.

    Parameters
    ----------
    folder : path-like
        The report's folder; ``plants.csv`` and ``plants.png`` go into ``folder/subfolder``.
    plants : wmrctl.analysis.physics_report.PlantComparison
        The report's runs on both plants (:func:`wmrctl.analysis.physics_report.compare_plants`).
    subfolder : str
        Sub-folder of ``folder`` for the files (created).

    Returns
    -------
    str
        Markdown: a ``##`` heading, what the physics plant is, the table and the figure, with
        links relative to ``folder``. When the other plant was not run (no ``mujoco``
        package), a short section saying so, and no files.
    """
    heading = "## Kinematic vs MuJoCo physics plant"
    if plants.not_run:
        return f"{heading}\n\nNot run: {plants.not_run}.\n"
    scenario = plants.scenario
    out = Path(folder) / subfolder
    out.mkdir(parents=True, exist_ok=True)
    table = write_comparison(out, list(plants.results))
    mj = scenario.mujoco
    text = [
        heading,
        "",
        f"{'Both controllers' if len(plants.controllers) == 2 else 'The controllers'}, "
        "unchanged, on the "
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
