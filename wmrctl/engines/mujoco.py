"""The direct loop on the MuJoCo plant: one run, the step API driving the physics robot.

:func:`run_loop` is the sampled loop of Fig. 3 with ``[plant] model = "mujoco"``, written out:
at each sample the step API (:class:`wmrctl.engines.stepper.SteppedController`, which calls the
one control step :func:`wmrctl.controllers.step.control_step`) turns the measured pose into the
command, and :meth:`wmrctl.systems.mujoco_plant.MujocoPlant.update` (the function the plant's
python-control block calls) holds it over one sample. It serves ``simulate(engine="direct")``
and the replay of a diverged run on that plant; a test checks that it reproduces
``simulate(engine="interconnect")`` bit for bit.

MuJoCo steps one robot, so there is no run axis: one scenario at a time, scalar parameters only
(the step API refuses arrays). No python-control here.

With a ``[sensor]`` the noise goes on MuJoCo's pose before the step API, which is given the
measured pose as a robot's would be; the logged ``x, y, theta`` and ``e_x, e_y, e_theta`` are
then the true pose and posture error, as on every engine (:mod:`wmrctl.engines.direct`).

With an ``[actuator]`` the step API follows the applied command (from the reference's
``v_r(0), w_r(0)``) and logs it as ``v_applied, w_applied``; the loop gives it to the plant,
whose wheel set points follow the actuator within the sample (:mod:`wmrctl.core.actuator`), as
the diagram's ``actuator`` block does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..controllers.step import is_actuated, loop_signals, recordable_signals
from ..core.actuator import Actuator
from ..core.disturbance import make_disturbance
from ..core.exceptions import DivergedError
from ..core.posture import posture_error
from ..core.sensor import make_sensor
from ..systems.mujoco_plant import MujocoPlant
from .direct import LoopResult
from .stepper import SteppedController

__all__ = ["MujocoLoopResult", "run_loop"]


@dataclass
class MujocoLoopResult(LoopResult):
    """A :class:`wmrctl.engines.direct.LoopResult` of one run, and why it diverged (or "")."""

    message: str = ""


def run_loop(
    scenario, controller, params=None, *, binding=None, diagnostics=False
) -> MujocoLoopResult:
    """Simulate ``controller`` on the MuJoCo plant of ``scenario``, one run, as a plain loop.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Its ``[mujoco]`` section sets the robot (whatever its ``[plant] model``).
    controller : str or wmrctl.controllers.Controller
        A registered controller.
    params : dict, optional
        Block-parameter overrides (scalars: one run).
    binding : wmrctl.controllers.binding.Binding, optional
        ``bind(scenario, controller, params)`` when the caller has built it.
    diagnostics : bool, optional
        Also log the law's diagnostics (``Controller(diagnostics=)``, e.g. ``own_excess_v``
        for the objective v2's own-saturation term).

    Returns
    -------
    MujocoLoopResult
        Signals of shape (K,) named by :func:`wmrctl.controllers.step.loop_signals` (and
        the diagnostics, when asked); after a
        divergence the remaining samples are NaN and ``message`` says when and why.

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For a name that is not registered.
    wmrctl.core.mujoco_robot.MujocoNotInstalledError
        Without the optional ``mujoco`` package.
    """
    ctrl = SteppedController(scenario, controller, params, binding=binding,
                             diagnostics=diagnostics)  # fmt: skip
    plant = MujocoPlant(scenario)
    uncertainty = ctrl.params["plant_uncertainty"]
    source = make_disturbance(scenario.disturbance)
    noise = make_sensor(scenario.sensor, scenario.simulation.dt)
    times = scenario.times
    names = (recordable_signals if diagnostics else loop_signals)(ctrl.spec, is_actuated(scenario))
    out = {n: np.full(times.size, np.nan) for n in names}
    x = plant.initial_state(scenario.simulation.initial_pose)
    actuator = Actuator.from_params(ctrl.params)
    diverged = None
    for k, t in enumerate(times):
        q = plant.output(x)
        try:
            v, w = ctrl.step(t, q if noise is None else q + noise.at(k))
        except DivergedError as exc:  # a non-finite command
            diverged = exc
            break
        for name, value in ctrl.signals.items():
            out[name][k] = value
        u = np.array([v, w])
        if noise is not None:
            # The step API logged what it was given; the loop logs the truth.
            r = (out["x_ref"][k], out["y_ref"][k], out["theta_ref"][k])
            out["x"][k], out["y"][k], out["theta"][k] = q
            out["e_x"][k], out["e_y"][k], out["e_theta"][k] = posture_error(r, q)
        # The step API does not see the disturbance; log the source's value as the block does.
        out["d_x"][k], out["d_y"][k], out["d_theta"][k] = source(t)
        if k == times.size - 1:
            break
        try:
            if actuator is None:
                x = plant.update(t, x, u, uncertainty, source)
            else:
                # The step API follows the actuator (its state over the samples): its applied
                # command at this sample is where the plant's set points start.
                now = np.array([ctrl.signals["v_applied"], ctrl.signals["w_applied"]])
                x = plant.update(t, x, u, uncertainty, source, actuator, now)
        except DivergedError as exc:
            diverged = exc
            break
    if diverged is None:
        return MujocoLoopResult(times, out, np.asarray(math.nan))
    return MujocoLoopResult(times, out, np.asarray(diverged.time), message=str(diverged))
