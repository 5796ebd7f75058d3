"""The one control step: posture error → controller law → actuator limits → state update.

Every engine calls :func:`control_step` for each sample — the direct loop and the batch engine
(:mod:`wmrctl.engines.direct`), the step API (:mod:`wmrctl.engines.stepper`) and the MuJoCo
loop — so a controller's sample is sequenced in exactly one place. The python-control blocks of
:mod:`wmrctl.systems` call the same ``law``/``update`` functions of the controller, split into
blocks as ``control.interconnect`` needs them; tests pin every engine to the others to 1e-9.
Both call the controller's code through :mod:`wmrctl.controllers.guarded` (read-only inputs,
the output checked at every sample, a failure one line).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..core.actuator import ACTUATOR_SIGNALS
from ..core.posture import posture_error
from .guarded import call_law, call_update, make_step
from .signals import Command

__all__ = [
    "COMMON_SIGNALS", "OWN_EXCESS_SIGNALS", "StepResult", "control_step", "is_actuated",
    "loop_signals", "recordable_signals", "saturate",
]  # fmt: skip

# Signals every loop logs, in this order; a controller's own signals follow.
COMMON_SIGNALS = (
    "x_ref", "y_ref", "theta_ref", "v_ref", "w_ref", "x", "y", "theta",
    "e_x", "e_y", "e_theta", "v_cmd", "w_cmd", "v", "w", "d_x", "d_y", "d_theta",
)  # fmt: skip


#: The diagnostics of a law that saturates inside (``Controller(diagnostics=...)``): per sample,
#: how far its unsaturated small-signal extension would have gone beyond its own output bound,
#: in m/s and rad/s (>= 0). A law that does not declare them has none: read them as 0.
OWN_EXCESS_SIGNALS = ("own_excess_v", "own_excess_w")


def loop_signals(spec, actuated=False):
    """Every logged signal of ``spec``'s loop: :data:`COMMON_SIGNALS`, then its own.

    With ``actuated`` (a loop with an ``[actuator]``), ``v_applied, w_applied`` (the command
    the plant receives) come between the two; without, the list is what it always was, so that
    the time series of a loop without an actuator keep their columns.
    """
    extra = list(ACTUATOR_SIGNALS) if actuated else []
    return list(COMMON_SIGNALS) + extra + list(spec.signals)


def is_actuated(scenario) -> bool:
    """True when ``scenario`` has an actuator between the limiter and the plant."""
    act = getattr(scenario, "actuator", None)
    return act is not None and act.kind != "none"


def recordable_signals(spec, actuated=False):
    """What a loop can record when asked: :func:`loop_signals`, then ``spec.diagnostics``."""
    return loop_signals(spec, actuated=actuated) + list(spec.diagnostics)


class StepResult(NamedTuple):
    """One control sample.

    Attributes
    ----------
    e : numpy.ndarray, shape (..., 3)
        Posture error (eq. 4).
    v_cmd, w_cmd : numpy.ndarray
        The law's command before the limits [m/s], [rad/s].
    v, w : numpy.ndarray
        The command sent, after the ``[robot]`` limits.
    logged : dict
        The controller's own signals.
    z_next : numpy.ndarray, shape (..., n)
        The controller's state for the next sample.
    """

    e: np.ndarray
    v_cmd: np.ndarray
    w_cmd: np.ndarray
    v: np.ndarray
    w: np.ndarray
    logged: dict
    z_next: np.ndarray


def saturate(v, w, v_max=np.inf, w_max=np.inf):
    """Clip the command to the robot's limits ``|v| <= v_max`` [m/s], ``|w| <= w_max`` [rad/s]."""
    # minimum/maximum rather than np.clip: same result, a fraction of the call overhead.
    return np.maximum(np.minimum(v, v_max), -v_max), np.maximum(np.minimum(w, w_max), -w_max)


def control_step(spec, t, r, q, z, g, s, v_max=np.inf, w_max=np.inf, dt=np.nan):
    """One sample of ``spec`` at time ``t``: error, law, limits, state update.

    Parameters
    ----------
    spec : wmrctl.controllers.Controller
    t : float
        Sample time [s].
    r : numpy.ndarray, shape (5,)
        Reference sample ``(x_r, y_r, theta_r, v_r, w_r)``.
    q : numpy.ndarray, shape (..., 3)
        Measured pose(s).
    z : numpy.ndarray, shape (..., n)
        Controller state(s).
    g : mapping
        The controller's gains (:meth:`~wmrctl.controllers.spec.Controller.gains`).
    s : object
        The controller's setup (:meth:`~wmrctl.controllers.spec.Controller.make_setup`).
    v_max, w_max : float or array_like
        Actuator limits [m/s], [rad/s].
    dt : float
        Controller sample period [s], the law's ``step.dt``.

    Returns
    -------
    StepResult
    """
    # One step for the law and the update (its arrays read-only views: they are the engine's).
    step = make_step(spec, t, dt, posture_error(r[0:3], q), r, q, z, g, s)
    v_cmd, w_cmd, logged = call_law(spec, step)
    v, w = saturate(v_cmd, w_cmd, v_max, w_max)
    z_next = call_update(spec, step, Command(v, w, logged))
    return StepResult(step.error, v_cmd, w_cmd, v, w, logged, z_next)
