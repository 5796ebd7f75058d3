"""The actuator between the limiter and the plant: a first-order lag with a rate limit.

With an ``[actuator] kind = "first_order"`` section the plant does not receive the command
sent (``v, w``, after the limiter) but the actuator's output, the *applied* command
``u_a = (v_applied, w_applied)``, which follows the sent one per channel as

    du_a/dt = clip((u_s - u_a) / tau, -a, a)

with the time constant ``tau`` [s] and the rate limit ``a`` [m/s^2, rad/s^2] of the channel.
The sent command ``u_s`` is held over each sample (zero-order hold, as without an actuator), so
over a sample the equation has a closed-form solution, which is what this module evaluates
(at the plant integrator's stage times and at the end of the sample): no integration error,
whatever ``tau`` (``tau = 0`` is exact, not a stiff limit). With ``e_0 = u_s - u_a(0)``, the
knee ``a·tau`` (the error below which the lag, not the rate limit, sets the slope) and
``t_1 = max(|e_0| - a·tau, 0) / a``:

* for ``s < t_1`` the rate limit holds: ``|e(s)| = |e_0| - a·s`` (a straight line);
* from ``t_1`` on the lag holds: ``|e(s)| = min(|e_0|, a·tau)·exp(-(s - t_1)/tau)``
  (``0`` for ``tau = 0``: the channel has reached the command),

and ``u_a(s) = u_s - sign(e_0)·|e(s)|``. Without a rate limit (``a = inf``) this is the
exponential ``u_s - e_0·exp(-s/tau)``; with ``tau = 0`` and no rate limit ``u_a = u_s``
exactly. ``|du_a/dt| <= a`` everywhere (the slope of the exponential is ``|e|/tau <= a``).

The plant integrates eq. (1) with the applied command at its RK4 stage times
(:func:`wmrctl.core.plant.unicycle_step_varying`): the actuator is "integrated with the plant"
exactly, since it does not depend on the plant's state. Every engine calls :func:`actuated_step`
(the direct loop and the batch engine, over a leading run axis; the python-control ``plant``
block; the MuJoCo loop through :func:`applied`), so the physics lives here only.

Initial state
-------------
The applied command at t = 0 is the reference's ``(v_r(0), w_r(0))``: the robot is taken as
already moving along the reference (the tracking task under way, as the paper's runs start),
so that a lag does not add a start-up transient from rest that no controller can avoid and that
would dominate the short runs' metrics. It is known before the run, so every engine (the
python-control diagram's initial state included) starts from the same number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import layout
from .plant import stage_times, unicycle_step, unicycle_step_varying

__all__ = [
    "ACTUATOR_SIGNALS", "Actuator", "actuated_step", "applied", "continuous", "make_actuator",
]  # fmt: skip

#: Signals a loop with an actuator logs besides ``v, w`` (the command sent): the command the
#: plant receives at the sample times. Reserved: a controller may not log signals of these names.
ACTUATOR_SIGNALS = ("v_applied", "w_applied")


def applied(u0, u_sent, s, tau, rate):
    """The applied command ``s`` seconds after a sample starts (module docstring).

    Parameters
    ----------
    u0 : array_like, shape (..., 2)
        Applied command ``(v, w)`` at the start of the sample.
    u_sent : array_like, shape (..., 2)
        Command sent, held over the sample.
    s : array_like, shape (S,) or scalar
        Times since the start of the sample [s], >= 0.
    tau : array_like, shape (..., 2) or (2,)
        Time constants [s] per channel, >= 0.
    rate : array_like, shape (..., 2) or (2,)
        Rate limits [m/s^2, rad/s^2] per channel, > 0 (inf: none).

    Returns
    -------
    numpy.ndarray, shape ``s.shape + broadcast(...) + (2,)``
    """
    u0 = np.asarray(u0, dtype=float)
    u_sent = np.asarray(u_sent, dtype=float)
    tau = np.asarray(tau, dtype=float)
    rate = np.asarray(rate, dtype=float)
    s = np.asarray(s, dtype=float)
    e0 = u_sent - u0
    lagged = tau > 0
    if not np.any(np.isfinite(rate)):
        # No rate limit on any channel: the exponential alone, in a few array operations (the
        # batch engine's common case); expm1 keeps u0 exact at s = 0 and small steps accurate.
        with np.errstate(divide="ignore", invalid="ignore"):
            ss = s.reshape(s.shape + (1,) * np.ndim(e0 * tau))
            out = u0 - e0 * np.expm1(-ss / np.where(lagged, tau, 1.0))
        return out if np.all(lagged) else np.where(lagged, out, u_sent)
    m = np.abs(e0)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        # a·tau is nan for a = inf, tau = 0 (no lag, no limit): the knee is then 0.
        knee = np.where(lagged, rate * tau, 0.0)
        t1 = np.maximum(m - knee, 0.0) / rate
        ss = s.reshape(s.shape + (1,) * np.ndim(t1))
        line = m - rate * ss
        decay = np.exp(-(ss - t1) / np.where(lagged, tau, 1.0))
        tail = np.where(lagged, np.minimum(m, knee) * decay, 0.0)
        mag = np.where(ss < t1, line, tail)
        # The distance travelled from u0, so that s = 0 gives u0 itself (the state, bit for
        # bit); a channel without lag nor limit is the sent command itself.
        out = u0 + np.sign(e0) * (m - mag)
    return np.where(continuous(tau, rate), out, u_sent)


def continuous(tau, rate):
    """True for a channel whose applied command is continuous in time (a lag or a rate limit);
    False for a pass-through channel (``tau = 0``, no rate limit), which jumps to each command.
    """
    return (np.asarray(tau) > 0) | np.isfinite(rate)


@dataclass(frozen=True)
class Actuator:
    """A first-order lag with rate limit per channel (module docstring).

    Parameters
    ----------
    time_constant : array_like, shape (..., 2)
        ``[tau_v, tau_w]`` [s], >= 0; leading run axes allowed.
    rate_limit : array_like, shape (..., 2)
        ``[a_v, a_w]`` [m/s^2, rad/s^2], > 0; ``inf`` for none.
    """

    time_constant: np.ndarray
    rate_limit: np.ndarray

    def __post_init__(self):
        tau = np.asarray(self.time_constant, dtype=float)
        rate = np.asarray(self.rate_limit, dtype=float)
        if tau.ndim > 1 or rate.ndim > 1:
            # Per-run parameters stored channel by channel, as the loop's commands are
            # (wmrctl.core.layout): mixed layouts make every ufunc of a step slower.
            shape = np.broadcast_shapes(tau.shape, rate.shape)
            tau_c, rate_c = layout.empty(shape[:-1], 2), layout.empty(shape[:-1], 2)
            tau_c[...], rate_c[...] = tau, rate
            tau, rate = tau_c, rate_c
        object.__setattr__(self, "time_constant", tau)
        object.__setattr__(self, "rate_limit", rate)

    @property
    def passthrough(self) -> bool:
        """True when every run's applied command is the sent one (tau = 0, no rate limit)."""
        return bool(np.all(self.time_constant == 0) and np.all(np.isinf(self.rate_limit)))

    @property
    def run_shape(self) -> tuple:
        """The run axes of the parameters."""
        return np.broadcast_shapes(self.time_constant.shape[:-1], self.rate_limit.shape[:-1])

    def at(self, u0, u_sent, s):
        """:func:`applied` with this actuator's parameters."""
        return applied(u0, u_sent, s, self.time_constant, self.rate_limit)

    def now(self, u0, u_sent):
        """The applied command at the start of a sample (``s = 0``): the state ``u0`` on a
        continuous channel, the sent command on a pass-through one (what the loops log)."""
        return self.at(u0, u_sent, 0.0)

    def stages(self, u0, u_sent, dt, substeps):
        """The applied command at the RK4 stage times of a sample, shape
        ``(2·substeps + 1, ..., 2)``; the last is the actuator's state at the next sample."""
        return self.at(u0, u_sent, stage_times(0.0, dt, substeps))

    @classmethod
    def from_params(cls, p):
        """The actuator of the block parameters ``p`` (``actuator_tau_v``, ...), None without."""
        if "actuator_tau_v" not in p:
            return None
        tau = np.stack(np.broadcast_arrays(p["actuator_tau_v"], p["actuator_tau_w"]), axis=-1)
        rate = np.stack(np.broadcast_arrays(p["actuator_rate_v"], p["actuator_rate_w"]), axis=-1)
        return cls(tau, rate)


def actuated_step(t, q, u_applied, u_sent, dt, actuator, uncertainty=0.0, disturbance=None,
                  substeps=4):  # fmt: skip
    """One sample of actuator and plant: ``(q(t + dt), u_applied(t + dt))``.

    The sent command is held over ``[t, t + dt]``; the applied command follows it by
    :func:`applied`, evaluated at the RK4 stage times of :func:`wmrctl.core.plant.stage_times`
    and fed to :func:`wmrctl.core.plant.unicycle_step_varying`. A pass-through actuator
    (``tau = 0`` and no rate limit on every channel of every run) calls
    :func:`wmrctl.core.plant.unicycle_step` with the held command, so that its numbers are
    those of the loop without an actuator bit for bit.

    Parameters
    ----------
    t : float
        Start of the sample [s].
    q : array_like, shape (..., 3)
        Pose at ``t``.
    u_applied : array_like, shape (..., 2)
        Applied command at ``t`` (the actuator's state).
    u_sent : array_like, shape (..., 2)
        Command sent at ``t``, held.
    dt : float
        Sample time [s].
    actuator : Actuator
        The lag and rate limit.
    uncertainty : float or array_like
        Δ of eq. (1).
    disturbance : callable, array_like or None
        As for :func:`wmrctl.core.plant.unicycle_step`.
    substeps : int
        RK4 steps per sample.

    Returns
    -------
    q_next : numpy.ndarray, shape (..., 3)
    u_next : numpy.ndarray, shape (..., 2)
    """
    if actuator.passthrough:
        q_next = unicycle_step(t, q, u_sent, dt, uncertainty, disturbance, substeps)
        return q_next, np.asarray(u_sent, dtype=float)
    stages = actuator.stages(u_applied, u_sent, dt, substeps)
    q_next = unicycle_step_varying(t, q, stages, dt, uncertainty, disturbance, substeps)
    return q_next, stages[-1]


def make_actuator(config):
    """The actuator of a scenario's ``[actuator]`` section; None for ``kind = "none"``.

    ``config`` has ``kind`` and, for ``"first_order"``, ``time_constant`` and ``rate_limit``
    (None for none), each a pair or an array with the run first (the batch engine's per-run
    values).
    """
    kind = config.kind
    if kind == "none":
        return None
    if kind == "first_order":
        rate = config.rate_limit
        rate = np.inf if rate is None else np.asarray(rate, dtype=float)
        tau = np.asarray(config.time_constant, dtype=float)
        tau, rate = np.broadcast_arrays(tau, np.asarray(rate, dtype=float))
        return Actuator(tau, rate)
    raise ValueError(f"unknown actuator kind {kind!r}")
