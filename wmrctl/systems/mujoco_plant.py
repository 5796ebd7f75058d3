"""The MuJoCo robot as the plant of Fig. 3 (``[plant] model = "mujoco"``).

:class:`MujocoPlant` wraps the rigid-body robot of :mod:`wmrctl.core.mujoco_robot` (configured by
the scenario's ``[mujoco]`` section) in the interface of the kinematic plant: the held command
``v, w`` in, the planar pose ``x, y, theta`` out, one update per controller sample ``dt``.
:func:`wmrctl.systems.diagram.closed_loop` wires its python-control block
(:meth:`MujocoPlant.block`) in place of the kinematic one, so ``closed_loop`` and ``simulate`` work
unchanged; the update function is the one plain function both the block and the direct loop
(:func:`wmrctl.engines.mujoco.run_loop`) call.

The update maps the held command to wheel-speed set points ``(v ± w·L/2)/r``, steps MuJoCo over
``dt`` in its own timestep (``[mujoco] timestep``, 1 ms by default), and outputs the pose of the
axle midpoint with the heading of the chassis.

Choices
-------
* **State.** The block's python-control state is MuJoCo's full physics state (17 numbers:
  chassis position and quaternion, wheel angles, chassis and wheel velocities, see
  :data:`STATES`) plus one more, ``heading_turns``, the whole turns to add to the quaternion's
  yaw (which lives in (−π, π]). The pose output is therefore continuous in θ like the kinematic
  plant's, so the time series, plots and θ vs θ_ref comparisons mean the same for both plants;
  the controllers themselves do not need it (they only use e_θ wrapped, Δθ wrapped, sin, cos).
  The update is a pure function of this state: the same state and command give bit-identical
  next states (the robot rebuilds its ``MjData`` from the state at each step).
* **Uncertainty.** The paper's Δ (``[plant] uncertainty``, block parameter
  ``plant_uncertainty``) is a mismatch between the wheel radius the controller assumes and the
  robot's: the model's wheels have the radius ``[mujoco] wheel_radius`` = r, and the set points
  are computed with an assumed radius r / (1 + Δ), i.e. ``(1 + Δ)(v ± w·L/2)/r``. Rolling without
  slip, the robot then realises (1 + Δ)·(v, w), exactly the kinematic plant's Δ. Keeping the
  model fixed and scaling the assumed radius (rather than the model's radius, as
  :meth:`~wmrctl.core.mujoco_robot.MujocoParams.with_uncertainty` does) keeps Δ a run-time block
  parameter like the kinematic plant's, one compiled model per scenario, and an initial state
  that does not depend on Δ.
* **Disturbance.** The velocity disturbance d(t) of the scenario becomes a world-frame force and
  yaw torque on the chassis, ``(k_f d_x, k_f d_y, k_τ d_θ)`` with ``[mujoco]
  disturbance_force_gain`` and ``disturbance_torque_gain``, evaluated at every MuJoCo step from
  the same source the kinematic plant uses (see :mod:`wmrctl.core.mujoco_robot` for what a force
  does that a velocity does not: friction and the servos resist it).
* **Divergence.** A non-finite state, or MuJoCo blowing up (it would silently reset the robot to
  the origin), raises :class:`wmrctl.core.exceptions.DivergedError`, as the kinematic plant does.
* **Direct engine.** :func:`wmrctl.engines.mujoco.run_loop` is the loop of one run written
  out: the step API (:mod:`wmrctl.engines.stepper`, i.e. the one control step) driving the same
  update function :meth:`MujocoPlant.update`. This module is the plant only (its python-control
  block and that function): it imports no engine.

A compiled robot is cached per set of parameters (compiling and settling costs ~0.1 s) and
reuses one scratch ``MjData``: a plant is not thread-safe (processes are fine).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from ..controllers import params as P
from ..core.actuator import ACTUATOR_SIGNALS, Actuator
from ..core.exceptions import DivergedError
from ..core.mujoco_robot import MujocoParams, MujocoRobot, MujocoUnstableError

__all__ = ["STATES", "MujocoPlant", "robot_params"]

#: Names of the block's states: MuJoCo's ``mjSTATE_PHYSICS`` (qpos, then qvel) and the turn count.
STATES = (
    "chassis_x", "chassis_y", "chassis_z", "chassis_qw", "chassis_qx", "chassis_qy", "chassis_qz",
    "wheel_right_angle", "wheel_left_angle",
    "chassis_vx", "chassis_vy", "chassis_vz", "chassis_wx", "chassis_wy", "chassis_wz",
    "wheel_right_speed", "wheel_left_speed",
    "heading_turns",
)  # fmt: skip

_TWO_PI = 2.0 * math.pi


def robot_params(scenario) -> MujocoParams:
    """The robot's :class:`~wmrctl.core.mujoco_robot.MujocoParams` from the ``[mujoco]`` section.

    (A scenario whose plant is MuJoCo has a ``[mujoco] timestep`` that divides ``dt``: the
    scenario checks it.)
    """
    # Every [mujoco] key is a MujocoParams field of the same name and unit (the robot has a few
    # more, numerical ones, that keep their defaults); copying by name keeps one list of keys.
    m = scenario.mujoco
    return MujocoParams(**{f.name: getattr(m, f.name) for f in dataclasses.fields(m)})


@functools.lru_cache(maxsize=8)
def _robot(params: MujocoParams) -> MujocoRobot:
    return MujocoRobot(params)


class MujocoPlant:
    """The MuJoCo robot of a scenario with the kinematic plant's interface.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Its ``[mujoco]`` section sets the robot, ``[simulation] dt`` the sample time.

    Raises
    ------
    wmrctl.core.mujoco_robot.MujocoNotInstalledError
        Without the optional ``mujoco`` package.
    ValueError
        If the MuJoCo timestep does not divide ``dt`` (a scenario with ``[plant] model =
        "mujoco"`` cannot hold such a pair; one built for the kinematic plant can).
    """

    def __init__(self, scenario):
        self.dt = float(scenario.simulation.dt)
        self.robot = _robot(robot_params(scenario))
        if self.robot.nstates + 1 != len(STATES):
            raise RuntimeError(
                f"diffdrive.xml has {self.robot.nstates} physics states, expected 17"
            )
        self.robot.substeps(self.dt)  # ValueError now rather than at the first step
        self.gains = self.robot.params.disturbance_gains
        self._n = self.robot.nstates

    @property
    def nstates(self) -> int:
        """Length of the block's state (18)."""
        return self._n + 1

    def initial_state(self, pose) -> np.ndarray:
        """State of the robot at rest on the floor at ``pose = (x [m], y [m], theta [rad])``."""
        physics = self.robot.initial_state(pose)
        yaw = self.robot.pose(physics)[2]
        return np.append(physics, round((float(pose[2]) - yaw) / _TWO_PI))

    def output(self, x) -> np.ndarray:
        """Pose ``[x [m], y [m], theta [rad]]`` of the axle midpoint; theta continuous."""
        px, py, yaw = self.robot.pose(x[: self._n])
        return np.array([px, py, yaw + _TWO_PI * x[self._n]])

    def update(self, t, x, u, uncertainty=0.0, disturbance=None, actuator=None, applied=None):
        """State at ``t + dt`` with the command ``u = (v [m/s], w [rad/s])`` held from ``t``.

        Parameters
        ----------
        t : float
            Start of the sample [s].
        x : array_like, shape (18,)
            State at ``t``.
        u : array_like, shape (2,)
            Command held over the sample.
        uncertainty : float
            Δ: the set points are computed for wheels of radius r / (1 + Δ).
        disturbance : callable, optional
            ``d(t) -> (3,)`` velocity disturbance, applied as the force ``gains * d``.
        actuator : wmrctl.core.actuator.Actuator, optional
            An actuator between the command and the wheels: the set points then follow its
            applied command, evaluated at each MuJoCo step's start and held over that step.
        applied : array_like, shape (2,), optional
            With ``actuator``: the applied command at ``t`` (its output at the sample).

        Returns
        -------
        numpy.ndarray, shape (18,)

        Raises
        ------
        DivergedError
            On a non-finite state, or when MuJoCo's integration blows up.
        """
        x = np.asarray(x, dtype=float)
        gain = 1.0 + float(uncertainty)
        force = None
        if disturbance is not None:
            gains = self.gains

            def force(s):
                return gains * disturbance(s)

        commands = None
        if actuator is not None:
            n = self.robot.substeps(self.dt)
            s = np.arange(n) * self.robot.params.timestep
            commands = gain * actuator.at(applied, u, s)
        try:
            physics = self.robot.step(
                x[: self._n], gain * u[0], gain * u[1], self.dt, force, t, commands
            )
        except MujocoUnstableError as exc:
            raise DivergedError(t + self.dt, str(exc)) from None
        if not np.all(np.isfinite(physics)):
            raise DivergedError(t + self.dt, "non-finite robot state")
        theta_prev = self.output(x)[2]
        yaw = self.robot.pose(physics)[2]
        # The branch of the new yaw nearest the previous heading (it turns by |w|·dt << π).
        return np.append(physics, round((theta_prev - yaw) / _TWO_PI))

    def block(self, params, disturbance, name="plant", actuated=False):
        """The discrete python-control block: inputs ``v, w``; outputs ``x, y, theta``.

        With ``actuated`` the inputs are ``v_applied, w_applied, v, w`` (the actuator block's
        output and the command sent) and the set points follow the applied command.

        Parameters
        ----------
        params : dict
            Block parameters (:mod:`wmrctl.controllers.params`); this block reads
            ``plant_uncertainty``.
        disturbance : callable
            ``d(t) -> (3,)``, the scenario's disturbance source.
        name : str
            Block name.
        """
        # Here rather than at the top: the direct MuJoCo loop uses the plant without
        # python-control.
        import control as ct

        def update(t, x, u, p):
            return self.update(t, x, u, p["plant_uncertainty"], disturbance)

        def actuated_update(t, x, u, p):
            act = Actuator.from_params(p)
            return self.update(t, x, u[2:4], p["plant_uncertainty"], disturbance, act, u[0:2])

        def out(t, x, u, p):
            return self.output(x)

        return ct.nlsys(
            actuated_update if actuated else update,
            out,
            inputs=[*ACTUATOR_SIGNALS, "v", "w"] if actuated else ["v", "w"],
            outputs=["x", "y", "theta"],
            states=list(STATES),
            params=P.pick(params, P.PLANT + (P.ACTUATOR if actuated else ())),
            dt=self.dt,
            name=name,
        )
