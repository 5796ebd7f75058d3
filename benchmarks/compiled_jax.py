"""JAX prototype of one run of the closed loop (issue 22): the control step and the plant.

The same loop as ``benchmarks/compiled_numba.py``, written as pure functions of arrays for
``jax.jit`` + ``lax.scan`` (one step per sample) + ``jax.vmap`` (the runs of a batch); timed and
checked to 1e-9 against the NumPy direct engine by ``benchmarks/compiled_prototype.py``. The
package never imports it. Float64 throughout (``jax_enable_x64``). A run that diverges cannot
``break`` out of a scan: it is frozen from its divergence sample on (``jnp.where``), as the
direct engine freezes a diverged run of a batch.

``WMRCTL_PROTO_JAX_CACHE=<dir>`` turns on JAX's persistent compilation cache in ``<dir>``.
"""

from __future__ import annotations

import functools
import os

import jax
import jax.numpy as jnp
from jax import lax

jax.config.update("jax_enable_x64", True)
if os.environ.get("WMRCTL_PROTO_JAX_CACHE"):
    jax.config.update("jax_compilation_cache_dir", os.environ["WMRCTL_PROTO_JAX_CACHE"])
    # Cache every program, however small or quick to compile (the defaults skip those under 1 s).
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)

FUZZY, BACKSTEPPING = 0, 1


def _wrap(a):
    w = jnp.remainder(a + jnp.pi, 2.0 * jnp.pi) - jnp.pi
    return jnp.where(w == -jnp.pi, jnp.pi, w)


def _flc(u, centres, q, x1, x2):
    """Eq. (12) for one pair of normalised inputs."""
    x1 = jnp.clip(x1, -1.0, 1.0)
    x2 = jnp.clip(x2, -1.0, 1.0)
    d1 = x1 - centres
    d2 = x2 - centres
    m1 = jnp.exp(q * (d1 * d1))
    m2 = jnp.exp(q * (d2 * d2))
    return jnp.dot(m1, u @ m2) / (jnp.sum(m1) * jnp.sum(m2))


def _loop(ctrl, n_sub, record, times, ref, dt, q0, gain, a_cos, a_sin, omega, p, u1, u2,
          centres, qf, v_max, w_max, bound_sq):  # fmt: skip
    n_k = times.shape[0]
    h = dt / n_sub
    hh = 0.5 * dt / n_sub

    def dist(t):
        return a_cos * jnp.sin(omega * t) + a_sin * jnp.cos(omega * t)

    def body(carry, inp):
        x, y, th, xp, yp, thp, vp, wp, iex, sx, sy, k_div = carry
        k, t, r = inp
        dx, dy = r[0] - x, r[1] - y
        c, s = jnp.cos(th), jnp.sin(th)
        ex = c * dx + s * dy
        ey = c * dy - s * dx
        eth = _wrap(r[2] - th)
        far = ~(ex * ex + ey * ey <= bound_sq)
        k_div = jnp.where((k_div < 0) & far, k, k_div)
        alive = k_div < 0
        sx = jnp.where(alive, sx + dx * dx, sx)
        sy = jnp.where(alive, sy + dy * dy, sy)
        if ctrl == FUZZY:
            dth = _wrap(th - thp)
            mid = thp + 0.5 * dth
            chord = (x - xp) * jnp.cos(mid) + (y - yp) * jnp.sin(mid)
            half = 0.5 * dth
            still = half == 0.0
            safe = jnp.where(still, 1.0, half)
            ratio = jnp.where(still, 1.0, jnp.sin(safe) / safe)
            v_ff = r[3] * jnp.cos(eth) + p[0] * (vp - chord / (dt * ratio))
            w_ff = r[4] + p[1] * (wp - dth / dt)
            v = v_ff + -1.0 * p[2] * _flc(u1, centres, qf, ex / p[4], iex / p[5])
            w = w_ff + -1.0 * p[3] * _flc(u2, centres, qf, ey / p[6], eth / p[7])
            iex_new = jnp.clip(iex + dt * ex, -p[8], p[8])
        else:
            v = r[3] * jnp.cos(eth) + p[0] * ex
            w = r[4] + r[3] * (p[1] * ey + p[2] * jnp.sin(eth))
            iex_new = iex
        v = jnp.maximum(jnp.minimum(v, v_max), -v_max)
        w = jnp.maximum(jnp.minimum(w, w_max), -w_max)
        gv, gw = gain * v, gain * w
        x1, y1, th1 = x, y, th
        for i in range(n_sub):  # unrolled: n_sub is static
            d0 = dist(t + (2 * i) * hh)
            dm = dist(t + (2 * i + 1) * hh)
            d1 = dist(t + (2 * i + 2) * hh)
            k1x, k1y, k1t = gv * jnp.cos(th1) + d0[0], gv * jnp.sin(th1) + d0[1], gw + d0[2]
            a2 = th1 + 0.5 * h * k1t
            k2x, k2y, k2t = gv * jnp.cos(a2) + dm[0], gv * jnp.sin(a2) + dm[1], gw + dm[2]
            a3 = th1 + 0.5 * h * k2t
            k3x, k3y, k3t = gv * jnp.cos(a3) + dm[0], gv * jnp.sin(a3) + dm[1], gw + dm[2]
            a4 = th1 + h * k3t
            k4x, k4y, k4t = gv * jnp.cos(a4) + d1[0], gv * jnp.sin(a4) + d1[1], gw + d1[2]
            x1 = x1 + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y1 = y1 + h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            th1 = th1 + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
        # The last sample has no step after it; a diverged run stays where it diverged.
        move = alive & (k < n_k - 1)
        new = (
            jnp.where(move, x1, x), jnp.where(move, y1, y), jnp.where(move, th1, th),
            jnp.where(move, x, xp), jnp.where(move, y, yp), jnp.where(move, th, thp),
            jnp.where(move, v, vp), jnp.where(move, w, wp), jnp.where(move, iex_new, iex),
            sx, sy, k_div,
        )  # fmt: skip
        out = jnp.stack([x, y, th, v, w]) if record else None
        return new, out

    zero = jnp.zeros((), dtype=times.dtype)
    carry = (q0[0], q0[1], q0[2], q0[0], q0[1], q0[2], zero, zero, zero, zero, zero,
             jnp.array(-1, dtype=jnp.int64))  # fmt: skip
    carry, out = lax.scan(body, carry, (jnp.arange(n_k), times, ref.T))
    return carry, out


@functools.partial(jax.jit, static_argnames=("ctrl", "n_sub"))
def run_one(ctrl, n_sub, times, ref, dt, q0, gain, a_cos, a_sin, omega, p, u1, u2, centres, qf,
            v_max, w_max, bound_sq):  # fmt: skip
    """One run: the samples ``x, y, θ, v, w`` (5, K) and the diverged sample (or -1)."""
    carry, out = _loop(ctrl, n_sub, True, times, ref, dt, q0, gain, a_cos, a_sin, omega, p,
                       u1, u2, centres, qf, v_max, w_max, bound_sq)  # fmt: skip
    return out.T, carry[-1]


@functools.partial(jax.jit, static_argnames=("ctrl", "n_sub"))
def run_batch(ctrl, n_sub, times, ref, dt, q0, gain, a_cos, a_sin, omega, p, u1, u2, centres, qf,
              v_max, w_max, bound_sq):  # fmt: skip
    """R runs at once (``vmap`` over ``q0`` (R, 3), ``gain`` (R,), ``a_cos``/``a_sin`` (R, 3)).

    Returns (R, 6): diverged sample (or -1), Σ err_x², Σ err_y², final x, y, θ.
    """

    def one(q0_r, gain_r, a_cos_r, a_sin_r):
        c, _ = _loop(ctrl, n_sub, False, times, ref, dt, q0_r, gain_r, a_cos_r, a_sin_r, omega,
                     p, u1, u2, centres, qf, v_max, w_max, bound_sq)  # fmt: skip
        return jnp.stack([c[11].astype(c[9].dtype), c[9], c[10], c[0], c[1], c[2]])

    return jax.vmap(one)(q0, gain, a_cos, a_sin)
