"""Kinematic plant vs MuJoCo physics plant, side by side, for any registered controllers.

The paper's plant is the kinematic unicycle of eq. (1); the MuJoCo plant
(:mod:`wmrctl.systems.mujoco_plant`) adds mass, wheel servos of finite gain and torque, and
frictional contacts that can slip. This module runs (or takes) controllers (by default the
paper's pair) on both plants of one scenario (:func:`run_comparison`; :func:`compare_plants`
for the report's runs, :class:`PlantComparison`) and tabulates them side by side
(:func:`comparison_table`, one row per controller and plant). It neither draws nor writes:
:mod:`wmrctl.reporting.physics` draws the figure, writes the files and the report's section
(``wmrctl compare --plant mujoco`` and the report call it).

Besides the tracking metrics of :mod:`wmrctl.core.metrics`, the table has ``lateral_speed_rms``
[m/s], the RMS sideways speed of the axle midpoint estimated from consecutive poses. A robot
whose wheels roll without slipping has none, so on the MuJoCo plant it measures wheel slip
(plus whatever sideways push the disturbance force achieves against friction); on the
kinematic plant it is exactly the sideways part of the velocity disturbance d(t), which that
model adds to the motion directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..registry import controller_names, default_controllers, get_controller
from ..scenario import with_overrides

__all__ = [
    "PLANTS",
    "TABLE_COLUMNS",
    "PlantComparison",
    "compare_plants",
    "comparison_table",
    "lateral_speed",
    "ordered",
    "plant_scenario",
    "run_comparison",
]

#: The two plants, in table and legend order.
PLANTS = ("kinematic", "mujoco")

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


def ordered(results):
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
    list of wmrctl.engines.simulate.SimulationResult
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
    return ordered(results)


def comparison_table(results) -> pd.DataFrame:
    """One row per (controller, plant): ``controller, plant, status`` and :data:`TABLE_COLUMNS`.

    Units: m for ``*_err_*``, s for ``settle_*``, rad·s for ``iae_e_theta``, m²/s and rad²/s for
    the efforts, m/s for ``lateral_speed_rms``. A diverged run has NaN metrics.
    """
    rows = []
    for r in ordered(results):
        row = {"controller": r.controller, "plant": _plant(r), "status": r.status}
        row.update({k: r.metrics.get(k, np.nan) for k in TABLE_COLUMNS[:-1]})
        lateral = lateral_speed(r.timeseries)
        row["lateral_speed_rms"] = float(np.sqrt(np.mean(lateral**2))) if r.ok else np.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=["controller", "plant", "status", *TABLE_COLUMNS])


@dataclass(frozen=True)
class PlantComparison:
    """The report's runs on both plants (:func:`compare_plants`).

    Attributes
    ----------
    scenario : wmrctl.scenario.Scenario
        The scenario of the report's own runs (its plant is one of :data:`PLANTS`).
    controllers : tuple of str
        The controllers compared, in the report's order.
    results : tuple of wmrctl.engines.simulate.SimulationResult
        The report's runs, then the same controllers on the other plant; empty if not run.
    not_run : str
        Why the other plant was not run (the optional ``mujoco`` package is missing); empty
        when it was.
    """

    scenario: object
    controllers: tuple
    results: tuple
    not_run: str = ""


def compare_plants(results, engine="direct") -> PlantComparison:
    """Run the report's controllers on the other plant of their scenario too.

    Parameters
    ----------
    results : sequence of wmrctl.engines.simulate.SimulationResult
        The report's runs of its controllers on one plant, all of one scenario; they are not
        repeated.
    engine : {"direct", "interconnect"}
        Engine of the runs made here (they give the same time series).

    Returns
    -------
    PlantComparison
        Without the optional ``mujoco`` package, with ``not_run`` saying so (the rest of the
        report does not need it).
    """
    from ..core.mujoco_robot import MujocoNotInstalledError
    from ..engines.simulate import simulate

    results = list(results)
    scenario = results[0].scenario
    names = tuple(r.controller for r in results)
    other = "kinematic" if scenario.plant.model == "mujoco" else "mujoco"
    try:
        extra = [
            simulate(plant_scenario(scenario, other), r.controller, engine=engine) for r in results
        ]
    except MujocoNotInstalledError as exc:
        return PlantComparison(scenario, names, (), str(exc))
    return PlantComparison(scenario, names, tuple(results + extra))
