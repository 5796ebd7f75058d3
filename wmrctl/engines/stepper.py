"""The controllers of Fig. 3 as step objects, for any control loop: ``step(t, pose) -> (v, w)``.

:func:`controller` builds, from a scenario, the part of the loop that a real robot runs: the
reference, the posture error (eq. 4), the controller (feed-forward eq. 9 + fuzzy feedback
eqs. 10-11, or backstepping) and the command limiter. A robot's timer callback or a ROS 2 node
calls :meth:`SteppedController.step` once per controller sample with the measured pose and sends
the returned (v, w) to its wheels::

    ctrl = wmrctl.stepped_controller(wmrctl.load_scenario(), "fuzzy")
    v, w = ctrl.step(t, (x, y, theta))

The step object calls the same functions as the python-control blocks of
:mod:`wmrctl.systems.blocks` and the direct loop of :mod:`wmrctl.engines.direct`
(:mod:`wmrctl.controllers`, :mod:`wmrctl.core.posture`, :mod:`wmrctl.core.trajectory`), and
keeps the same discrete state (the paper controller's previous pose, command and output, and
its ∫e_x). Stepping it along a simulated run therefore reproduces the simulated commands bit for
bit (``tests/engines/test_stepper.py``).

Timing
------
The controller is a discrete-time system with the scenario's sample time ``dt``, as in the paper
("t − 1" is the previous sample): call :meth:`~SteppedController.step` every ``dt`` seconds. The
time ``t`` [s] selects the reference sample (t = 0 is the start of the reference); the internal
updates (∫e_x dt and the measured velocity of eq. 9, pose change / dt) use the nominal ``dt``,
so a late call tracks the right reference point but its velocity estimate from the measured
poses assumes one nominal period.
The first call after :meth:`~SteppedController.reset` starts the feed-forward from the measured
pose with zero delayed velocity error, as the simulated loop does at t = 0.

Actuator
--------
With an ``[actuator]`` in the scenario the step object also follows the modelled actuator
(:mod:`wmrctl.core.actuator`): each step advances its applied command over the previous
sample (from the reference's ``v_r, w_r`` at the first step) and logs it in
``SteppedController.signals`` as ``v_applied, w_applied``, what the plant receives at
this sample; :meth:`~SteppedController.step` still returns the command sent. A simulated
loop built on it (the MuJoCo loop) gives that applied command to its plant; on a real robot,
whose actuators are its own, it is the model's prediction.

The heading may be given on any 2π branch (e.g. wrapped to (−π, π] as a ROS quaternion gives
it): every law uses it through a wrapped e_theta, a wrapped heading change, or sin and cos.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..controllers.binding import bind
from ..controllers.guarded import call_initial_state
from ..controllers.step import control_step, is_actuated, loop_signals, recordable_signals
from ..core.actuator import Actuator
from ..core.exceptions import DivergedError

__all__ = ["SteppedController", "controller", "stepped_controller"]


class SteppedController:
    """One controller of Fig. 3 with its discrete state, stepped sample by sample.

    Build it with :func:`stepped_controller`.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    name : str
    params : dict, optional
        As for :func:`stepped_controller`.
    binding : wmrctl.controllers.binding.Binding, optional
        ``bind(scenario, name, params)`` when the caller has built it (its reference and setup
        are used, not built again).

    Attributes
    ----------
    scenario : Scenario
        The scenario it was built from (reference, gains, limits, ``dt``).
    name : str
        The controller, a registered one (:func:`wmrctl.controller_names`).
    dt : float
        Sample time [s]: call :meth:`step` every ``dt`` seconds.
    params : dict
        The block parameters it uses (:mod:`wmrctl.controllers.params`), overrides applied.
    signals : dict of str -> float
        The named signals of the last step (reference, pose, errors, ``v_cmd, w_cmd`` before
        and ``v, w`` after saturation, and ``v_ff, w_ff, v_fb, w_fb`` for the fuzzy controller),
        for logging; empty after :meth:`reset`.
    """

    def __init__(self, scenario, name, params=None, *, binding=None, diagnostics=False):
        b = bind(scenario, name, params) if binding is None else binding
        for k, v in b.params.items():
            if np.ndim(v) != 0:
                raise ValueError(f"block parameter {k} must be a scalar (one robot), got {v!r}")
        self.spec = b.spec
        self.name = self.spec.name
        self.scenario = scenario
        self.dt = b.dt
        self.params = dict(b.params)
        self._gains = b.gains
        self._reference = b.reference
        self._setup = b.setup
        self._config = b.config
        # A law's diagnostics (Controller(diagnostics=), e.g. own_excess_v) when asked only.
        order = recordable_signals if diagnostics else loop_signals
        self._order = order(self.spec, actuated=is_actuated(scenario))
        self._actuator = Actuator.from_params(self.params)
        self._substeps = scenario.simulation.substeps
        self.reset()

    def reset(self):
        """Forget the past: the next :meth:`step` is the first sample of a run."""
        self._state = None
        self._t_prev = -math.inf
        self._applied = None  # the actuator's state and the last command sent
        self.signals = {}

    @property
    def state(self):
        """The controller's discrete state (named by ``spec.states``), None before a step."""
        return (
            None
            if self._state is None
            else dict(zip(self.spec.states, self._state.tolist(), strict=True))
        )

    def step(self, t, pose):
        """Compute the command for the sample at time ``t`` from the measured ``pose``.

        Parameters
        ----------
        t : float
            Time of this sample [s] on the reference's clock; must increase from call to call.
        pose : sequence of 3 floats
            Measured pose ``(x [m], y [m], theta [rad])`` of the robot (axle midpoint, heading).

        Returns
        -------
        v, w : float
            Linear [m/s] and angular [rad/s] velocity to hold until the next sample (after the
            scenario's ``[robot]`` limits).

        Raises
        ------
        ValueError
            If ``t`` does not increase or the pose is not three finite numbers.
        wmrctl.systems.blocks.DivergedError
            If the command is not finite (e.g. an infinite gain); the state is left unchanged.
        """
        t = float(t)
        if not t > self._t_prev:
            raise ValueError(
                f"t must increase from step to step (got {t!r} after {self._t_prev!r}); "
                "call reset() to start again"
            )
        q = np.asarray(pose, dtype=float)
        if q.shape != (3,) or not np.all(np.isfinite(q)):
            raise ValueError(f"pose must be three finite numbers (x, y, theta), got {pose!r}")
        p = self.params
        if self._state is None:
            self._state = call_initial_state(self.spec, q, self._config)
        ref = self._reference(t).stacked()
        step = control_step(
            self.spec, t, ref, q, self._state, self._gains, self._setup,
            p["limiter_v_max"], p["limiter_w_max"], self.dt,
        )  # fmt: skip
        if not (np.isfinite(step.v) and np.isfinite(step.w)):
            raise DivergedError(t, "non-finite command")
        self._state = np.asarray(step.z_next, dtype=float)
        self._t_prev = t
        e = step.e
        signals = dict(zip(("x_ref", "y_ref", "theta_ref", "v_ref", "w_ref"), ref, strict=True))
        signals.update(step.logged)
        signals.update(x=q[0], y=q[1], theta=q[2], e_x=e[0], e_y=e[1], e_theta=e[2])
        signals.update(v_cmd=step.v_cmd, w_cmd=step.w_cmd, v=step.v, w=step.w)
        if self._actuator is not None:
            signals.update(zip(("v_applied", "w_applied"), self._actuate(ref, step), strict=True))
        self.signals = {k: float(signals[k]) for k in self._order if k in signals}
        return float(step.v), float(step.w)

    def _actuate(self, ref, step):
        """The applied command at this sample: the actuator over the previous sample (one
        nominal ``dt``, the sent command held), then its output for the new command."""
        act, sent = self._actuator, np.array([step.v, step.w], dtype=float)
        if self._applied is None:
            u_act = np.array([ref[3], ref[4]], dtype=float)
        else:
            u_act = act.stages(*self._applied, self.dt, self._substeps)[-1]
        self._applied = (u_act, sent)
        return act.now(u_act, sent)

    def __repr__(self):
        return f"<SteppedController {self.name!r} of scenario {self.scenario.name!r}, dt={self.dt}>"


def stepped_controller(scenario, name="fuzzy", params=None):
    """A controller of ``scenario`` as a step object for any sampled control loop.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Gives the reference, the controller's gains, the ``[robot]`` limits and ``dt``.
    name : str
        A registered controller (:func:`wmrctl.controller_names`), e.g. ``"fuzzy"`` (the paper's
        feed-forward + fuzzy feedback) or ``"backstepping"``.
    params : dict, optional
        Block-parameter overrides (the prefixed names of :mod:`wmrctl.controllers.params`, e.g.
        ``{"fuzzy_kv": 2.0}``), scalars only.

    Returns
    -------
    SteppedController
        With ``reset()`` and ``step(t, pose) -> (v, w)``.

    Examples
    --------
    >>> import wmrctl
    >>> ctrl = wmrctl.stepped_controller(wmrctl.load_scenario(), "backstepping")
    >>> v, w = ctrl.step(0.0, (0.0, 0.0, 0.0))
    """
    return SteppedController(scenario, name, params)


def controller(scenario, name="fuzzy", params=None):
    """Deprecated name of :func:`~wmrctl.engines.stepper.stepped_controller` (warns once).

    Kept for one release.

    ``wmrctl.controller`` read like ``wmrctl.Controller`` (the interface) and
    ``wmrctl.controllers`` (the package); the new name says what it returns.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    name : str, optional
    params : dict, optional
        As for :func:`stepped_controller`.

    Returns
    -------
    SteppedController
        ``stepped_controller(scenario, name, params)``.
    """
    global _WARNED
    if not _WARNED:
        _WARNED = True
        warnings.warn(
            "wmrctl.controller() is renamed wmrctl.stepped_controller(); the old name goes in "
            "the next release",
            FutureWarning,
            stacklevel=2,
        )
    return stepped_controller(scenario, name, params)


_WARNED = False
