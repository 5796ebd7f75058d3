"""A differential-drive robot simulated by MuJoCo, as a pure state-transition function.

The paper's plant is the kinematic unicycle with uncertainty and disturbance,

.. math::

    \\dot x = (1+\\Delta) v \\cos\\theta + d_x, \\quad
    \\dot y = (1+\\Delta) v \\sin\\theta + d_y, \\quad
    \\dot\\theta = (1+\\Delta) w + d_\\theta,

where the commanded velocities (v, w) are reached instantly and the wheels never slip. This
module replaces it by a rigid-body model whose physics is MuJoCo's: the robot has mass and
inertia, its wheels are driven by velocity servos of finite gain and finite torque, and
they roll on the floor through frictional contacts, so they can slip.

Model (``wmrctl/data/diffdrive.xml``, filled from :class:`MujocoParams`)
------------------------------------------------------------------------
* A box chassis (mass ``chassis_mass``) on a free joint. Its frame sits on the wheel axle,
  midway between the wheels, x forward, y left; its centre of mass hangs slightly below the
  axle so the chassis rests level on its wheels.
* Two driven wheels, cylinders of radius ``wheel_radius`` and mass ``wheel_mass``, on hinge
  joints ``track_width`` apart (right wheel at y = -L/2, left at y = +L/2). By default
  (``wheel_contact="sphere"``) each touches the floor through a massless sphere of the same
  radius, a crowned tyre with a single contact point; ``"cylinder"`` uses the flat cylinder
  itself, whose two rim contacts scrub when turning (see :class:`MujocoParams`).
* One MuJoCo ``velocity`` actuator per wheel: torque ``kv * (omega_set - omega)`` with
  ``kv = servo_gain``, clipped to +-``torque_limit``; set points clipped to
  +-``max_wheel_speed``. The first-order wheel-speed lag is about
  ``J_eff / servo_gain`` (J_eff ~ m r^2 / 2, about 10 ms with the defaults).
* Two frictionless sphere casters (front and back), 2 mm above the floor at rest, that only
  catch the chassis when it pitches.
* A plane floor whose sliding friction coefficient ``floor_friction`` is the wheel/floor
  friction (the floor has contact priority). Elliptic friction cones with a large
  ``impratio`` keep MuJoCo's soft contacts from creeping sideways below the friction limit.
* ``implicitfast`` integration with step ``timestep`` (the servo damping is implicit, so
  stiff servos are stable).

Commands and uncertainty
------------------------
The held command (v, w) is mapped to wheel-speed set points with the radius the controller
*assumes*, ``r_a = controller_wheel_radius``:

.. math:: \\omega_{R,L} = (v \\pm w L / 2) / r_a .

The robot's true wheel radius is ``wheel_radius = r_m``. Rolling without slip then gives
``v_true = (r_m / r_a) v`` and ``w_true = (r_m / r_a) w``, i.e. exactly the paper's
uncertainty with ``1 + Delta = r_m / r_a``. :meth:`MujocoParams.with_uncertainty` builds
parameters with ``r_m = r_a (1 + Delta)``.

Disturbances
------------
The paper's disturbance d(t) is a *velocity* added to the kinematics. A rigid body can only
be pushed by forces, so :meth:`MujocoRobot.step` takes ``force(t) -> (f_x, f_y, tau_z)``
(world frame, N and N*m, applied at the chassis' centre of mass). A velocity disturbance
can be turned into a force by a proportional "wind" law,
``(f_x, f_y, tau_z) = (k_f d_x, k_f d_y, k_tau d_theta)`` with the gains
``disturbance_force_gain`` [N per m/s] and ``disturbance_torque_gain`` [N*m per rad/s]
(see :attr:`MujocoParams.disturbance_gains`), i.e. ``f = m d / tau_d`` for a body of mass m
that a free push would bring to speed d in a time constant ``tau_d``. The defaults use
``tau_d = 0.1 s`` with the robot's total mass (~2.4 kg) and yaw inertia (~0.03 kg m^2).
The response is *not* the kinematic one: a lateral force is resisted by wheel friction until
it exceeds about ``floor_friction * m g``, and a longitudinal force is resisted by the
servos (steady speed error ``f r^2 / (2 kv)``), which is exactly the physics the kinematic
model leaves out.

State
-----
The state vector is MuJoCo's ``mjSTATE_PHYSICS`` state (``qpos`` then ``qvel``, then
actuator activations, of which there are none): chassis position (3) and quaternion (4),
two wheel angles (qpos, 9), chassis linear velocity (world frame) and angular velocity
(body frame) and two wheel speeds (qvel, 8): 17 numbers.
:meth:`MujocoRobot.step` is a pure function of it: every call rebuilds the ``MjData`` from
the state (including a zeroed solver warm start), so the same state and command always give
bit-identical results, whatever the ``MjData`` was used for before.

MuJoCo is an optional dependency (``pip install "wmrctl[mujoco]"``). This module imports
without it; constructing :class:`MujocoRobot` then raises :class:`MujocoNotInstalledError`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from string import Template
from typing import Any, Literal

import numpy as np

__all__ = [
    "ForceFn",
    "MujocoNotInstalledError",
    "MujocoParams",
    "MujocoRobot",
    "MujocoUnstableError",
]

#: External planar disturbance: ``force(t) -> (f_x [N], f_y [N], tau_z [N*m])``, world frame.
ForceFn = Callable[[float], Sequence[float]]

_INSTALL_HINT = 'install the optional extra: pip install "wmrctl[mujoco]"'


class MujocoNotInstalledError(ImportError):
    """Raised when the MuJoCo plant is used but the ``mujoco`` package cannot be imported."""


class MujocoUnstableError(RuntimeError):
    """Raised when MuJoCo's integration blew up during :meth:`MujocoRobot.step`.

    MuJoCo does not fail on a non-finite or huge acceleration, position or velocity: it prints a
    warning and silently resets the data to the model's initial pose, which would look like a
    robot teleported to the origin. :meth:`MujocoRobot.step` turns that into this error.
    """


def _import_mujoco() -> Any:
    """Import ``mujoco`` lazily, so that ``wmrctl`` works without the optional extra.

    Returns
    -------
    module
        The ``mujoco`` module.

    Raises
    ------
    MujocoNotInstalledError
        If ``mujoco`` is missing or broken (a subclass of :class:`ImportError`).
    """
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoNotInstalledError(
            f"wmrctl.core.mujoco_robot needs the 'mujoco' package ({exc}); {_INSTALL_HINT}"
        ) from exc
    return mujoco


@dataclass(frozen=True)
class MujocoParams:
    """Physical and numerical parameters of the MuJoCo differential-drive robot (SI units).

    The defaults make a small (30 cm track, 2.4 kg) robot whose wheel speeds follow their
    set points with a lag of about 10 ms and whose wheels do not slip at the speeds and
    turn rates of the paper's lemniscate on a floor with friction 1.

    Parameters
    ----------
    wheel_radius : float, default 0.05
        True radius r_m of the model's wheels [m].
    track_width : float, default 0.30
        Distance L between the wheels' mid-planes [m]; used both by the model and by the
        (v, w) -> wheel-speed map.
    chassis_mass : float, default 2.0
        Mass of the box chassis [kg] (casters add 2 g).
    wheel_mass : float, default 0.2
        Mass of each wheel [kg].
    servo_gain : float, default 0.3
        Velocity-servo gain kv [N*m*s/rad]: wheel torque = kv * (omega_set - omega). With
        the defaults the wheel-speed time constant is about J_eff / kv ~ 10 ms.
    torque_limit : float, default 0.5
        Saturation of each wheel torque [N*m] (``forcerange``). 0.5 N*m allows ~8 m/s^2 of
        acceleration, above what friction 1 can transmit without slip (~4 m/s^2 per wheel
        share), so slip, not the motor, limits hard manoeuvres.
    max_wheel_speed : float, default 40.0
        Saturation of each wheel-speed set point [rad/s] (``ctrlrange``); 2 m/s at 5 cm.
    floor_friction : float, default 1.0
        Sliding friction coefficient between wheels and floor [-] (rubber on concrete ~1,
        on ice ~0.05).
    timestep : float, default 0.001
        MuJoCo's own integration step [s]; it must divide every ``dt`` passed to
        :meth:`MujocoRobot.step`.
    controller_wheel_radius : float or None, default None
        Wheel radius r_a that the *controller assumes* when mapping (v, w) to wheel speeds
        [m]. ``None`` means r_a = ``wheel_radius`` (no model uncertainty). The paper's
        uncertainty is ``Delta = wheel_radius / controller_wheel_radius - 1``.
    wheel_damping : float, default 0.0
        Viscous friction of each wheel bearing [N*m*s/rad].
    impratio : float, default 10.0
        MuJoCo's frictional-to-normal constraint impedance ratio [-]; larger values stop
        soft-contact creep (spurious slow slip below the friction limit).
    contact_timeconst : float, default 0.005
        Time constant of the wheel/floor contact (MuJoCo ``solref``) [s]; keep it at least
        2 * ``timestep``. Stiffer than MuJoCo's 0.02 s default so that the wheels sink
        ~0.02 mm rather than ~0.25 mm, which would shorten the rolling radius by 0.5 %.
    wheel_contact : {"sphere", "cylinder"}, default "sphere"
        Collision shape of the tyres. ``"sphere"``: a crowned tyre touching the floor at one
        point under the hinge, so the robot rolls and turns without scrub. ``"cylinder"``:
        a flat tyre ``wheel_width`` wide, touching at its two rim edges; turning then
        scrubs (Coulomb friction ~ floor_friction * N * wheel_width / 2 per wheel resists
        every yaw rate), which the P-only servos cannot fully overcome: a deliberately
        less ideal robot.
    disturbance_force_gain : float, default 24.0
        Gain k_f [N per m/s] of the "wind" law f = k_f * d mapping a kinematic velocity
        disturbance (d_x, d_y) to a force; m_total / 0.1 s.
    disturbance_torque_gain : float, default 0.3
        Gain k_tau [N*m per rad/s] mapping d_theta to a yaw torque; I_zz / 0.1 s.
    """

    wheel_radius: float = 0.05
    track_width: float = 0.30
    chassis_mass: float = 2.0
    wheel_mass: float = 0.2
    servo_gain: float = 0.3
    torque_limit: float = 0.5
    max_wheel_speed: float = 40.0
    floor_friction: float = 1.0
    timestep: float = 0.001
    controller_wheel_radius: float | None = None
    wheel_damping: float = 0.0
    impratio: float = 10.0
    contact_timeconst: float = 0.005
    wheel_contact: Literal["sphere", "cylinder"] = "sphere"
    disturbance_force_gain: float = 24.0
    disturbance_torque_gain: float = 0.3
    # Geometry that is not a modelling choice of the controller studies; kept out of repr.
    wheel_width: float = field(default=0.025, repr=False)
    caster_gap: float = field(default=0.002, repr=False)

    def __post_init__(self) -> None:
        positive = (
            "wheel_radius",
            "track_width",
            "chassis_mass",
            "wheel_mass",
            "servo_gain",
            "torque_limit",
            "max_wheel_speed",
            "timestep",
            "impratio",
            "contact_timeconst",
            "wheel_width",
        )
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"MujocoParams.{name} must be > 0, got {getattr(self, name)}")
        if self.wheel_contact not in ("sphere", "cylinder"):
            raise ValueError(
                f"wheel_contact must be 'sphere' or 'cylinder', got {self.wheel_contact!r}"
            )
        if self.floor_friction < 0:
            raise ValueError(f"floor_friction must be >= 0, got {self.floor_friction}")
        if self.controller_wheel_radius is not None and not self.controller_wheel_radius > 0:
            raise ValueError("controller_wheel_radius must be > 0 or None")
        if self.track_width <= self.wheel_width:
            raise ValueError("track_width must exceed wheel_width")

    @classmethod
    def with_uncertainty(cls, delta: float, **kwargs: Any) -> MujocoParams:
        """Parameters whose wheels are ``1 + delta`` times the radius the controller assumes.

        Parameters
        ----------
        delta : float
            The paper's uncertainty Delta (> -1): the robot's true velocities are
            ``(1 + delta)`` times the commanded ones, as in the kinematic plant.
        **kwargs
            Other fields; ``wheel_radius`` here is the *assumed* radius (default 0.05 m).

        Returns
        -------
        MujocoParams
            With ``controller_wheel_radius = r_a`` and ``wheel_radius = r_a * (1 + delta)``.
        """
        if not delta > -1:
            raise ValueError(f"delta must be > -1, got {delta}")
        r_a = kwargs.pop("wheel_radius", cls.wheel_radius)
        return cls(wheel_radius=r_a * (1.0 + delta), controller_wheel_radius=r_a, **kwargs)

    @property
    def assumed_wheel_radius(self) -> float:
        """Wheel radius used by the (v, w) -> wheel-speed map [m]."""
        if self.controller_wheel_radius is None:
            return self.wheel_radius
        return self.controller_wheel_radius

    @property
    def uncertainty(self) -> float:
        """The paper's Delta = true radius / assumed radius - 1 [-]."""
        return self.wheel_radius / self.assumed_wheel_radius - 1.0

    @property
    def disturbance_gains(self) -> np.ndarray:
        """Gains (k_f, k_f, k_tau) so that ``force(t) = gains * d(t)`` for a velocity d."""
        k_f, k_tau = self.disturbance_force_gain, self.disturbance_torque_gain
        return np.array([k_f, k_f, k_tau])


def _model_xml(params: MujocoParams) -> str:
    """Fill the packaged MJCF template ``data/diffdrive.xml`` from ``params``."""
    template = resources.files("wmrctl").joinpath("data/diffdrive.xml").read_text("utf-8")
    r = params.wheel_radius
    # The chassis box must clear the floor and the wheels whatever the wheel radius.
    half_height = min(0.02, 0.4 * r)
    half_length = 0.12
    caster_radius = min(0.015, 0.3 * r)
    values = {
        "timestep": params.timestep,
        "impratio": params.impratio,
        "contact_timeconst": params.contact_timeconst,
        "floor_friction": params.floor_friction,
        "wheel_radius": r,
        "wheel_half_width": params.wheel_width / 2,
        "wheel_mass": params.wheel_mass,
        "wheel_damping": params.wheel_damping,
        "half_track": params.track_width / 2,
        "chassis_mass": params.chassis_mass,
        "chassis_half_length": half_length,
        # Leave room for the wheels between the chassis sides.
        "chassis_half_width": params.track_width / 2 - params.wheel_width,
        "chassis_half_height": half_height,
        # Centre of mass a quarter of the box height below the axle: a stable pendulum.
        "chassis_z": -0.25 * half_height,
        "caster_radius": caster_radius,
        "caster_x": half_length - caster_radius,
        "caster_z": -r + caster_radius + params.caster_gap,
        "servo_gain": params.servo_gain,
        "torque_limit": params.torque_limit,
        "max_wheel_speed": params.max_wheel_speed,
    }
    fields = {k: repr(float(v)) for k, v in values.items()}
    sphere = params.wheel_contact == "sphere"
    fields["sphere_contype"] = "1" if sphere else "0"
    fields["cylinder_contype"] = "0" if sphere else "1"
    return Template(template).substitute(fields)


@contextlib.contextmanager
def _captured_warnings(mj):
    """Collect MuJoCo's warnings instead of letting it write ``MUJOCO_LOG.TXT``.

    MuJoCo prints a warning and appends it to ``MUJOCO_LOG.TXT`` in the current working
    directory unless a user warning handler is installed; nothing of wmrctl's may be written
    outside the output folder. The handler is process-wide, so the caller's own handler is
    restored afterwards.
    """
    caught: list[str] = []
    previous = mj.get_mju_user_warning()
    mj.set_mju_user_warning(caught.append)
    try:
        yield caught
    finally:
        mj.set_mju_user_warning(previous)


def _yaw_quat(theta: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation by ``theta`` about the world z axis."""
    return np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


class MujocoRobot:
    """MuJoCo differential-drive robot with a pure ``state -> next state`` interface.

    The ``MjModel`` is compiled once; one ``MjData`` is reused as scratch space but every
    call overwrites it entirely from the given state vector, so results never depend on
    previous calls.

    Parameters
    ----------
    params : MujocoParams, optional
        Physical and numerical parameters (defaults: ``MujocoParams()``).

    Attributes
    ----------
    params : MujocoParams
        The parameters the model was built from.
    model : mujoco.MjModel
        The compiled model (read-only by convention).
    xml : str
        The MJCF text it was compiled from.

    Raises
    ------
    MujocoNotInstalledError
        If the optional ``mujoco`` package is not installed.
    """

    def __init__(self, params: MujocoParams | None = None) -> None:
        mj = _import_mujoco()
        self._mj = mj
        self.params = params if params is not None else MujocoParams()
        self.xml = _model_xml(self.params)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self._data = mj.MjData(self.model)
        self._spec = int(mj.mjtState.mjSTATE_PHYSICS)
        self._nstates = int(mj.mj_stateSize(self.model, self._spec))
        self._nq = int(self.model.nq)
        self._chassis = int(mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, "chassis"))
        # Root free joint: qpos[0:3] position, qpos[3:7] quaternion (w, x, y, z).
        if self.model.jnt_type[0] != mj.mjtJoint.mjJNT_FREE or self.model.jnt_qposadr[0] != 0:
            raise RuntimeError("diffdrive.xml must start with the chassis free joint")
        # Warnings after which MuJoCo has reset the data (see MujocoUnstableError).
        bad = ("mjWARN_BADQACC", "mjWARN_BADQPOS", "mjWARN_BADQVEL")
        self._bad_warnings = tuple(getattr(mj.mjtWarning, name) for name in bad)
        #: MuJoCo's warning messages of the steps so far (never written to MUJOCO_LOG.TXT).
        self.warnings: list[str] = []
        with _captured_warnings(mj) as caught:
            self._rest = self._settle()
        self.warnings.extend(caught)

    # ------------------------------------------------------------------ state layout
    @property
    def nstates(self) -> int:
        """Length of the state vector (MuJoCo's ``mjSTATE_PHYSICS`` size; 17)."""
        return self._nstates

    def _load(self, state: np.ndarray, t: float) -> None:
        """Overwrite the scratch ``MjData`` with ``state`` and nothing else.

        ``mj_resetData`` clears everything the physics state does not hold: controls,
        applied forces, and the constraint solver's warm start (``qacc_warmstart``), which
        would otherwise make a step depend on the previous call.
        """
        state = np.asarray(state, dtype=float)
        if state.shape != (self._nstates,):
            raise ValueError(f"state must have shape ({self._nstates},), got {state.shape}")
        self._mj.mj_resetData(self.model, self._data)
        self._mj.mj_setState(self.model, self._data, state, self._spec)
        self._data.time = t

    def _get(self) -> np.ndarray:
        state = np.empty(self._nstates)
        self._mj.mj_getState(self.model, self._data, state, self._spec)
        return state

    def _settle(self) -> np.ndarray:
        """Rest state at pose (0, 0, 0): drop from exact contact height and let it settle.

        Soft contacts rest with a small penetration, so placing the wheels exactly tangent to
        the floor would start every run with a small bounce. Settling once (1 s, zero
        commands) and then zeroing the remaining velocities gives a true equilibrium.
        """
        mj, d = self._mj, self._data
        mj.mj_resetData(self.model, d)
        mj.mj_forward(self.model, d)
        mj.mj_step(self.model, d, nstep=int(round(1.0 / self.params.timestep)))
        d.qvel[:] = 0.0
        rest = self._get()
        # Put the settled robot back exactly at x = y = 0 with zero yaw (it may drift by
        # micrometres while settling); keep its settled height, pitch and roll.
        x, y, theta = self.pose(rest)
        rest[0:2] = 0.0
        rest[3:7] = _quat_mul(_yaw_quat(-theta), rest[3:7])
        return rest

    # ------------------------------------------------------------------ public API
    def initial_state(self, pose: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Physics state of the robot at rest on the floor at planar pose (x, y, theta).

        Parameters
        ----------
        pose : sequence of 3 floats, default (0, 0, 0)
            Position of the axle midpoint x, y [m] and heading theta [rad].

        Returns
        -------
        numpy.ndarray, shape (nstates,)
            The settled rest state moved to ``pose`` (zero velocities, wheel angles 0).
        """
        x, y, theta = (float(p) for p in pose)
        state = self._rest.copy()
        state[0] = x
        state[1] = y
        state[3:7] = _quat_mul(_yaw_quat(theta), self._rest[3:7])
        return state

    def wheel_speeds(self, v: float, w: float) -> tuple[float, float]:
        """Servo set points (omega_R, omega_L) [rad/s] for a command (v [m/s], w [rad/s]).

        Uses the radius the controller assumes, ``params.assumed_wheel_radius``.
        """
        r_a = self.params.assumed_wheel_radius
        half = 0.5 * self.params.track_width * w
        return (v + half) / r_a, (v - half) / r_a

    def substeps(self, dt: float) -> int:
        """Number of MuJoCo steps in a controller period ``dt`` [s].

        Raises
        ------
        ValueError
            If ``params.timestep`` does not divide ``dt``.
        """
        n = int(round(dt / self.params.timestep))
        if n < 1 or abs(n * self.params.timestep - dt) > 1e-9 * max(dt, 1.0):
            raise ValueError(
                f"dt={dt} must be a positive multiple of the MuJoCo timestep {self.params.timestep}"
            )
        return n

    def step(
        self,
        state: np.ndarray,
        v: float,
        w: float,
        dt: float,
        force: ForceFn | None = None,
        t0: float = 0.0,
        commands: np.ndarray | None = None,
    ) -> np.ndarray:
        """Advance the robot by ``dt`` with the command (v, w) held constant.

        Parameters
        ----------
        state : numpy.ndarray, shape (nstates,)
            Physics state at time ``t0`` (from :meth:`initial_state` or a previous step).
        v, w : float
            Commanded linear [m/s] and angular [rad/s] velocity, held over the period and
            mapped to wheel-speed set points by :meth:`wheel_speeds`.
        dt : float
            Period [s]; a multiple of ``params.timestep``.
        force : callable, optional
            ``force(t) -> (f_x [N], f_y [N], tau_z [N*m])``: external disturbance in the
            world frame on the chassis' centre of mass, evaluated at every MuJoCo step time
            ``t0 + i * timestep`` and held over that step.
        t0 : float, default 0
            Time at the start of the period [s]; only used to evaluate ``force``.
        commands : numpy.ndarray, shape (n, 2), optional
            A command ``(v, w)`` per MuJoCo step of the period instead of the held ``v, w``
            (an actuator's output, :mod:`wmrctl.core.actuator`), each held over its step.

        Returns
        -------
        numpy.ndarray, shape (nstates,)
            The state at ``t0 + dt``. A new array; ``state`` is not modified.

        Raises
        ------
        MujocoUnstableError
            If MuJoCo met a non-finite or huge acceleration, position or velocity (it would
            otherwise have reset the robot to the origin without saying so).
        """
        mj, d, ts = self._mj, self._data, self.params.timestep
        n = self.substeps(dt)
        self._load(state, t0)
        d.ctrl[:] = self.wheel_speeds(v, w)
        with _captured_warnings(mj) as warnings:
            if commands is not None:
                xfrc = d.xfrc_applied[self._chassis]
                for i in range(n):
                    d.ctrl[:] = self.wheel_speeds(commands[i, 0], commands[i, 1])
                    if force is not None:
                        f_x, f_y, tau_z = force(t0 + i * ts)
                        xfrc[0], xfrc[1], xfrc[5] = f_x, f_y, tau_z
                    mj.mj_step(self.model, d)
            elif force is None:
                mj.mj_step(self.model, d, nstep=n)
            else:
                xfrc = d.xfrc_applied[self._chassis]
                for i in range(n):
                    f_x, f_y, tau_z = force(t0 + i * ts)
                    xfrc[0], xfrc[1], xfrc[5] = f_x, f_y, tau_z
                    mj.mj_step(self.model, d)
        self.warnings.extend(warnings)
        for kind in self._bad_warnings:
            if d.warning[kind].number:
                raise MujocoUnstableError(
                    f"MuJoCo became unstable ({kind.name}) between t = {t0:.4g} s and "
                    f"t = {t0 + dt:.4g} s"
                )
        return self._get()

    def pose(self, state: np.ndarray) -> tuple[float, float, float]:
        """Planar pose (x [m], y [m], theta [rad]) of the chassis in ``state``.

        x, y are the axle midpoint's world position; theta is the yaw of the chassis
        quaternion, in (-pi, pi] (wrapped: unwrap a time series with ``numpy.unwrap``).
        """
        qw, qx, qy, qz = state[3:7]
        theta = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return float(state[0]), float(state[1]), theta

    def velocity(self, state: np.ndarray) -> tuple[float, float]:
        """Actual forward speed v [m/s] and yaw rate w [rad/s] of the chassis in ``state``."""
        _, _, theta = self.pose(state)
        qvel = state[self._nq : self._nq + 6]
        v = math.cos(theta) * qvel[0] + math.sin(theta) * qvel[1]
        # The free joint's angular velocity is in the body frame; with the chassis level,
        # its z component is the yaw rate.
        return float(v), float(qvel[5])
