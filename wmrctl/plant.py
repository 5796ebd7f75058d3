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
    if v.shape == q.shape[:-1]:
        qdot = np.empty(q.shape)
    else:
        qdot = np.empty(np.broadcast_shapes(q.shape, v.shape + (3,)))
    qdot[..., 0] = v * np.cos(theta)
    qdot[..., 1] = v * np.sin(theta)
    qdot[..., 2] = gain * u[..., 1]
    qdot += d
    return qdot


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
    disturbance : callable or None
        ``d(t) -> array (..., 3)``, evaluated at the RK4 substep times; None for no disturbance.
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
    # The disturbance at every RK4 stage time of the sample, t + j·h/2, in one vectorised call.
    if disturbance is None:
        d = np.zeros((2 * substeps + 1, 3))
    else:
        d = disturbance(t + (h / 2) * np.arange(2 * substeps + 1))
    for i in range(substeps):
        d0, dm, d1 = d[2 * i], d[2 * i + 1], d[2 * i + 2]
        k1 = unicycle_rhs(q, u, uncertainty, d0)
        k2 = unicycle_rhs(q + (h / 2) * k1, u, uncertainty, dm)
        k3 = unicycle_rhs(q + (h / 2) * k2, u, uncertainty, dm)
        k4 = unicycle_rhs(q + h * k3, u, uncertainty, d1)
        q = q + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return q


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
