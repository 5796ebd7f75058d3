"""Reference trajectories with analytic derivatives (the paper's eqs. 6 and 7).

Every reference gives, at any time ``t`` (a scalar or an array), the reference pose
``x_ref`` [m], ``y_ref`` [m], ``theta_ref`` [rad] and the reference velocities ``v_ref`` [m/s]
(eq. 6) and ``w_ref`` [rad/s] (eq. 7, corrected to (ẋÿ − ẏẍ)/(ẋ² + ẏ²)), all computed from the
exact first and second derivatives of the path.

``theta_ref`` is the heading ``atan2(ẏ, ẋ)`` *unwrapped*, i.e. continuous in time, even after
many laps. A pure function of time cannot unwrap by remembering the previous sample, so each
reference keeps a coarse table of the unwrapped heading over the simulated horizon and picks the
2π branch of ``atan2`` that lies nearest to it (the table only has to be within π of the truth).

Where the reference stands still (v_ref = 0, e.g. after the last waypoint) eq. (7) is 0/0: there
``w_ref`` is defined as 0 and ``theta_ref`` holds the heading the path had when it stopped (or the
one it will start with).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Below this squared speed [m²/s²] the heading is undefined and eq. (7) is 0/0.
_STILL_SPEED_SQ = 1e-12
# Heading table resolution: samples per second, and at least this many samples in all.
_TABLE_RATE_HZ = 50.0
_TABLE_MIN_SAMPLES = 2001

SIGNALS = ("x_ref", "y_ref", "theta_ref", "v_ref", "w_ref")


@dataclass(frozen=True)
class ReferenceSample:
    """Reference pose and velocities at one or many times (arrays broadcast like ``t``)."""

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    w: np.ndarray

    def stacked(self) -> np.ndarray:
        """Return ``[x, y, theta, v, w]`` stacked along the last axis."""
        return np.stack(np.broadcast_arrays(self.x, self.y, self.theta, self.v, self.w), axis=-1)


class Reference:
    """Base class: a planar path ``t -> (x, y)`` with exact first and second derivatives.

    Subclasses implement :meth:`derivatives`. The heading table is built over ``[0, horizon]``;
    beyond the horizon the heading stays continuous as long as it turns by less than π past the
    table's end.
    """

    kind = "reference"

    def __init__(self, horizon: float):
        self.horizon = float(max(horizon, 1e-9))
        n = max(_TABLE_MIN_SAMPLES, int(np.ceil(self.horizon * _TABLE_RATE_HZ)) + 1)
        self._table_t = np.linspace(0.0, self.horizon, n)
        _, _, xd, yd, _, _ = self.derivatives(self._table_t)
        self._table_theta = _unwrapped_heading(xd, yd)

    def derivatives(self, t):
        """Return ``(x, y, ẋ, ẏ, ẍ, ÿ)`` at time(s) ``t`` [s]."""
        raise NotImplementedError

    def __call__(self, t) -> ReferenceSample:
        """Evaluate the reference at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        x, y, xd, yd, xdd, ydd = self.derivatives(t)
        speed_sq = xd * xd + yd * yd
        moving = speed_sq > _STILL_SPEED_SQ
        v = np.sqrt(speed_sq)
        # Eq. (7), corrected; 0 where the reference stands still (0/0).
        w = np.where(moving, (xd * ydd - yd * xdd) / np.where(moving, speed_sq, 1.0), 0.0)
        guide = np.interp(t, self._table_t, self._table_theta)
        wrapped = np.arctan2(yd, xd)
        branch = wrapped + 2.0 * np.pi * np.round((guide - wrapped) / (2.0 * np.pi))
        theta = np.where(moving, branch, guide)
        return ReferenceSample(x, y, theta, v, w)


def _unwrapped_heading(xd: np.ndarray, yd: np.ndarray) -> np.ndarray:
    """Unwrapped heading along a sampled velocity; still samples take the nearest moving heading."""
    moving = xd * xd + yd * yd > _STILL_SPEED_SQ
    if not moving.any():
        return np.zeros_like(xd)
    idx = np.arange(xd.size)
    # Nearest moving sample for the still ones: forward fill, then backward fill at the start.
    last = np.maximum.accumulate(np.where(moving, idx, -1))
    first_moving = idx[moving][0]
    source = np.where(last >= 0, last, first_moving)
    heading = np.arctan2(yd[source], xd[source])
    return np.unwrap(heading)


class Lemniscate(Reference):
    """Gerono lemniscate ``x = cx + ax·sin(2πt/T)``, ``y = cy + ay·sin(4πt/T)``.

    Parameters
    ----------
    center : (float, float)
        ``(cx, cy)`` [m].
    amplitude : (float, float)
        ``(ax, ay)`` [m].
    period : float
        ``T`` [s], the time of one figure-eight lap.
    horizon : float
        Time span [s] of the heading table (the simulated duration).
    """

    kind = "lemniscate"

    def __init__(self, center, amplitude, period, horizon):
        self.cx, self.cy = map(float, center)
        self.ax, self.ay = map(float, amplitude)
        self.omega = 2.0 * np.pi / float(period)
        super().__init__(horizon)

    def derivatives(self, t):
        """Return ``(x, y, ẋ, ẏ, ẍ, ÿ)`` at time(s) ``t`` [s]."""
        om = self.omega
        s1, c1 = np.sin(om * t), np.cos(om * t)
        s2, c2 = np.sin(2 * om * t), np.cos(2 * om * t)
        return (
            self.cx + self.ax * s1,
            self.cy + self.ay * s2,
            self.ax * om * c1,
            2 * self.ay * om * c2,
            -self.ax * om * om * s1,
            -4 * self.ay * om * om * s2,
        )


class Circle(Reference):
    """Circle of radius ``R`` about ``center``, one lap per ``period``, from polar angle ``phase``.

    The heading is exact and continuous (``phase ± π/2 + ωt``), however many laps are run.
    """

    kind = "circle"

    def __init__(self, center, radius, period, phase=0.0, clockwise=False, horizon=1.0):
        self.cx, self.cy = map(float, center)
        self.radius = float(radius)
        self.omega = (-1.0 if clockwise else 1.0) * 2.0 * np.pi / float(period)
        self.phase = float(phase)
        super().__init__(horizon)

    def derivatives(self, t):
        """Return ``(x, y, ẋ, ẏ, ẍ, ÿ)`` at time(s) ``t`` [s]."""
        a = self.phase + self.omega * t
        r, om = self.radius, self.omega
        s, c = np.sin(a), np.cos(a)
        return (
            self.cx + r * c,
            self.cy + r * s,
            -r * om * s,
            r * om * c,
            -r * om * om * c,
            -r * om * om * s,
        )

    def __call__(self, t) -> ReferenceSample:
        sample = super().__call__(t)
        # The polar angle is already an unwrapped heading: use it rather than a table branch.
        theta = (
            self.phase
            + self.omega * np.asarray(t, dtype=float)
            + np.copysign(np.pi / 2, self.omega)
        )
        return ReferenceSample(sample.x, sample.y, theta, sample.v, sample.w)


class Line(Reference):
    """Straight line from ``start`` along ``heading`` [rad] at constant ``speed`` [m/s]."""

    kind = "line"

    def __init__(self, start, heading, speed, horizon=1.0):
        self.x0, self.y0 = map(float, start)
        self.heading = float(heading)
        self.speed = float(speed)
        super().__init__(horizon)

    def derivatives(self, t):
        """Return ``(x, y, ẋ, ẏ, ẍ, ÿ)`` at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        vx = self.speed * np.cos(self.heading)
        vy = self.speed * np.sin(self.heading)
        zero = np.zeros_like(t)
        return (self.x0 + vx * t, self.y0 + vy * t, zero + vx, zero + vy, zero, zero)

    def __call__(self, t) -> ReferenceSample:
        sample = super().__call__(t)
        theta = np.full(np.shape(sample.x), self.heading)
        return ReferenceSample(sample.x, sample.y, theta, sample.v, sample.w)


class Waypoints(Reference):
    """A smooth path through user points: a clamped cubic spline in time.

    The knot times follow the chord lengths at the nominal ``speed`` [m/s]; the spline starts and
    ends at rest (clamped, zero velocity), and after the last knot the reference stays at the
    last point (v_ref = w_ref = 0): a reference that stops.
    """

    kind = "waypoints"

    def __init__(self, points, speed, horizon=1.0):
        # Imported here: scipy.interpolate takes ~1 s to import, and only this kind needs it.
        from scipy.interpolate import CubicSpline

        pts = np.asarray(points, dtype=float)
        chords = np.hypot(*np.diff(pts, axis=0).T)
        self.knots = np.concatenate([[0.0], np.cumsum(chords) / float(speed)])
        self.spline = CubicSpline(self.knots, pts, axis=0, bc_type="clamped")
        self._d1 = self.spline.derivative(1)
        self._d2 = self.spline.derivative(2)
        super().__init__(horizon)

    @property
    def end_time(self) -> float:
        """Time [s] at which the reference reaches the last point and stops."""
        return float(self.knots[-1])

    def derivatives(self, t):
        """Return ``(x, y, ẋ, ẏ, ẍ, ÿ)`` at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.knots[-1])
        inside = (t >= 0.0) & (t <= self.knots[-1])
        p = self.spline(tc)
        d1 = np.where(inside[..., None], self._d1(tc), 0.0)
        d2 = np.where(inside[..., None], self._d2(tc), 0.0)
        return p[..., 0], p[..., 1], d1[..., 0], d1[..., 1], d2[..., 0], d2[..., 1]


def make_reference(config, horizon: float) -> Reference:
    """Build the reference of a scenario's ``[reference]`` section.

    Parameters
    ----------
    config : scenario reference section
        One of the ``Lemniscate``, ``Circle``, ``Line``, ``Waypoints`` scenario dataclasses.
    horizon : float
        Simulated duration [s]; the heading table covers it.
    """
    kind = config.kind
    if kind == "lemniscate":
        return Lemniscate(config.center, config.amplitude, config.period, horizon)
    if kind == "circle":
        return Circle(
            config.center, config.radius, config.period, config.phase, config.clockwise, horizon
        )
    if kind == "line":
        return Line(config.start, config.heading, config.speed, horizon)
    if kind == "waypoints":
        return Waypoints(config.points, config.speed, horizon)
    raise ValueError(f"unknown reference kind {kind!r}")
