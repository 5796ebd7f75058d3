"""The python-control blocks of the paper's Fig. 3, as ``control.NonlinearIOSystem`` objects.

Each block is a thin wrapper with the python-control ``(t, x, u, params)`` signature around the
plain functions of :mod:`wmrctl.core.trajectory`, :mod:`wmrctl.core.posture`,
:mod:`wmrctl.core.plant` and
:mod:`wmrctl.controllers`; signals are named strings and parameters carry their block's prefix
(:mod:`wmrctl.controllers.params`). All blocks of the sampled loop share the controller sample time
``dt`` (python-control's ``interconnect`` cannot mix time bases).

python-control re-evaluates every block's output several times per step while it resolves the
interconnection (and once more for the state update), so each output function remembers its last
``(t, x, u, params)`` and answers repeated calls without recomputing. The outputs are pure
functions of those arguments, which is what makes this one-entry cache exact.
"""

from __future__ import annotations

import control as ct
import numpy as np

from ..controllers import params as P
from ..controllers.guarded import call_law, call_update, make_step, read_only_gains
from ..controllers.signals import Command
from ..controllers.step import saturate
from ..core.actuator import ACTUATOR_SIGNALS, Actuator, actuated_step
from ..core.cache import LastValue
from ..core.columns import rows
from ..core.disturbance import SIGNALS as DISTURBANCE_SIGNALS
from ..core.exceptions import DivergedError
from ..core.plant import unicycle_rhs, unicycle_step
from ..core.posture import SIGNALS as ERROR_SIGNALS
from ..core.posture import posture_error
from ..core.sensor import SENSOR_SIGNALS
from ..core.trajectory import SIGNALS as REFERENCE_SIGNALS

#: Inputs of a generated controller block, in order.
CONTROLLER_INPUTS = (
    *ERROR_SIGNALS, *REFERENCE_SIGNALS, "x", "y", "theta", "v", "w",
)  # fmt: skip


def _finite_or_raise(t, values, what):
    if not np.all(np.isfinite(values)):
        raise DivergedError(t, f"non-finite {what}")
    return values


def _reference_row(r):
    """The reference sample (5,) of a controller block's inputs, one row for k columns (the
    reference has no state: every column of a column solve reads the same sample)."""
    if r.ndim == 1:
        return r
    if not (r == r[:1]).all():
        from .compat import ColumnsUnsupported

        raise ColumnsUnsupported("the columns of one solve read different reference samples")
    return r[0]


def reference_block(reference, dt, name="reference", times=None):
    """Reference generator: no inputs; outputs ``x_ref, y_ref, theta_ref, v_ref, w_ref``.

    Parameters
    ----------
    reference : wmrctl.core.trajectory.Reference
    dt : float
        Sample time [s] (0 for a continuous block).
    times : array_like, optional
        The simulation's sample grid. The reference is then evaluated on the whole grid at once
        (as the direct engine does) and looked up at those times, which is several times cheaper
        than evaluating it sample by sample; any other time is evaluated directly.
    """
    grid = None if times is None else np.asarray(times, dtype=float)
    table = None if grid is None else reference(grid).stacked()

    def out(t, x, u, params):
        if grid is not None and dt:
            k = int(round(t / dt))
            if 0 <= k < grid.size and grid[k] == t:
                return table[k]
        return reference(t).stacked()

    return ct.nlsys(
        None, LastValue(out), inputs=[], outputs=list(REFERENCE_SIGNALS), dt=dt, name=name
    )


def disturbance_block(source, dt, name="disturbance"):
    """Disturbance source: outputs ``d_x, d_y, d_theta`` at the sample times, for logging.

    The plant evaluates the same source at its integrator's substep times (a zero-order-held
    disturbance would change the physics), so this block is not wired into the plant.
    """

    def out(t, x, u, params):
        return source(t)

    return ct.nlsys(
        None,
        LastValue(out),
        inputs=[],
        outputs=list(DISTURBANCE_SIGNALS),
        dt=dt,
        name=name,
    )


def plant_block(params, disturbance, dt, substeps=4, name="plant", actuated=False):
    """Sampled unicycle of eq. (1): inputs ``v, w`` (held), states and outputs ``x, y, theta``.

    With ``actuated`` (a loop with an :func:`actuator_block`) the inputs are
    ``v_applied, w_applied`` (the actuator's output at the sample) and ``v, w`` (the command
    sent, held), and the update is :func:`wmrctl.core.actuator.actuated_step`: the applied
    command varies within the sample as the actuator makes it (parameters ``actuator_*``).

    Parameters
    ----------
    params : dict
        Block parameters; this block reads ``plant_uncertainty``.
    disturbance : callable
        ``d(t) -> (3,)`` world-frame velocity disturbance, evaluated at the RK4 substep times.
    dt : float
        Sample time [s].
    substeps : int
        RK4 substeps per sample.
    """

    def update(t, x, u, p):
        q = unicycle_step(t, x, u, dt, p["plant_uncertainty"], disturbance, substeps)
        return _finite_or_raise(t + dt, q, "robot pose")

    def actuated_update(t, x, u, p):
        act = Actuator.from_params(p)
        q, _ = actuated_step(
            t, x, u[..., 0:2], u[..., 2:4], dt, act, p["plant_uncertainty"], disturbance, substeps
        )
        return _finite_or_raise(t + dt, q, "robot pose")

    def out(t, x, u, p):
        return x

    return ct.nlsys(
        actuated_update if actuated else update,
        out,
        inputs=[*ACTUATOR_SIGNALS, "v", "w"] if actuated else ["v", "w"],
        outputs=["x", "y", "theta"],
        states=["x", "y", "theta"],
        params=P.pick(params, P.PLANT + (P.ACTUATOR if actuated else ())),
        dt=dt,
        name=name,
    )


def actuator_block(params, dt, substeps=4, name="actuator"):
    """Actuator between limiter and plant (:mod:`wmrctl.core.actuator`): inputs ``v, w`` (the
    command sent, held); states and outputs ``v_applied, w_applied``.

    The state is the applied command at the sample time; the output is the applied command
    just after it (the state on a channel with a lag or a rate limit, the sent command on a
    pass-through channel); the update is its value at the end of the sample, the last RK4 stage
    value the plant's update computes from the same numbers
    (:meth:`wmrctl.core.actuator.Actuator.stages`).

    Parameters
    ----------
    params : dict
        Block parameters; this block reads ``actuator_tau_v, actuator_tau_w`` [s] and
        ``actuator_rate_v, actuator_rate_w`` [m/s^2, rad/s^2] (inf: no rate limit).
    dt : float
        Sample time [s].
    substeps : int
        The plant's RK4 substeps (the stage times the actuator is evaluated at).
    """

    def update(t, x, u, p):
        return Actuator.from_params(p).stages(x, u, dt, substeps)[-1]

    def out(t, x, u, p):
        return Actuator.from_params(p).now(x, u)

    return ct.nlsys(
        update,
        LastValue(out, P.ACTUATOR),
        inputs=["v", "w"],
        outputs=list(ACTUATOR_SIGNALS),
        states=list(ACTUATOR_SIGNALS),
        params=P.pick(params, P.ACTUATOR),
        dt=dt,
        name=name,
    )


def continuous_plant_block(params, name="plant"):
    """Continuous-time unicycle of eq. (1) for linearisation.

    Inputs ``v, w, d_x, d_y, d_theta`` (the disturbance as an input, so that its input matrix
    shows up in ``control.linearize``); states and outputs ``x, y, theta``.
    """

    def rhs(t, x, u, p):
        return unicycle_rhs(x, u[0:2], p["plant_uncertainty"], u[2:5])

    return ct.nlsys(
        rhs,
        lambda t, x, u, p: x,
        inputs=["v", "w", *DISTURBANCE_SIGNALS],
        outputs=["x", "y", "theta"],
        states=["x", "y", "theta"],
        params=P.pick(params, P.PLANT),
        name=name,
    )


def error_block(dt, name="error", pose=("x", "y", "theta"), outputs=ERROR_SIGNALS):
    """Posture error of eq. (4): inputs reference and robot pose; outputs ``e_x, e_y, e_theta``.

    ``pose`` and ``outputs`` rename the pose inputs and the error outputs (the loop with a
    sensor computes the true error from ``x_true, y_true, theta_true`` as well).
    """

    def out(t, x, u, params):
        return posture_error(u[..., 0:3], u[..., 3:6])

    return ct.nlsys(
        None,
        LastValue(out),
        inputs=["x_ref", "y_ref", "theta_ref", *pose],
        outputs=list(outputs),
        dt=dt,
        name=name,
    )


def sensor_block(noise, dt, name="sensor"):
    """Pose sensor: inputs the true pose ``x_true, y_true, theta_true``; outputs the measured
    pose ``x, y, theta`` = true pose + n_k, which the error and controller blocks read.

    Parameters
    ----------
    noise : wmrctl.core.sensor.PoseNoise
        One run's noise, ``n(t)`` of the sample index ``round(t / dt)``: a function of time,
        so python-control's repeated evaluations of a sample agree, and ``control.linearize``
        sees it as a time-varying offset (zero Jacobian: the noise does not depend on the state).
    dt : float
        Sample time [s].
    """

    def out(t, x, u, params):
        return u + noise(t)

    return ct.nlsys(
        None,
        LastValue(out),
        inputs=list(SENSOR_SIGNALS[:3]),
        outputs=["x", "y", "theta"],
        dt=dt,
        name=name,
    )


def controller_block(spec, params, setup, dt, name=None):
    """A controller as one block, generated from its ``law`` and ``update`` functions.

    Inputs: the posture error, the reference sample, the measured pose and the command actually
    sent (``v, w``, read by the state update only, so there is no algebraic loop); state: the
    controller's ``states``; outputs ``v_cmd, w_cmd`` and the controller's own ``signals``.

    Parameters
    ----------
    spec : wmrctl.controllers.Controller
    params : dict
        The controller's block parameters (``{prefix}_{gain}``).
    setup : object
        ``spec.make_setup(scenario)``.
    dt : float
        Sample time [s] (0: a continuous-time block, for linearisation; ``update`` is then
        not used and the block is stateless).
    """
    n_in = len(CONTROLLER_INPUTS) - 2  # v, w only enter the update

    # The diagnostics of the last computed output (not block outputs): the update gets them in
    # sent.logged as in every engine. LastValue's one entry is that same computation.
    last = {}

    def out(t, x, u, p):
        g = read_only_gains(spec.gains(p))
        step = make_step(spec, t, dt, u[..., 0:3], _reference_row(u[..., 3:8]), u[..., 8:11], x, g,
                         setup)  # fmt: skip
        v_cmd, w_cmd, logged = call_law(spec, step)
        last["diagnostics"] = {s: logged[s] for s in spec.diagnostics}
        return rows([v_cmd, w_cmd, *(logged[s] for s in spec.signals)])

    out = LastValue(out, spec.param_names, n_used=n_in)

    def update(t, x, u, p):
        y = out(t, x, u, p)
        logged = {s: y[..., 2 + i] for i, s in enumerate(spec.signals)}
        logged.update(last["diagnostics"])
        g = read_only_gains(spec.gains(p))
        step = make_step(spec, t, dt, u[..., 0:3], _reference_row(u[..., 3:8]), u[..., 8:11], x, g,
                         setup)  # fmt: skip
        z = call_update(spec, step, Command(u[..., 11], u[..., 12], logged))
        return np.asarray(z, dtype=float).reshape(*u.shape[:-1], -1)

    states = list(spec.states) if dt else []
    return ct.nlsys(
        update if states else None,
        out,
        inputs=list(CONTROLLER_INPUTS),
        outputs=["v_cmd", "w_cmd", *spec.signals],
        states=states or None,
        params=params,
        dt=dt,
        name=name or spec.name,
    )


def limiter_block(params, dt, name="limiter"):
    """Command saturation to the robot's limits: inputs ``v_cmd, w_cmd``; outputs ``v, w``."""

    def out(t, x, u, p):
        v, w = saturate(u[..., 0], u[..., 1], p["limiter_v_max"], p["limiter_w_max"])
        return _finite_or_raise(t, rows([v, w]), "command")

    return ct.nlsys(
        None,
        LastValue(out, P.LIMITER),
        inputs=["v_cmd", "w_cmd"],
        outputs=["v", "w"],
        params=P.pick(params, P.LIMITER),
        dt=dt,
        name=name,
    )
