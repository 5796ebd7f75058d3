"""Reference generator: eqs. (6)-(7) from exact derivatives, continuous heading."""

import numpy as np
import pytest

from wmrctl.core.trajectory import Circle, Lemniscate, Line, Waypoints


def references():
    return [
        Lemniscate((0.5, 0.5), (1.5, 1.0), 30.0, horizon=60.0),
        Circle((0.0, 0.0), 1.2, 15.0, phase=0.3, horizon=60.0),
        Circle((1.0, -1.0), 0.8, 10.0, clockwise=True, horizon=60.0),
        Line((0.0, 1.0), 2.5, 0.4, horizon=60.0),
        Waypoints([(0, 0), (2, 0.5), (2.5, 2), (0.5, 2.5)], 0.3, horizon=60.0),
    ]


@pytest.mark.parametrize("ref", references(), ids=lambda r: r.kind)
def test_derivatives_match_finite_differences(ref):
    """ẋ, ẏ, ẍ, ÿ are the time derivatives of the path (central differences, h = 1e-5 s)."""
    t = np.linspace(0.2, 25.0, 97)
    h = 1e-5
    x, y, xd, yd, xdd, ydd = ref.derivatives(t)
    xp, yp, xdp, ydp, _, _ = ref.derivatives(t + h)
    xm, ym, xdm, ydm, _, _ = ref.derivatives(t - h)
    np.testing.assert_allclose((xp - xm) / (2 * h), xd, atol=1e-7)
    np.testing.assert_allclose((yp - ym) / (2 * h), yd, atol=1e-7)
    np.testing.assert_allclose((xdp - xdm) / (2 * h), xdd, atol=1e-6)
    np.testing.assert_allclose((ydp - ydm) / (2 * h), ydd, atol=1e-6)


@pytest.mark.parametrize("ref", references(), ids=lambda r: r.kind)
def test_velocities_are_eq6_and_corrected_eq7(ref):
    """v_r = |ṗ| (eq. 6) and w_r = dθ_r/dt (eq. 7 corrected), checked on the heading itself."""
    t = np.linspace(0.2, 25.0, 97)
    h = 1e-5
    s = ref(t)
    _, _, xd, yd, _, _ = ref.derivatives(t)
    np.testing.assert_allclose(s.v, np.hypot(xd, yd), atol=1e-12)
    dtheta = (ref(t + h).theta - ref(t - h).theta) / (2 * h)
    np.testing.assert_allclose(s.w, dtheta, atol=1e-5)


@pytest.mark.parametrize("ref", references(), ids=lambda r: r.kind)
def test_heading_is_continuous_and_points_along_the_path(ref):
    """θ_r is unwrapped (no 2π jumps between samples) and cos/sin θ_r is the unit velocity."""
    t = np.arange(0.0, 60.0, 0.01)
    s = ref(t)
    assert np.max(np.abs(np.diff(s.theta))) < 0.1
    _, _, xd, yd, _, _ = ref.derivatives(t)
    moving = np.hypot(xd, yd) > 1e-6
    np.testing.assert_allclose(np.cos(s.theta[moving]) * s.v[moving], xd[moving], atol=1e-9)
    np.testing.assert_allclose(np.sin(s.theta[moving]) * s.v[moving], yd[moving], atol=1e-9)


def test_lemniscate_has_the_papers_nonconstant_velocities():
    """The Gerono lemniscate gives non-constant v_r and w_r of both signs (the paper's Fig. 4)."""
    s = Lemniscate((0, 0), (1.5, 1.0), 30.0, horizon=30.0)(np.linspace(0, 30, 3001))
    assert s.v.min() > 0.05 and np.ptp(s.v) > 0.1
    assert s.w.min() < -0.2 and s.w.max() > 0.2
    # One lap of a figure eight turns the heading by zero in total.
    assert abs(s.theta[-1] - s.theta[0]) < 1e-6


def test_waypoints_pass_through_points_and_stop_at_the_end():
    """The spline interpolates the waypoints and, after the last one, stands still: v = w = 0."""
    pts = [(0, 0), (1, 0), (1, 1), (0, 1)]
    ref = Waypoints(pts, 0.25, horizon=30.0)
    s = ref(ref.knots)
    np.testing.assert_allclose(np.c_[s.x, s.y], pts, atol=1e-12)
    after = ref(np.linspace(ref.end_time + 0.1, 30.0, 50))
    assert np.all(after.v == 0.0) and np.all(after.w == 0.0)
    assert np.all(np.isfinite(after.theta))
    np.testing.assert_allclose(after.theta, after.theta[0])
