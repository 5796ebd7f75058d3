"""The unicycle plant of eq. (1): ``q̇ = (1 + Δ)·S(q)·u + d(t)``, continuous and sampled.

``q = [x [m], y [m], theta [rad]]``, ``u = [v [m/s], w [rad/s]]``. The paper writes the model
uncertainty as ΔS(q) = Δ·S(q) with a constant Δ (``uncertainty``): the robot realises (1 + Δ)
times the commanded velocities, as a wheel-radius error would cause. ``d(t)`` is an additive
world-frame velocity disturbance (see :mod:`wmrctl.core.disturbance`).

The sampled form is exact zero-order-hold semantics: the command computed at t_k is held over
[t_k, t_k + dt] while the continuous model is integrated by classical RK4 with ``substeps``
substeps, the disturbance evaluated at the substep times. All functions broadcast over leading
run axes, so the python-control block (one run) and batch simulations (many runs) share them.
"""

from __future__ import annotations

import functools

import numpy as np

from . import layout

STATES = ("x", "y", "theta")
INPUTS = ("v", "w")


def unicycle_rhs(q, u, uncertainty=0.0, d=0.0):
    """Right-hand side of eq. (1).

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Pose ``[x, y, theta]``.
    u : array_like, shape (..., 2)
        Command ``[v, w]``.
    uncertainty : float or array_like
        Δ, the relative velocity error of the robot (ΔS = Δ·S).
    d : array_like, shape (..., 3)
        World-frame disturbance ``[d_x [m/s], d_y [m/s], d_theta [rad/s]]``.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    q = np.asarray(q, dtype=float)
    u = np.asarray(u, dtype=float)
    gain = 1.0 + np.asarray(uncertainty, dtype=float)
    v = gain * u[..., 0]
    theta = q[..., 2]
    # Filling a preallocated array is several times cheaper than np.stack on small arrays,
    # and this function is the innermost loop of every simulation.
    qdot = layout.empty(np.broadcast_shapes(q.shape[:-1], v.shape), 3)
    qdot[..., 0] = v * np.cos(theta)
    qdot[..., 1] = v * np.sin(theta)
    qdot[..., 2] = gain * u[..., 1]
    qdot += d
    return qdot


def stage_times(t, dt, substeps=4):
    """Times [s] of the RK4 stages of the sample ``[t, t + dt]``: ``t + j·h/2``, j = 0..2·substeps.

    :func:`unicycle_step` evaluates the disturbance there; the last one is the next sample's first.
    """
    return t + (0.5 * dt / substeps) * np.arange(2 * substeps + 1)


@functools.lru_cache(maxsize=16)
def _rk4_tables(h, substeps):
    """Constant tables of :func:`unicycle_step` for substep ``h`` [s] and ``substeps``.

    With the 2·substeps + 1 stage values ``D_j`` of the disturbance and ``W = (1 + Δ)·w``, the
    4·substeps RK4 stage headings are ``θ + tau·W + M @ D_theta``; ``weights`` are the RK4
    weights h/6·(1, 2, 2, 1) of those stages and ``simpson`` the weights of the ``D_j`` in a
    whole sample's increment (h/6 per substep times 1, 4, 1).
    """
    n, m = substeps, 2 * substeps + 1
    tau = np.empty(4 * n)
    mix = np.zeros((4 * n, m))
    before = np.zeros(m)  # weights of D_j in the heading at the start of the current substep
    for i in range(n):
        tau[4 * i : 4 * i + 4] = i * h + np.array([0.0, 0.5 * h, 0.5 * h, h])
        mix[4 * i : 4 * i + 4] = before
        mix[4 * i + 1, 2 * i] += 0.5 * h
        mix[4 * i + 2, 2 * i + 1] += 0.5 * h
        mix[4 * i + 3, 2 * i + 1] += h
        before[2 * i : 2 * i + 3] += np.array([1.0, 4.0, 1.0]) * (h / 6.0)
    weights = np.tile(np.array([1.0, 2.0, 2.0, 1.0]) * (h / 6.0), n)
    for arr in (tau, mix, weights, before):
        arr.flags.writeable = False
    return tau, mix, weights, before


def unicycle_step(t, q, u, dt, uncertainty=0.0, disturbance=None, substeps=4):
    """Integrate eq. (1) over one sample ``[t, t + dt]`` with the command ``u`` held (ZOH).

    Parameters
    ----------
    t : float
        Start of the sample [s].
    q : array_like, shape (..., 3)
        Pose at ``t``.
    u : array_like, shape (..., 2)
        Command held over the sample.
    dt : float
        Sample time [s].
    uncertainty : float or array_like
        Δ of eq. (1).
    disturbance : callable, array_like or None
        ``d(t) -> array (..., 3)``, evaluated at the RK4 stage times (:func:`stage_times`); or
        those values already evaluated, shape ``(2·substeps + 1, ..., 3)``; None for d = 0.
    substeps : int
        RK4 steps per sample.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Pose at ``t + dt``.

    Notes
    -----
    Classical RK4, written out for this right-hand side. Eq. (1) depends on the state only
    through theta, and thetȧ = (1 + Δ)·w + d_theta(t) does not depend on the state at all, so
    every RK4 stage heading of every substep is known before any cosine is taken:
    ``θ, θ + h/2·(W + d_θ0), θ + h/2·(W + d_θm), θ + h·(W + d_θm)`` from the substep's start
    heading, with ``W = (1 + Δ)·w``: all of them are one constant linear map of W and the
    disturbance's stage values (``_rk4_tables``). All ``4·substeps`` cosines and sines are
    then two vectorised calls, and the position increments are the RK4-weighted sums
    ``h/6·(c1 + 2c2 + 2c3 + c4)`` (the disturbance enters with the weights ``h/6·(1, 4, 1)`` of
    its stage values). This is the same arithmetic as stage-by-stage RK4 up to rounding (a test
    checks it against the textbook form), for a fraction of the NumPy calls: it is the innermost
    loop of every simulation.
    """
    q = np.asarray(q, dtype=float)
    u = np.asarray(u, dtype=float)
    h = dt / substeps
    gain = 1.0 + np.asarray(uncertainty, dtype=float)
    v_real = gain * u[..., 0]
    w_real = gain * u[..., 1]
    if disturbance is None:
        d = np.zeros((2 * substeps + 1, 3))
    elif callable(disturbance):
        d = np.asarray(disturbance(stage_times(t, dt, substeps)), dtype=float)
    else:
        d = np.asarray(disturbance, dtype=float)
    run_shape = np.broadcast_shapes(q.shape[:-1], v_real.shape, d.shape[1:-1])
    # Align the disturbance's own run axes (possibly none) with the trailing run axes.
    d = d.reshape(d.shape[:1] + (1,) * (len(run_shape) - d.ndim + 2) + d.shape[1:])
    m, d_shape = d.shape[0], d.shape[1:-1]
    tau, mix, weights, simpson = _rk4_tables(h, substeps)
    theta = q[..., 2]
    d_theta = d[..., 2].reshape(m, -1)
    # Every stage heading of every substep: θ + tau·W + mix @ D_theta, shape (4·substeps, ...).
    stages = (mix @ d_theta).reshape(tau.shape + d_shape)
    stages = stages + tau.reshape(tau.shape + (1,) * len(run_shape)) * w_real
    stages += theta
    flat = stages.reshape(tau.size, -1)
    cos_sum = (weights @ np.cos(flat)).reshape(stages.shape[1:])
    sin_sum = (weights @ np.sin(flat)).reshape(stages.shape[1:])
    out = layout.empty(run_shape, 3)
    out[..., 0] = (
        q[..., 0] + v_real * cos_sum + (simpson @ d[..., 0].reshape(m, -1)).reshape(d_shape)
    )
    out[..., 1] = (
        q[..., 1] + v_real * sin_sum + (simpson @ d[..., 1].reshape(m, -1)).reshape(d_shape)
    )
    out[..., 2] = theta + dt * w_real + (simpson @ d_theta).reshape(d_shape)
    return out


def unicycle_step_varying(t, q, u, dt, uncertainty=0.0, disturbance=None, substeps=4):
    """Integrate eq. (1) over ``[t, t + dt]`` with a command that varies within the sample.

    The RK4 of :func:`unicycle_step`, given the command at the stage times of
    :func:`stage_times` instead of one held value (an actuator's output:
    :mod:`wmrctl.core.actuator`). Since thetȧ = (1 + Δ)·w(t) + d_theta(t) still does not
    depend on the state, the angular command enters the stage headings exactly as the heading
    disturbance does (the same constant linear map), and the linear one multiplies each stage's
    cosine and sine. For a constant ``u`` this is the same RK4 as :func:`unicycle_step` up to
    rounding.

    Parameters
    ----------
    t : float
        Start of the sample [s].
    q : array_like, shape (..., 3)
        Pose at ``t``.
    u : array_like, shape (2·substeps + 1, ..., 2)
        Command ``[v, w]`` at the stage times ``t + j·h/2``, j = 0..2·substeps.
    dt : float
        Sample time [s].
    uncertainty : float or array_like
        Δ of eq. (1).
    disturbance : callable, array_like or None
        As for :func:`unicycle_step`.
    substeps : int
        RK4 steps per sample.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Pose at ``t + dt``.
    """
    q = np.asarray(q, dtype=float)
    u = np.asarray(u, dtype=float)
    h = dt / substeps
    gain = 1.0 + np.asarray(uncertainty, dtype=float)
    v_real = gain * u[..., 0]  # (m, ...)
    w_real = gain * u[..., 1]
    m = 2 * substeps + 1
    if disturbance is None:
        d = np.zeros((m, 3))
    elif callable(disturbance):
        d = np.asarray(disturbance(stage_times(t, dt, substeps)), dtype=float)
    else:
        d = np.asarray(disturbance, dtype=float)
    run_shape = np.broadcast_shapes(q.shape[:-1], v_real.shape[1:], d.shape[1:-1])
    d = d.reshape(d.shape[:1] + (1,) * (len(run_shape) - d.ndim + 2) + d.shape[1:])
    tau, mix, weights, simpson = _rk4_tables(h, substeps)
    # The heading rate at the stage times, command and disturbance together.
    rate = np.broadcast_to(w_real + d[..., 2], (m,) + run_shape).reshape(m, -1)
    stages = (mix @ rate).reshape(tau.shape + run_shape) + q[..., 2]
    # The linear command at each RK4 stage: k1 at stage time 2i, k2 and k3 at 2i + 1, k4 at
    # 2i + 2 of substep i.
    index = (2 * np.arange(substeps)[:, None] + np.array([0, 1, 1, 2])).reshape(-1)
    v_stage = np.broadcast_to(v_real, (m,) + run_shape)[index]
    flat = stages.reshape(tau.size, -1)
    vflat = v_stage.reshape(tau.size, -1)
    cos_sum = (weights @ (vflat * np.cos(flat))).reshape(run_shape)
    sin_sum = (weights @ (vflat * np.sin(flat))).reshape(run_shape)
    dx = np.broadcast_to(d[..., 0], (m,) + run_shape).reshape(m, -1)
    dy = np.broadcast_to(d[..., 1], (m,) + run_shape).reshape(m, -1)
    out = layout.empty(run_shape, 3)
    out[..., 0] = q[..., 0] + cos_sum + (simpson @ dx).reshape(run_shape)
    out[..., 1] = q[..., 1] + sin_sum + (simpson @ dy).reshape(run_shape)
    out[..., 2] = q[..., 2] + (simpson @ rate).reshape(run_shape)
    return out


def unicycle_jacobian(q, u, uncertainty=0.0):
    """Analytic Jacobians ``(A, B) = (∂q̇/∂q, ∂q̇/∂u)`` of eq. (1) (d does not depend on q, u).

    Returns
    -------
    A : numpy.ndarray, shape (..., 3, 3)
    B : numpy.ndarray, shape (..., 3, 2)
    """
    q = np.asarray(q, dtype=float)
    u = np.asarray(u, dtype=float)
    gain = 1.0 + np.asarray(uncertainty, dtype=float)
    theta, v = q[..., 2], u[..., 0]
    shape = np.broadcast_shapes(theta.shape, v.shape, np.shape(gain))
    c, s = np.cos(theta), np.sin(theta)
    A = np.zeros(shape + (3, 3))
    A[..., 0, 2] = -gain * v * s
    A[..., 1, 2] = gain * v * c
    B = np.zeros(shape + (3, 2))
    B[..., 0, 0] = gain * c
    B[..., 1, 0] = gain * s
    B[..., 2, 1] = gain
    return A, B
