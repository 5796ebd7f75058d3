"""The numba form of the direct loop's sample: eq. (4), the law, the limiter, eq. (1) by RK4.

Run only by :mod:`wmrctl.compiled.loop`, and only when numba is installed (the ``fast`` extra;
without it the module imports and its functions are plain Python, never called). Every function
here is a scalar transcription of a NumPy function of the package, named in its docstring; the
NumPy function is the reference, and ``tests/engines/test_compiled.py`` pins the two to 1e-9 on
every signal of every built-in that has a compiled form. What is *not*
here is deliberate: the reference, the initial controller state, the recorded reference columns,
the divergence bound and the blanking of a diverged run's samples are computed by the NumPy
code of :mod:`wmrctl.engines.direct` before and after the kernel, so they exist once.

``cache=True``: the machine code is kept on disk beside this file (or in numba's per-user cache
when that folder is read-only), so only the first process after an install pays the compile.
``error_model="numpy"``: a division by zero gives inf or NaN as in NumPy (the loop then
diverges as the NumPy loop does), not Python's ZeroDivisionError, and the divisions need no
check (a fifth of the kernel's time).
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # the fast extra is optional: plain functions, never run (compiled._plain)
    from ._plain import njit


#: Law codes of :func:`run`, one per built-in with a compiled form
#: (:data:`wmrctl.compiled.loop.LAWS` maps the controllers to them).
FUZZY, BACKSTEPPING, FUZZY_NO_FF, BACKSTEPPING_EQ9, LINEAR = 0, 1, 2, 3, 4

#: The law code of a plug-in's compiled form
#: (:class:`wmrctl.controllers.compiledlaw.CompiledLaw`): the loop calls its ``step`` and
#: ``update``, passed as compiled functions (``numba.cfunc`` of the signatures below).
PLUGIN = -1

#: numba signatures of a plug-in's ``step`` and ``update``
#: (:data:`wmrctl.controllers.compiledlaw.STEP_ARGUMENTS`): ten float64 scalars, then the
#: state, parameter and signal arrays. One signature for every plug-in, so the loop compiled
#: (and cached) once serves them all: each call goes through the function's address.
STEP_SIGNATURE = "UniTuple(float64, 2)(" + "float64, " * 10 + "float64[::1], " * 2 + "float64[::1])"
UPDATE_SIGNATURE = "void(" + "float64, " * 10 + "float64[::1], " * 2 + "float64[::1])"


def no_step(t, dt, x, y, th, ex, ey, eth, v_r, w_r, z, p, out):
    """The ``step`` a built-in's run passes (never called: the built-in has its own code)."""
    return 0.0, 0.0


def no_update(t, dt, x, y, th, ex, ey, eth, v, w, z, p, out):
    """The ``update`` a built-in's or a stateless plug-in's run passes: keeps ``z``."""


#: Columns of the kernel's record, in this order; the law's own signals follow.
RECORD = ("x", "y", "theta", "e_x", "e_y", "e_theta", "v_cmd", "w_cmd", "v", "w",
          "d_x", "d_y", "d_theta")  # fmt: skip
N_COMMON = len(RECORD)

#: Each law's parameter vector ``p`` (per run), in this order: its gains, and ``integral_bound``
#: (``integral_limit · input_scale_iex``), ``alpha`` (the velocity filter's weight,
#: :func:`wmrctl.controllers.fuzzy.lowpass_alpha`), ``literal`` (1 for eq. (9)'s printed mode)
#: and ``dt`` (the setup's).
_FLC_GAINS = ("kv", "kw", "input_scale_ex", "input_scale_iex", "input_scale_ey",
              "input_scale_etheta")  # fmt: skip
LAW_PARAMS = {
    FUZZY: ("gamma_v", "gamma_w", *_FLC_GAINS, "integral_bound", "alpha", "literal", "dt"),
    FUZZY_NO_FF: (*_FLC_GAINS, "integral_bound", "dt"),
    BACKSTEPPING_EQ9: ("gamma_v", "gamma_w", "kx", "ky", "ktheta", "alpha", "literal", "dt"),
    LINEAR: ("zeta", "g"),
    BACKSTEPPING: ("kx", "ky", "ktheta"),
}  # fmt: skip


@njit(cache=True, error_model="numpy")
def wrap(a):
    """:func:`wmrctl.core.posture.wrap_angle`: to (−π, π]."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


@njit(cache=True, error_model="numpy")
def flc(u, centres, q, loga, x1, x2):
    """Eq. (12) of one FLC (:meth:`wmrctl.core.fuzzy.FLC.evaluate`, its scalar path)."""
    x1 = -1.0 if x1 < -1.0 else (1.0 if x1 > 1.0 else x1)
    x2 = -1.0 if x2 < -1.0 else (1.0 if x2 > 1.0 else x2)
    n = centres.size
    m2 = np.empty(n)
    s2 = 0.0
    for j in range(n):
        d = x2 - centres[j]
        m2[j] = math.exp(q[j] * d * d + loga[j])
        s2 += m2[j]
    num = 0.0
    s1 = 0.0
    for i in range(n):
        d = x1 - centres[i]
        m1 = math.exp(q[i] * d * d + loga[i])
        s1 += m1
        row = 0.0
        for j in range(n):
            row += u[i, j] * m2[j]
        num += m1 * row
    return num / (s1 * s2)


@njit(cache=True, error_model="numpy")
def stage_disturbance(a_cos, a_sin, omega, rot_cos, rot_sin, t, d):
    """:class:`wmrctl.core.disturbance.Sinusoid` at the RK4 stage times ``t + j·h/2``
    (:func:`wmrctl.core.plant.stage_times`), j = 0..2·substeps, into ``d`` (2·substeps + 1, 3).

    ``sin ωt`` and ``cos ωt`` are taken once per sample and channel, and turned on to the
    later stages by the constant rotation ``(cos ωh/2, sin ωh/2)`` (``rot_cos``, ``rot_sin``):
    the same values up to a few roundings, for 6 of the 54 sines and cosines per sample.
    """
    for i in range(3):
        wt = omega[i] * t
        s, c = math.sin(wt), math.cos(wt)
        for j in range(d.shape[0]):
            d[j, i] = a_cos[i] * s + a_sin[i] * c
            s, c = s * rot_cos[i] + c * rot_sin[i], c * rot_cos[i] - s * rot_sin[i]


@njit(cache=True, error_model="numpy")
def unicycle_step(x, y, th, v, w, gain, dt, n_sub, d):
    """:func:`wmrctl.core.plant.unicycle_step`: eq. (1) over one held sample, textbook RK4.

    ``d`` holds the disturbance at the stage times (:func:`stage_disturbance`).
    """
    h = dt / n_sub
    gv, gw = gain * v, gain * w
    for i in range(n_sub):
        d0x, d0y, d0t = d[2 * i, 0], d[2 * i, 1], d[2 * i, 2]
        dmx, dmy, dmt = d[2 * i + 1, 0], d[2 * i + 1, 1], d[2 * i + 1, 2]
        d1x, d1y, d1t = d[2 * i + 2, 0], d[2 * i + 2, 1], d[2 * i + 2, 2]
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
    return x, y, th


@njit(cache=True, error_model="numpy")
def eq9(x, y, th, eth, v_r, w_r, z, gamma_v, gamma_w, alpha, literal, dt):
    """:func:`wmrctl.controllers.fuzzy.feedforward_terms`: eq. (9) from the feed-forward's
    memory ``z[0:9]`` (:data:`wmrctl.controllers.fuzzy.FEEDFORWARD_STATES`).

    Returns ``(v_ff, w_ff, v_e, w_e)``, the velocity error (filtered with weight ``alpha``).
    """
    if literal == 0.0:
        # Measured mode (:func:`wmrctl.controllers.fuzzy.pose_velocity`).
        dth = wrap(th - z[2])
        mid = z[2] + 0.5 * dth
        chord = (x - z[0]) * math.cos(mid) + (y - z[1]) * math.sin(mid)
        half = 0.5 * dth
        ratio = 1.0 if half == 0.0 else math.sin(half) / half
        v_e = z[3] - chord / (dt * ratio)
        w_e = z[4] - dth / dt
    else:
        v_e, w_e = z[5], z[6]
    if alpha != 1.0:  # :func:`wmrctl.controllers.fuzzy.lowpass`
        v_e = z[7] + alpha * (v_e - z[7])
        w_e = z[8] + alpha * (w_e - z[8])
    return v_r * math.cos(eth) + gamma_v * v_e, w_r + gamma_w * w_e, v_e, w_e


@njit(cache=True, error_model="numpy")
def eq9_update(x, y, th, v, w, v_ff, w_ff, v_e, w_e, z):
    """:func:`wmrctl.controllers.fuzzy.feedforward_update` into ``z[0:9]``."""
    z[0], z[1], z[2], z[3], z[4] = x, y, th, v, w
    z[5], z[6], z[7], z[8] = v_ff, w_ff, v_e, w_e


@njit(cache=True, error_model="numpy")
def fuzzy_feedback(ex, ey, eth, int_ex, p, u1, u2, centres, q1, q2, loga1, loga2):
    """:func:`wmrctl.controllers.fuzzy.fuzzy_feedback` (eqs. 10-11, ``TABLE_SIGN = −1``);
    ``p`` starts ``k_v, k_w, s_ex, s_iex, s_ey, s_etheta``."""
    v_fb = -1.0 * p[0] * flc(u1, centres, q1, loga1, ex / p[2], int_ex / p[3])
    w_fb = -1.0 * p[1] * flc(u2, centres, q2, loga2, ey / p[4], eth / p[5])
    return v_fb, w_fb


@njit(cache=True, error_model="numpy")
def law_step(law, x, y, th, ex, ey, eth, v_r, w_r, z, p, u1, u2, centres, q1, q2, loga1, loga2,
             own):  # fmt: skip
    """The law of code ``law`` at one sample (:data:`LAW_PARAMS` gives each one's ``p``):
    returns ``(v_cmd, w_cmd)``, its own signals in ``own`` (then what its update keeps)."""
    if law == FUZZY:
        # :func:`wmrctl.controllers.fuzzy.law`: eq. (9) + eqs. (10)-(11).
        v_ff, w_ff, v_e, w_e = eq9(x, y, th, eth, v_r, w_r, z, p[0], p[1], p[9], p[10], p[11])
        v_fb, w_fb = fuzzy_feedback(ex, ey, eth, z[9], p[2:], u1, u2, centres, q1, q2, loga1,
                                    loga2)  # fmt: skip
        own[0], own[1], own[2], own[3], own[4], own[5] = v_ff, w_ff, v_fb, w_fb, v_e, w_e
        return v_ff + v_fb, w_ff + w_fb
    if law == FUZZY_NO_FF:
        # :func:`wmrctl.controllers.fuzzy_no_ff.law`: eq. (9) at γ = 0, no memory.
        v_ff, w_ff = v_r * math.cos(eth), w_r
        v_fb, w_fb = fuzzy_feedback(ex, ey, eth, z[0], p, u1, u2, centres, q1, q2, loga1, loga2)
        own[0], own[1], own[2], own[3] = v_ff, w_ff, v_fb, w_fb
        return v_ff + v_fb, w_ff + w_fb
    if law == BACKSTEPPING_EQ9:
        # :func:`wmrctl.controllers.backstepping_eq9.law`: eq. (9) + Kanayama's feedback.
        v_ff, w_ff, v_e, w_e = eq9(x, y, th, eth, v_r, w_r, z, p[0], p[1], p[5], p[6], p[7])
        own[0], own[1], own[4], own[5] = v_ff, w_ff, v_e, w_e
        return v_ff + p[2] * ex, w_ff + v_r * (p[3] * ey + p[4] * math.sin(eth))
    if law == LINEAR:
        # :func:`wmrctl.controllers.linear.linear`, k_1 scheduled on the reference.
        k1 = 2.0 * p[0] * math.sqrt(w_r * w_r + p[1] * v_r * v_r)
        own[0] = k1
        return v_r * math.cos(eth) + k1 * ex, w_r + p[1] * v_r * ey + k1 * eth
    # BACKSTEPPING: :func:`wmrctl.controllers.backstepping.backstepping`.
    return v_r * math.cos(eth) + p[0] * ex, w_r + v_r * (p[1] * ey + p[2] * math.sin(eth))


@njit(cache=True, error_model="numpy")
def law_update(law, x, y, th, ex, v, w, z, p, own):
    """The state update of code ``law`` (its NumPy ``update``), in place; stateless: none."""
    if law == FUZZY:
        eq9_update(x, y, th, v, w, own[0], own[1], own[4], own[5], z)
        z[9] = min(max(z[9] + p[11] * ex, -p[8]), p[8])
    elif law == FUZZY_NO_FF:
        z[0] = min(max(z[0] + p[7] * ex, -p[6]), p[6])
    elif law == BACKSTEPPING_EQ9:
        eq9_update(x, y, th, v, w, own[0], own[1], own[4], own[5], z)


@njit(cache=True, error_model="numpy")
def unwritten(rec, slots, r, k0):
    """NaN in run ``r``'s samples from ``k0`` on, which a diverged run never writes (the
    record is allocated unfilled)."""
    for i in range(slots.size):
        if slots[i] >= 0:
            rec[slots[i], r, k0:] = math.nan


@njit(cache=True, error_model="numpy")
def run_one(law, times, ref, dt, n_sub, q0, z0, p, gain, a_cos, a_sin, omega, v_max, w_max,
            bound_sq, u1, u2, centres, q1, q2, loga1, loga2, slots, rec, r, n_own, plug_step,
            plug_update):  # fmt: skip
    """Run ``r`` of a batch: fills ``rec[:, r, :]`` (signals × samples) from sample 0 on.

    Column ``i`` of :data:`RECORD` (then the law's own signals) goes to ``rec[slots[i]]``, or
    nowhere for ``slots[i] = -1``: a batch that records a few signals keeps only those.

    For ``law = PLUGIN`` the law is ``plug_step`` and ``plug_update`` (a plug-in's compiled
    form, writing ``n_own`` signals); a built-in passes :func:`no_step` and :func:`no_update`.

    Returns the time [s] of its divergence (NaN if none), by the direct loop's criteria: a
    position error beyond ``bound_sq`` (squared) at a sample, or a non-finite pose or command
    after the plant step. Samples it does not reach are NaN (:func:`unwritten`).
    """
    n_k = times.size
    x, y, th = q0[0], q0[1], q0[2]
    z = z0.copy()
    own = np.zeros(max(6, n_own))
    row = np.zeros(slots.size)
    d = np.zeros((2 * n_sub + 1, 3))
    disturbed = False
    rot_cos, rot_sin = np.empty(3), np.empty(3)
    for i in range(3):
        disturbed = disturbed or a_cos[i] != 0.0 or a_sin[i] != 0.0
        rot_cos[i] = math.cos(omega[i] * 0.5 * dt / n_sub)
        rot_sin[i] = math.sin(omega[i] * 0.5 * dt / n_sub)
    for k in range(n_k):
        t = times[k]
        dx, dy = ref[k, 0] - x, ref[k, 1] - y
        c, s = math.cos(th), math.sin(th)
        ex = c * dx + s * dy
        ey = c * dy - s * dx
        eth = wrap(ref[k, 2] - th)
        if law == PLUGIN:
            v_cmd, w_cmd = plug_step(t, dt, x, y, th, ex, ey, eth, ref[k, 3], ref[k, 4], z, p,
                                     own)  # fmt: skip
        else:
            v_cmd, w_cmd = law_step(law, x, y, th, ex, ey, eth, ref[k, 3], ref[k, 4], z, p, u1,
                                    u2, centres, q1, q2, loga1, loga2, own)  # fmt: skip
        v = max(min(v_cmd, v_max), -v_max)
        w = max(min(w_cmd, w_max), -w_max)
        if disturbed:
            stage_disturbance(a_cos, a_sin, omega, rot_cos, rot_sin, t, d)
        row[0], row[1], row[2], row[3], row[4], row[5] = x, y, th, ex, ey, eth
        row[6], row[7], row[8], row[9] = v_cmd, w_cmd, v, w
        row[10], row[11], row[12] = d[0, 0], d[0, 1], d[0, 2]
        for i in range(slots.size - N_COMMON):
            row[N_COMMON + i] = own[i]
        for i in range(slots.size):
            if slots[i] >= 0:
                rec[slots[i], r, k] = row[i]
        if not (ex * ex + ey * ey <= bound_sq):
            unwritten(rec, slots, r, k + 1)
            return t
        if k == n_k - 1:
            break
        x1, y1, th1 = unicycle_step(x, y, th, v, w, gain, dt, n_sub, d)
        if not (math.isfinite(x1 + y1 + th1) and math.isfinite(v + w)):
            unwritten(rec, slots, r, k + 1)
            return t + dt
        if law == PLUGIN:
            plug_update(t, dt, x, y, th, ex, ey, eth, v, w, z, p, own)
        else:
            law_update(law, x, y, th, ex, v, w, z, p, own)
        x, y, th = x1, y1, th1
    return math.nan


@njit(cache=True, error_model="numpy")
def run(law, times, ref, dt, n_sub, q0, z0, p, gain, a_cos, a_sin, omega, v_max, w_max,
        bound_sq, u1, u2, centres, q1, q2, loga1, loga2, slots, rec, n_own, plug_step,
        plug_update):  # fmt: skip
    """R runs one after the other (per-run rows of ``q0, z0, p, gain, a_cos, a_sin, v_max,
    w_max, bound_sq``); returns their divergence times [s] (NaN where none)."""
    n_runs = q0.shape[0]
    out = np.empty(n_runs)
    for r in range(n_runs):
        out[r] = run_one(law, times, ref, dt, n_sub, q0[r], z0[r], p[r], gain[r], a_cos[r],
                         a_sin[r], omega[r], v_max[r], w_max[r], bound_sq[r], u1, u2, centres,
                         q1, q2, loga1, loga2, slots, rec, r, n_own, plug_step,
                         plug_update)  # fmt: skip
    return out
