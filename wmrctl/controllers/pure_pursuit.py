"""Pure pursuit on the time-parameterised reference, registered as "pure_pursuit".

R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm", Carnegie Mellon
University, Robotics Institute, CMU-RI-TR-92-01, 1992; the form most mobile-robot users know
from PythonRobotics (A. Sakai et al., "PythonRobotics", arXiv:1808.10703, 2018) and Nav2's
Regulated Pure Pursuit (S. Macenski et al., "Regulated Pure Pursuit for Robot Path Tracking",
Autonomous Robots 47, 2023).

The look-ahead point
--------------------
The reference here is a function of time, so the look-ahead point is the reference *position
at t + T_la* (a look-ahead *time*, as Nav2's velocity-scaled look-ahead: its distance along the
path is about v_r·T_la). In the robot frame it lies at

    x_l = cos θ (x_r(t + T_la) − x) + sin θ (y_r(t + T_la) − y),
    y_l = cos θ (y_r(t + T_la) − y) − sin θ (x_r(t + T_la) − x),

at the distance L_d = sqrt(x_l² + y_l²) and the bearing α = atan2(y_l, x_l).

The law
-------
The arc through the robot, tangent to its heading, that passes through the look-ahead point
has the curvature κ = 2 sin α / L_d = 2 y_l / L_d² (Coulter's eq.), so

    v = v_r cos e_θ + k_v e_x,        w = v κ = 2 v sin α / L_d,

the speed from the reference's with a gain on the along-track error e_x (eq. 4), the turn rate
the one that keeps the robot on that arc at the speed it drives.

A stopped reference and a cusp (v_r → 0) bring the look-ahead point onto the reference
position itself, and a robot on it has L_d → 0, where 2 sin α / L_d is 0/0. The curvature is
therefore taken as κ = 2 y_l / max(L_d, L_min)²: the geometric law wherever the point is at
least L_min away, a curvature that fades out with L_d below it (and is 0, not NaN, at
L_d = 0), while v = k_v e_x brings the robot to rest at the point.

Properties (tested)
-------------------
* On a constant-curvature reference (a line, a circle), the arc through the robot and a
  look-ahead point *on* the reference is the reference itself: zero error is an equilibrium of
  the sampled loop, exactly (w = v_r/R = w_r), as long as L_d ≥ L_min. Pure pursuit cuts
  corners only where the curvature changes over the look-ahead (a lemniscate).
* Linearised about zero error on a line, (e_y, e_θ) is a second-order loop with
  ω_n = √2/T_la and ζ = 1/√2, stable for every look-ahead (:func:`linearization`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario.schema import Section, ge, gt, key
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

SIGNALS = ("alpha", "l_d", "kappa")


@dataclass(frozen=True)
class PurePursuitConfig(Section):
    """Pure pursuit: v = v_r cos e_th + kv e_x, w = v 2 sin(alpha) / L_d (look-ahead t + T_la)."""

    lookahead: float = key(
        1.0, "s", "look-ahead time T_la: the point pursued is the reference at t + T_la", gt(0)
    )
    kv: float = key(1.0, "1/s", "gain on the along-track error e_x", ge(0))
    min_distance: float = key(
        0.05,
        "m",
        "L_min: curvature 2 y_l / max(L_d, L_min)^2 near a stopped reference (no 0/0)",
        gt(0),
    )


class PurePursuitSetup:
    """The look-ahead points of the scenario's sample grid, for the scenario's T_la.

    The direct loop, the batch engine and the python-control blocks step on the sample grid
    ``k·dt``; for them the look-ahead point is read from a table evaluated once. A look-ahead
    time other than the table's (a batch of gains, ``params=``) or a time off the grid (the
    step API) evaluates the reference directly: the table is a cache, not an approximation.
    """

    def __init__(self, config, context):
        self.reference = context.reference
        self.dt = float(context.dt)
        self.lookahead = float(config.lookahead)
        n = round(context.duration / self.dt)
        self.times = np.arange(n + 1) * self.dt
        ahead = context.reference(self.times + self.lookahead)
        self.x = np.asarray(ahead.x, dtype=float)
        self.y = np.asarray(ahead.y, dtype=float)

    def point(self, t, lookahead):
        """Reference position ``(x, y)`` [m] at ``t + lookahead`` (arrays for array look-aheads)."""
        if np.ndim(lookahead) == 0 and float(lookahead) == self.lookahead:
            k = int(round(t / self.dt))
            if 0 <= k < self.times.size and self.times[k] == t:
                return self.x[k], self.y[k]
        ahead = self.reference(t + np.asarray(lookahead, dtype=float))
        return ahead.x, ahead.y


def setup(config, context):
    """The look-ahead table of the run (:class:`PurePursuitSetup`)."""
    return PurePursuitSetup(config, context)


def pure_pursuit(q, point, e, v_ref, kv, min_distance):
    """The pure pursuit command towards a look-ahead point.

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Robot pose ``(x, y, theta)``.
    point : tuple of array_like
        Look-ahead point ``(x_a, y_a)`` [m] in the world frame.
    e : array_like, shape (..., 3)
        Posture error of eq. (4) (for ``e_x`` and ``e_theta``).
    v_ref : float or array_like
        Reference speed [m/s].
    kv : float or array_like
        Along-track gain [1/s].
    min_distance : float or array_like
        L_min [m] (module docstring).

    Returns
    -------
    v, w : numpy.ndarray
        Command [m/s], [rad/s].
    alpha, l_d, kappa : numpy.ndarray
        Bearing [rad] and distance [m] of the look-ahead point in the robot frame, and the
        curvature [1/m] of the pursued arc.
    """
    dx = point[0] - q[..., 0]
    dy = point[1] - q[..., 1]
    c, s = np.cos(q[..., 2]), np.sin(q[..., 2])
    x_l = c * dx + s * dy
    y_l = c * dy - s * dx
    l_sq = x_l * x_l + y_l * y_l
    kappa = 2.0 * y_l / np.maximum(l_sq, min_distance * min_distance)
    v = v_ref * np.cos(e[..., 2]) + kv * e[..., 0]
    return v, v * kappa, np.arctan2(y_l, x_l), np.sqrt(l_sq), kappa


def law(step):
    """Pure pursuit towards the reference at ``t + T_la`` (:func:`pure_pursuit`); stateless.

    It reads the pose: the look-ahead point is in the world frame (both shift alike, so the
    law is still invariant under a shift of the world frame, as the first-use check tests).
    """
    g = step.gains
    point = step.setup.point(step.t, g["lookahead"])
    v, w, alpha, l_d, kappa = pure_pursuit(
        step.pose, point, step.error, step.reference.v, g["kv"], g["min_distance"]
    )
    return Command(v, w, {"alpha": alpha, "l_d": l_d, "kappa": kappa})


def arc_point(v_ref, w_ref, lookahead):
    """Look-ahead point in the reference's frame on an arc of constant ``v_r``, ``w_r``.

    ``(a, b) = (R sin φ, R (1 − cos φ))`` with ``R = v_r/w_r`` and ``φ = w_r T_la``, written with
    sin(x)/x so that it holds on a line (``w_r = 0``: ``(v_r T_la, 0)``).
    """
    v_ref, w_ref = np.asarray(v_ref, dtype=float), np.asarray(w_ref, dtype=float)
    phi = w_ref * lookahead
    dist = v_ref * lookahead
    # np.sinc(x) = sin(πx)/(πx); (1 − cos φ)/φ = sin(φ/2)·sinc(φ/2).
    return dist * np.sinc(phi / np.pi), dist * np.sin(0.5 * phi) * np.sinc(phi / (2.0 * np.pi))


def linearization(g, s, v_ref, w_ref):
    """The law linearised about zero error on an arc of constant ``v_r``, ``w_r``; no state.

    The look-ahead point depends on the reference T_la ahead, which ``(v_r, w_r)`` alone does
    not give: here the reference over the look-ahead is taken as the arc of the current
    ``(v_r, w_r)`` (:func:`arc_point`, point ``(a, b)`` in the reference frame), which is exact
    on a line and a circle and the osculating-arc approximation elsewhere. With
    ``L² = a² + b²`` (≥ L_min², the geometric branch):
    ``δv = k_v δe_x``, ``δw = (2 k_v b/L² − 4 v_r a b/L⁴) δe_x + 2 v_r (a² − b²)/L⁴ δe_y
    + 2 v_r a/L² δe_θ``; below L_min the denominators are L_min² and L_min⁴ → the same with
    L² replaced by L_min² and no derivative of the denominator.
    """
    v_ref = np.asarray(v_ref, dtype=float)
    w_ref = np.asarray(w_ref, dtype=float)
    shape = np.broadcast_shapes(v_ref.shape, w_ref.shape)
    a, b = arc_point(v_ref, w_ref, g["lookahead"])
    l_sq = a * a + b * b
    m_sq = g["min_distance"] ** 2
    geometric = l_sq >= m_sq
    den = np.where(geometric, l_sq, m_sq)
    # d(1/L²) only on the geometric branch; below L_min the denominator is constant.
    slope = np.where(geometric, 2.0 / den, 0.0)
    D = np.zeros(shape + (2, 3))
    D[..., 0, 0] = g["kv"]
    D[..., 1, 0] = 2.0 * g["kv"] * b / den - 2.0 * v_ref * b * slope * a / den
    D[..., 1, 1] = 2.0 * v_ref / den - 2.0 * v_ref * b * slope * b / den
    D[..., 1, 2] = 2.0 * v_ref * a / den
    return Linearization.static(D)


CONTROLLER = Controller(
    name="pure_pursuit",
    config=PurePursuitConfig,
    law=law,
    setup=setup,
    signals=SIGNALS,
    prefix="pp",
    version="1",
    presentation=Presentation(
        label="pure pursuit",
        style={"color": "tab:orange", "linestyle": ":", "linewidth": 1.8},
        citation=(
            "Coulter, Implementation of the Pure Pursuit Path Tracking Algorithm, "
            "CMU-RI-TR-92-01, 1992 (look-ahead point: the reference at t + T_la, as Nav2's "
            "Regulated Pure Pursuit)"
        ),
    ),
    tunables=(
        Tunable("lookahead", "lookahead", 0.05, 10.0, True,
                "T_la: the look-ahead time; the (e_y, e_theta) loop's natural frequency is "
                "sqrt(2)/T_la on a line, so it spans decades (log scale): from 0.05 s (5 samples "
                "of the default dt; shorter, the sampling rather than the geometry sets the "
                "loop) to 10 s (a third of the paper's lemniscate lap)"),
        Tunable("kv", "kv", 0.05, 20.0, True,
                "k_v: along-track gain (the e_x loop's bandwidth, 1/s), as backstepping's k_x"),
    ),
    # The closed form is exact on lines and circles only (it takes the reference over the
    # look-ahead as the arc of the current v_r, w_r); on a general reference the studies and the
    # stability check linearise the python-control block numerically instead.
    analysis=AnalysisHooks(linearization=None),
)  # fmt: skip
