"""numba prototype of one run of the closed loop (issue 22): the control step and the plant.

A *check copy* of the physics, written for ``numba.njit`` and timed by
``benchmarks/compiled_prototype.py`` (which first checks it against the NumPy direct engine to
1e-9); the package never imports it. Same arithmetic as the package, in the same order where that
is cheap: eq. (1) with (1 + Δ) by textbook RK4 over ``substeps`` substeps, d(t) as
``a·cos φ·sin ωt + a·sin φ·cos ωt`` at the stage times (:mod:`wmrctl.core.disturbance`), eq. (4),
eq. (9) in "measured" mode, eqs. (10)-(13) with the 7×7 tables, Kanayama's backstepping law, the
[robot] limiter and the divergence bound of the direct engine.

``WMRCTL_PROTO_NUMBA_CACHE=1`` compiles with ``cache=True`` (machine code kept on disk, in
``NUMBA_CACHE_DIR``); otherwise every process compiles afresh.
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import njit, prange

CACHE = os.environ.get("WMRCTL_PROTO_NUMBA_CACHE") == "1"

FUZZY, BACKSTEPPING = 0, 1


@njit(cache=CACHE)
def _wrap(a):
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


@njit(cache=CACHE)
def _flc(u, centres, q, x1, x2):
    """Eq. (12) for one pair of normalised inputs (the scalar path of wmrctl.core.fuzzy.FLC)."""
    x1 = -1.0 if x1 < -1.0 else (1.0 if x1 > 1.0 else x1)
    x2 = -1.0 if x2 < -1.0 else (1.0 if x2 > 1.0 else x2)
    n = centres.size
    m2 = np.empty(n)
    s1 = 0.0
    s2 = 0.0
    for j in range(n):
        d = x2 - centres[j]
        m2[j] = math.exp(q[j] * d * d)
        s2 += m2[j]
    num = 0.0
    for i in range(n):
        d = x1 - centres[i]
        m1 = math.exp(q[i] * d * d)
        s1 += m1
        row = 0.0
        for j in range(n):
            row += u[i, j] * m2[j]
        num += m1 * row
    return num / (s1 * s2)


@njit(cache=CACHE)
def _loop(ctrl, times, ref, dt, n_sub, q0, gain, a_cos, a_sin, omega, p, u1, u2, centres, qf,
          v_max, w_max, bound_sq, record, out):  # fmt: skip
    """One run. Returns ``(k_diverged or -1, Σ err_x², Σ err_y², x, y, θ at the end)``.

    With ``record`` the samples ``x, y, θ, v, w`` go to ``out`` (5, K).
    """
    n_k = ref.shape[1]
    h = dt / n_sub
    hh = 0.5 * dt / n_sub
    x, y, th = q0[0], q0[1], q0[2]
    xp, yp, thp, vp, wp = x, y, th, 0.0, 0.0
    iex = 0.0
    sx = 0.0
    sy = 0.0
    for k in range(n_k):
        t = times[k]
        dx, dy = ref[0, k] - x, ref[1, k] - y
        c, s = math.cos(th), math.sin(th)
        ex = c * dx + s * dy
        ey = c * dy - s * dx
        eth = _wrap(ref[2, k] - th)
        if not (ex * ex + ey * ey <= bound_sq):
            return k, sx, sy, x, y, th
        sx += dx * dx
        sy += dy * dy
        if ctrl == FUZZY:
            # eq. (9), measured mode: the velocity realised over the last sample from two poses
            dth = _wrap(th - thp)
            mid = thp + 0.5 * dth
            chord = (x - xp) * math.cos(mid) + (y - yp) * math.sin(mid)
            half = 0.5 * dth
            ratio = math.sin(half) / half if half != 0.0 else 1.0
            v_ff = ref[3, k] * math.cos(eth) + p[0] * (vp - chord / (dt * ratio))
            w_ff = ref[4, k] + p[1] * (wp - dth / dt)
            v = v_ff + -1.0 * p[2] * _flc(u1, centres, qf, ex / p[4], iex / p[5])
            w = w_ff + -1.0 * p[3] * _flc(u2, centres, qf, ey / p[6], eth / p[7])
        else:
            v = ref[3, k] * math.cos(eth) + p[0] * ex
            w = ref[4, k] + ref[3, k] * (p[1] * ey + p[2] * math.sin(eth))
        v = max(min(v, v_max), -v_max)
        w = max(min(w, w_max), -w_max)
        if record:
            out[0, k], out[1, k], out[2, k], out[3, k], out[4, k] = x, y, th, v, w
        if k == n_k - 1:
            break
        if ctrl == FUZZY:
            xp, yp, thp, vp, wp = x, y, th, v, w
            iex = min(max(iex + dt * ex, -p[8]), p[8])
        gv, gw = gain * v, gain * w
        for i in range(n_sub):
            # the stage times of wmrctl.core.plant.stage_times: t + j·h/2, j = 2i, 2i + 1, 2i + 2
            t0 = t + (2 * i) * hh
            tm = t + (2 * i + 1) * hh
            t1 = t + (2 * i + 2) * hh
            d0x = a_cos[0] * math.sin(omega[0] * t0) + a_sin[0] * math.cos(omega[0] * t0)
            d0y = a_cos[1] * math.sin(omega[1] * t0) + a_sin[1] * math.cos(omega[1] * t0)
            d0t = a_cos[2] * math.sin(omega[2] * t0) + a_sin[2] * math.cos(omega[2] * t0)
            dmx = a_cos[0] * math.sin(omega[0] * tm) + a_sin[0] * math.cos(omega[0] * tm)
            dmy = a_cos[1] * math.sin(omega[1] * tm) + a_sin[1] * math.cos(omega[1] * tm)
            dmt = a_cos[2] * math.sin(omega[2] * tm) + a_sin[2] * math.cos(omega[2] * tm)
            d1x = a_cos[0] * math.sin(omega[0] * t1) + a_sin[0] * math.cos(omega[0] * t1)
            d1y = a_cos[1] * math.sin(omega[1] * t1) + a_sin[1] * math.cos(omega[1] * t1)
            d1t = a_cos[2] * math.sin(omega[2] * t1) + a_sin[2] * math.cos(omega[2] * t1)
            k1x, k1y, k1t = gv * math.cos(th) + d0x, gv * math.sin(th) + d0y, gw + d0t
            a2 = th + 0.5 * h * k1t
            k2x, k2y, k2t = gv * math.cos(a2) + dmx, gv * math.sin(a2) + dmy, gw + dmt
            a3 = th + 0.5 * h * k2t
            k3x, k3y, k3t = gv * math.cos(a3) + dmx, gv * math.sin(a3) + dmy, gw + dmt
            a4 = th + h * k3t
            k4x, k4y, k4t = gv * math.cos(a4) + d1x, gv * math.sin(a4) + d1y, gw + d1t
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            th += h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
    return -1, sx, sy, x, y, th


@njit(cache=CACHE)
def run_one(ctrl, times, ref, dt, n_sub, q0, gain, a_cos, a_sin, omega, p, u1, u2, centres, qf,
            v_max, w_max, bound_sq):  # fmt: skip
    """One run; returns the samples ``x, y, θ, v, w`` (5, K) and the diverged sample (or -1)."""
    out = np.full((5, ref.shape[1]), np.nan)
    k_div = _loop(ctrl, times, ref, dt, n_sub, q0, gain, a_cos, a_sin, omega, p, u1, u2,
                  centres, qf, v_max, w_max, bound_sq, True, out)[0]  # fmt: skip
    return out, k_div


@njit(cache=CACHE, parallel=True)
def run_batch(ctrl, times, ref, dt, n_sub, q0, gain, a_cos, a_sin, omega, p, u1, u2, centres, qf,
              v_max, w_max, bound_sq):  # fmt: skip
    """R runs (per-run ``q0`` (R, 3), ``gain`` (R,), ``a_cos``/``a_sin`` (R, 3)) over the cores.

    Returns (R, 6): diverged sample (or -1), Σ err_x², Σ err_y², final x, y, θ.
    """
    n_runs = q0.shape[0]
    res = np.empty((n_runs, 6))
    dummy = np.empty((5, 1))
    for r in prange(n_runs):
        k, sx, sy, x, y, th = _loop(ctrl, times, ref, dt, n_sub, q0[r], gain[r], a_cos[r], a_sin[r],
                                    omega, p, u1, u2, centres, qf, v_max, w_max, bound_sq,
                                    False, dummy)  # fmt: skip
        res[r, 0], res[r, 1], res[r, 2], res[r, 3], res[r, 4], res[r, 5] = k, sx, sy, x, y, th
    return res
