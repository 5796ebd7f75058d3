"""Posture tracking error of eq. (4), in the robot frame.

``e_x`` [m] is the reference's lead along the robot's heading, ``e_y`` [m] its offset to the
robot's left, and ``e_theta`` [rad] the heading error wrapped to (−π, π], so that a robot that
has turned a full extra lap is not 2π "in error".
"""

from __future__ import annotations

import numpy as np

from . import layout

SIGNALS = ("e_x", "e_y", "e_theta")


def wrap_angle(angle):
    """Wrap an angle [rad] to the half-open interval (−π, π]."""
    wrapped = np.remainder(angle + np.pi, 2.0 * np.pi) - np.pi
    # remainder maps +π to −π; the paper's interval is (−π, π].
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def posture_error(q_ref, q):
    """Posture error ``[e_x, e_y, e_theta]`` of eq. (4).

    Parameters
    ----------
    q_ref, q : array_like, shape (..., 3)
        Reference and robot poses ``[x [m], y [m], theta [rad]]``; leading axes broadcast.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    q_ref = np.asarray(q_ref, dtype=float)
    q = np.asarray(q, dtype=float)
    dx = q_ref[..., 0] - q[..., 0]
    dy = q_ref[..., 1] - q[..., 1]
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    # Filling a preallocated array costs a fraction of np.stack(np.broadcast_arrays(...)), and
    # its channel-major layout keeps each channel contiguous in a batch (wmrctl.core.layout).
    e = layout.empty(np.broadcast_shapes(q_ref.shape, q.shape)[:-1], 3)
    e[..., 0] = c * dx + s * dy
    e[..., 1] = c * dy - s * dx
    e[..., 2] = wrap_angle(q_ref[..., 2] - q[..., 2])
    return e


def error_dynamics(e, u, v_ref, w_ref):
    """Nominal error dynamics of eq. (5): d/dt of eq. (4) for Δ = 0, d = 0.

    Parameters
    ----------
    e : array_like, shape (..., 3)
        Posture error ``[e_x, e_y, e_theta]``.
    u : array_like, shape (..., 2)
        Robot command ``[v [m/s], w [rad/s]]``.
    v_ref, w_ref : array_like
        Reference velocities [m/s], [rad/s].
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    v, w = u[..., 0], u[..., 1]
    ex, ey, eth = e[..., 0], e[..., 1], e[..., 2]
    return np.stack(
        np.broadcast_arrays(
            -v + w * ey + v_ref * np.cos(eth), -w * ex + v_ref * np.sin(eth), -w + w_ref
        ),
        axis=-1,
    )
