"""A plain hand-written loop of one run of Fig. 3: the speed floor for the benchmarks.

What someone would write by hand for one run, without blocks or batching: Python floats and
``math`` for the per-sample work, NumPy only for the reference on the whole grid. It is a *check
copy* of the physics of :mod:`wmrctl.core.plant`, :mod:`wmrctl.core.posture`,
:mod:`wmrctl.controllers` and :mod:`wmrctl.core.fuzzy` (textbook RK4, eq. (4), eq. (9) in
"measured" mode, eqs. (10)-(12), backstepping) for the sinusoid or no disturbance and no
saturation, and exists only to be timed:
``bench_batch.py`` checks that it reproduces the engine's trajectory to 1e-9 before timing it.
The package never uses it (the package has one copy of the physics).
"""

from __future__ import annotations

import math

import numpy as np

from wmrctl.core.fuzzy import CENTRES, TABLE_I, TABLE_II, TERMS
from wmrctl.core.trajectory import make_reference

_INDEX = {name: k for k, name in enumerate(TERMS)}


def _wrap(a):
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


def _flc(table, sigma):
    centres = [float(c) for c in CENTRES]
    u = [[centres[_INDEX[t]] for t in row] for row in table]
    q = -0.5 / (sigma * sigma)

    def evaluate(x1, x2):
        x1 = -1.0 if x1 < -1.0 else (1.0 if x1 > 1.0 else x1)
        x2 = -1.0 if x2 < -1.0 else (1.0 if x2 > 1.0 else x2)
        m1 = [math.exp(q * (x1 - c) * (x1 - c)) for c in centres]
        m2 = [math.exp(q * (x2 - c) * (x2 - c)) for c in centres]
        num = 0.0
        for a, row in zip(m1, u, strict=True):
            num += a * sum(r * b for r, b in zip(row, m2, strict=True))
        return num / (sum(m1) * sum(m2))

    return evaluate


def run(scenario, controller):
    """Simulate one run; return ``(x, y, theta, v, w)`` arrays over the sample grid."""
    sim, fz, bs = scenario.simulation, scenario.fuzzy, scenario.backstepping
    if scenario.disturbance.kind not in ("sinusoid", "none") or fz.velocity_error != "measured":
        raise ValueError(
            "the hand-written loop covers the sinusoid/none disturbance, measured mode"
        )
    if scenario.robot.v_max is not None or scenario.robot.w_max is not None:
        raise ValueError("the hand-written loop has no saturation")
    dt, n_sub = sim.dt, sim.substeps
    h = dt / n_sub
    times = scenario.times
    ref = make_reference(scenario.reference, sim.duration)(times)
    xr, yr, thr, vr, wr = (a.tolist() for a in (ref.x, ref.y, ref.theta, ref.v, ref.w))
    gain = 1.0 + scenario.plant.uncertainty
    if scenario.disturbance.kind == "sinusoid":
        amp = list(scenario.disturbance.amplitude)
        om = [2.0 * math.pi * f for f in scenario.disturbance.frequency]
        ph = list(scenario.disturbance.phase)
    else:
        amp, om, ph = [0.0] * 3, [0.0] * 3, [0.0] * 3
    ax, ay, at = amp
    ox, oy, ot = om
    px, py, pt = ph
    sin, cos = math.sin, math.cos
    x, y, th = (float(v) for v in sim.initial_pose)
    fuzzy = controller == "fuzzy"
    flc1, flc2 = _flc(TABLE_I, fz.sigma), _flc(TABLE_II, fz.sigma)
    gv, gw = fz.gamma
    s_ex, s_iex, s_ey, s_eth = fz.input_scale
    limit = fz.integral_limit * s_iex
    xp, yp, thp, vp, wp = x, y, th, 0.0, 0.0
    iex = 0.0
    out = np.empty((5, times.size))
    for k in range(times.size):
        t = k * dt
        dx, dy = xr[k] - x, yr[k] - y
        c, s = cos(th), sin(th)
        ex, ey = c * dx + s * dy, c * dy - s * dx
        eth = _wrap(thr[k] - th)
        if fuzzy:
            dth = _wrap(th - thp)
            mid = thp + 0.5 * dth
            chord = (x - xp) * cos(mid) + (y - yp) * sin(mid)
            half = 0.5 * dth
            ratio = sin(half) / half if half != 0.0 else 1.0
            v_ff = vr[k] * cos(eth) + gv * (vp - chord / (dt * ratio))
            w_ff = wr[k] + gw * (wp - dth / dt)
            v = v_ff - fz.kv * flc1(ex / s_ex, iex / s_iex)
            w = w_ff - fz.kw * flc2(ey / s_ey, eth / s_eth)
        else:
            v = vr[k] * cos(eth) + bs.kx * ex
            w = wr[k] + vr[k] * (bs.ky * ey + bs.ktheta * sin(eth))
        out[:, k] = (x, y, th, v, w)
        if k == times.size - 1:
            break
        if fuzzy:
            xp, yp, thp, vp, wp = x, y, th, v, w
            iex = min(max(iex + dt * ex, -limit), limit)
        gv_, gw_ = gain * v, gain * w
        for i in range(n_sub):
            t0 = t + i * h
            stages = []
            for tt in (t0, t0 + 0.5 * h, t0 + h):
                stages.append(
                    (ax * sin(ox * tt + px), ay * sin(oy * tt + py), at * sin(ot * tt + pt))
                )
            (d0x, d0y, d0t), (dmx, dmy, dmt), (d1x, d1y, d1t) = stages
            k1x, k1y, k1t = gv_ * cos(th) + d0x, gv_ * sin(th) + d0y, gw_ + d0t
            a2 = th + 0.5 * h * k1t
            k2x, k2y, k2t = gv_ * cos(a2) + dmx, gv_ * sin(a2) + dmy, gw_ + dmt
            a3 = th + 0.5 * h * k2t
            k3x, k3y, k3t = gv_ * cos(a3) + dmx, gv_ * sin(a3) + dmy, gw_ + dmt
            a4 = th + h * k3t
            k4x, k4y, k4t = gv_ * cos(a4) + d1x, gv_ * sin(a4) + d1y, gw_ + d1t
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
    return tuple(out)
