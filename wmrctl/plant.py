"""The unicycle plant of eq. (1): ``q̇ = (1 + Δ)·S(q)·u + d(t)``, continuous and sampled.

``q = [x [m], y [m], theta [rad]]``, ``u = [v [m/s], w [rad/s]]``. The paper writes the model
uncertainty as ΔS(q) = Δ·S(q) with a constant Δ (``uncertainty``): the robot realises (1 + Δ)
times the commanded velocities, as a wheel-radius error would cause. ``d(t)`` is an additive
world-frame velocity disturbance (see :mod:`wmrctl.disturbance`).

The sampled form is exact zero-order-hold semantics: the command computed at t_k is held over
[t_k, t_k + dt] while the continuous model is integrated by classical RK4 with ``substeps``
substeps, the disturbance evaluated at the substep times. All functions broadcast over leading
run axes, so the python-control block (one run) and batch simulations (many runs) share them.
"""

from __future__ import annotations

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
    heading, with ``W = (1 + Δ)·w``. All ``4·substeps`` cosines and sines are then two vectorised
    calls, and the position increments are the RK4-weighted sums ``h/6·(c1 + 2c2 + 2c3 + c4)``
    (the disturbance enters with the weights ``h/6·(1, 4, 1)`` of its stage values). This is the
    same arithmetic as stage-by-stage RK4 up to rounding (a test checks it against the textbook
    form), for a fraction of the NumPy calls: it is the innermost loop of every simulation.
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
    # Per substep: the stage values at its start, middle and end.
    d0, dm, d1 = d[0:-1:2], d[1::2], d[2::2]
    d_sum = d0 + 4.0 * dm + d1  # (substeps, ..., 3); times h/6 is the substep's d contribution
    # Heading at the start of each substep, then the four stage headings of each substep.
    rate_m = w_real + dm[..., 2]
    increment = h * w_real + (h / 6.0) * d_sum[..., 2]  # (substeps, ...)
    theta = q[..., 2]
    start = np.empty(np.broadcast_shapes(increment.shape, theta.shape))
    start[0] = theta
    if substeps > 1:
        np.cumsum(increment[:-1], axis=0, out=start[1:])
        start[1:] += theta
    stages = np.empty((substeps, 4) + start.shape[1:])
    stages[:, 0] = start
    stages[:, 1] = start + (0.5 * h) * (w_real + d0[..., 2])
    stages[:, 2] = start + (0.5 * h) * rate_m
    stages[:, 3] = start + h * rate_m
    stages = stages.reshape((4 * substeps,) + start.shape[1:])
    weights = np.tile(np.array([1.0, 2.0, 2.0, 1.0]) * (h / 6.0), substeps)
    cos_sum = np.tensordot(weights, np.cos(stages), axes=1)
    sin_sum = np.tensordot(weights, np.sin(stages), axes=1)
    d_total = (h / 6.0) * d_sum.sum(axis=0)  # (..., 3)
    out = layout.empty(run_shape, 3)
    out[..., 0] = q[..., 0] + v_real * cos_sum + d_total[..., 0]
    out[..., 1] = q[..., 1] + v_real * sin_sum + d_total[..., 1]
    out[..., 2] = theta + increment.sum(axis=0)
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
