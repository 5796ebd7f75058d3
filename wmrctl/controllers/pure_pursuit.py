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

A look-ahead distance (``lookahead_mode = "distance"``)
-------------------------------------------------------
Coulter's pure pursuit pursues the path point at a fixed *distance* L from the robot. Tuned on
time, the look-ahead can shrink below L_min (a tuned T_la of 0.1 s at v_r ≈ 0.05–0.35 m/s puts
the point 5–34 mm away, inside L_min = 0.05 m all the time): the curvature is then
2 y_l / L_min², a fixed high-gain proportional law set by the untuned L_min, not pure
pursuit. With ``lookahead_mode = "distance"`` the point is the first reference position ahead
of the reference's current one, in time, at the distance ``lookahead_distance`` = L from the
robot: the reference is sampled every dt from t to t + ``lookahead_horizon``, the first sample
at least L away found, and the point interpolated on the segment before it (cubic Hermite, from
the samples' positions and velocities) to lie exactly L away (:func:`distance_point`). So
``l_d = L`` while the robot is within L of its reference, and ``l_d`` > L (the reference
itself, pursued) when it is farther; L ≥ L_min keeps the clamp off in both. Only where the
reference comes no farther than L within the horizon (it stops closer than L ahead) is the
point the reference at the horizon's end, possibly closer than L_min (the clamp then fades the
curvature, as in the time mode). The key's lower bound
0.1 m (twice the default L_min, and 20 samples of the paper's reference at 0.5 m/s and dt =
0.01 s) is also the tunable's lower bound, so a tuner cannot drive the look-ahead below the
minimum; its upper bound 2 m is the size of the paper's lemniscate. The default mode stays
``"time"`` (v1's numbers); the v2 bench should use ``"distance"`` and tune
``lookahead_distance`` and ``kv`` (``lookahead_distance`` is a tunable searched only when
named, ``Tunable.by_default``).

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
  ω_n = √2/T_la and ζ = 1/√2, stable for every look-ahead (:func:`linearization`); in the
  distance mode T_la = L / v_r (the same loop, ω_n = √2 v_r / L).
* In the distance mode on a line or a circle from zero error, l_d = L exactly at every sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario.schema import Section, ge, gt, key
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

SIGNALS = ("alpha", "l_d", "kappa")
#: ``lookahead_mode``: the look-ahead point at a time ahead (v1) or at a distance.
LOOKAHEAD_MODES = ("time", "distance")
#: Lower bound [m] of ``lookahead_distance`` (key and tunable): twice the default L_min.
MIN_LOOKAHEAD_DISTANCE = 0.1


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
    lookahead_mode: str = key(
        "time",
        "",
        "look-ahead point: the reference at t + lookahead (time), or lookahead_distance from "
        "the robot along the reference (distance)",
        choices=LOOKAHEAD_MODES,
    )
    lookahead_distance: float = key(
        0.3,
        "m",
        "L: the look-ahead distance of lookahead_mode = distance (>= 0.1 m = 2 x the default "
        "L_min, and >= min_distance, so the L_min clamp stays off)",
        ge(MIN_LOOKAHEAD_DISTANCE),
    )
    lookahead_horizon: float = key(
        10.0,
        "s",
        "distance mode: how far ahead in time the reference is searched for the point",
        gt(0),
        per_run=False,
    )

    def _validate(self):
        # The distance mode's point is L away: below L_min the clamp would set the curvature.
        if self.lookahead_mode == "distance" and self.lookahead_distance < self.min_distance:
            raise self._error(
                "lookahead_distance",
                f"must be >= min_distance ({self.min_distance:g} m) with lookahead_mode = "
                f"distance, got {self.lookahead_distance:g}",
            )


class PurePursuitSetup:
    """The look-ahead points of the scenario's sample grid, for the scenario's T_la.

    The direct loop, the batch engine and the python-control blocks step on the sample grid
    ``k·dt``; for them the look-ahead point is read from a table evaluated once. A look-ahead
    time other than the table's (a batch of gains, ``params=``) or a time off the grid (the
    step API) evaluates the reference directly: the table is a cache, not an approximation.
    In the distance mode the table holds the reference's positions and velocities on the grid
    up to ``lookahead_horizon`` past the end, the polyline :func:`distance_point` searches.
    """

    def __init__(self, config, context):
        self.reference = context.reference
        self.dt = float(context.dt)
        self.mode = config.lookahead_mode
        self.lookahead = float(config.lookahead)
        n = round(context.duration / self.dt)
        self.times = np.arange(n + 1) * self.dt
        ahead = context.reference(self.times + self.lookahead)
        self.x = np.asarray(ahead.x, dtype=float)
        self.y = np.asarray(ahead.y, dtype=float)
        if self.mode == "distance":
            # Samples of the search window: the horizon, whole samples, at least one.
            self.window = max(1, int(np.ceil(config.lookahead_horizon / self.dt - 1e-9)))
            grid = np.arange(n + 1 + self.window) * self.dt
            self.path = _path(context.reference(grid))

    def point(self, t, lookahead):
        """Reference position ``(x, y)`` [m] at ``t + lookahead`` (arrays for array look-aheads)."""
        if np.ndim(lookahead) == 0 and float(lookahead) == self.lookahead:
            k = int(round(t / self.dt))
            if 0 <= k < self.times.size and self.times[k] == t:
                return self.x[k], self.y[k]
        ahead = self.reference(t + np.asarray(lookahead, dtype=float))
        return ahead.x, ahead.y

    def point_at_distance(self, t, q, distance):
        """The look-ahead point ``(x, y)`` [m] of the distance mode for pose(s) ``q``
        (:func:`distance_point` on the reference from ``t`` to ``t`` + the horizon)."""
        k = int(round(t / self.dt))
        if 0 <= k < self.times.size and self.times[k] == t:
            window = self.path[:, k : k + self.window + 1]
        else:
            window = _path(self.reference(t + self.dt * np.arange(self.window + 1)))
        return distance_point(q, window, distance, self.dt)


def _path(sample):
    """Rows x, y [m], dx/dt, dy/dt [m/s] of a reference sample (arrays of times)."""
    v = np.asarray(sample.v, dtype=float)
    theta = np.asarray(sample.theta, dtype=float)
    return np.stack([np.asarray(sample.x, dtype=float), np.asarray(sample.y, dtype=float),
                     v * np.cos(theta), v * np.sin(theta)])  # fmt: skip


#: Newton steps on the Hermite segment in :func:`distance_point`: from the chord's root, each
#: squares the error (the chord is off by (v dt)² κ / 8 ≈ 1e-6 m at most); three reach rounding.
_NEWTON_STEPS = 3


def distance_point(q, path, distance, dt):
    """The first point of the reference ahead (in time) at ``distance`` from the robot.

    The first sample at least L away is found; on the segment before it the reference is the
    cubic Hermite interpolant of the samples' positions and velocities (exact to O(dt⁴): a
    chord would cut a circle by (v dt)²/(8R), enough to move zero error off its equilibrium)
    and the point is where it is exactly L away (the chord's root, then Newton steps).

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Robot pose(s).
    path : numpy.ndarray, shape (4, n)
        Reference x, y [m] and dx/dt, dy/dt [m/s] at t, t + dt, ... (:func:`_path`).
    distance : float or array_like, shape (...)
        L [m].
    dt : float
        The samples' spacing [s].

    Returns
    -------
    x, y : numpy.ndarray, shape (...)
        The point [m]: the reference at t if it is already L or farther away; the last
        sample if none is L away.
    """
    q = np.asarray(q, dtype=float)
    px, py, pvx, pvy = path
    L = np.asarray(distance, dtype=float)
    dx = px - q[..., 0:1]
    dy = py - q[..., 1:2]
    beyond = dx * dx + dy * dy >= (L * L)[..., None]
    found = beyond.any(axis=-1)
    j = np.where(found, beyond.argmax(axis=-1), px.size - 1)
    i = np.maximum(j - 1, 0)
    cross = found & (j > 0)
    x0, y0 = px[i] - q[..., 0], py[i] - q[..., 1]
    sx, sy = px[j] - px[i], py[j] - py[i]
    # The chord: |p_i + s (p_j − p_i) − q| = L, a s² + 2 b s + c = 0 with c < 0 ≤ its value at 1.
    a = sx * sx + sy * sy
    b = x0 * sx + y0 * sy
    c = x0 * x0 + y0 * y0 - L * L
    ok = cross & (a > 0)
    s = np.where(ok, (-b + np.sqrt(np.maximum(b * b - a * c, 0.0))) / np.where(ok, a, 1.0), 1.0)
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    mx0, my0, mx1, my1 = dt * pvx[i], dt * pvy[i], dt * pvx[j], dt * pvy[j]
    for _ in range(_NEWTON_STEPS):
        hx, hy, gx, gy = _hermite(s, x0, y0, mx0, my0, x0 + sx, y0 + sy, mx1, my1)
        slope = 2.0 * (hx * gx + hy * gy)
        step = np.where(ok & (np.abs(slope) > 0), (hx * hx + hy * hy - L * L), 0.0)
        s = np.minimum(np.maximum(s - step / np.where(slope != 0, slope, 1.0), 0.0), 1.0)
    hx, hy, _, _ = _hermite(s, x0, y0, mx0, my0, x0 + sx, y0 + sy, mx1, my1)
    # j = 0 (already L away) and not found (the last sample): the sample itself.
    x = np.where(cross, q[..., 0] + hx, px[j])
    y = np.where(cross, q[..., 1] + hy, py[j])
    return x, y


def _hermite(s, x0, y0, mx0, my0, x1, y1, mx1, my1):
    """Cubic Hermite interpolant on s ∈ [0, 1] and its derivative d/ds (positions relative to
    the robot, tangents m = dt·velocity)."""
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    hx = h00 * x0 + h10 * mx0 + h01 * x1 + h11 * mx1
    hy = h00 * y0 + h10 * my0 + h01 * y1 + h11 * my1
    gx = d00 * x0 + d10 * mx0 + d01 * x1 + d11 * mx1
    gy = d00 * y0 + d10 * my0 + d01 * y1 + d11 * my1
    return hx, hy, gx, gy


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
    """Pure pursuit towards the reference at ``t + T_la``, or ``lookahead_distance`` from the
    robot along it (``lookahead_mode``, module docstring; :func:`pure_pursuit`); stateless.

    It reads the pose: the look-ahead point is in the world frame (both shift alike, so the
    law is still invariant under a shift of the world frame, as the first-use check tests).
    """
    g = step.gains
    if step.setup.mode == "distance":
        point = step.setup.point_at_distance(step.t, step.pose, g["lookahead_distance"])
    else:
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
        Tunable("lookahead_distance", "lookahead_distance", MIN_LOOKAHEAD_DISTANCE, 2.0, True,
                "L [m], the look-ahead distance of lookahead_mode = distance (the v2 bench's "
                "mode; searched only when named, with kv, in place of lookahead): from 0.1 m "
                "(twice the default L_min, so the point never falls inside the clamp) to 2 m "
                "(the size of the paper's lemniscate); log scale", by_default=False),
    ),
    # The closed form is exact on lines and circles only (it takes the reference over the
    # look-ahead as the arc of the current v_r, w_r); on a general reference the studies and the
    # stability check linearise the python-control block numerically instead.
    analysis=AnalysisHooks(linearization=None),
)  # fmt: skip
