"""A direct loop over the block functions of Fig. 3, for one run or many at once.

This is the same sampled-data loop that ``control.interconnect`` builds from the blocks of
:mod:`wmrctl.blocks`, written out in causal order over the same functions of
:mod:`wmrctl.controllers`, :mod:`wmrctl.errors` and :mod:`wmrctl.plant`. Every parameter may
carry a leading run axis, so N runs (different uncertainty, gains, initial pose, disturbance)
advance together in one NumPy step: a test checks that it reproduces the python-control
simulation. A run whose state becomes non-finite is marked diverged and frozen, and does not
spoil the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import controllers as law
from . import params as P
from .diagram import COMMON_OUTPUTS, CONTROLLER_OUTPUTS, check_controller, make_flcs
from .disturbance import make_disturbance
from .errors import posture_error
from .plant import unicycle_step
from .trajectory import make_reference


@dataclass
class LoopResult:
    """Signals of a direct-loop run.

    Attributes
    ----------
    time : numpy.ndarray, shape (K,)
        Sample times t_k [s], k = 0..N.
    signals : dict of str -> numpy.ndarray, shape (K,) or (K, R)
        Every logged signal (the outputs of :func:`wmrctl.closed_loop`), R runs on the last axis.
    diverged_at : numpy.ndarray, shape () or (R,)
        Time [s] at which each run's state first became non-finite, NaN where it did not.
    """

    time: np.ndarray
    signals: dict
    diverged_at: np.ndarray


def run_loop(scenario, controller, params=None, initial_pose=None, disturbance=None, progress=None):
    """Simulate the sampled loop of ``controller`` on ``scenario`` with a plain NumPy loop.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : {"fuzzy", "backstepping"}
    params : dict, optional
        Overrides of block parameters (:mod:`wmrctl.params`); values may be arrays of shape (R,)
        for R runs.
    initial_pose : array_like, shape (3,) or (R, 3), optional
        Initial poses; default the scenario's.
    disturbance : callable, optional
        ``d(t) -> (3,)`` or ``(R, 3)``; default the scenario's source.
    progress : callable, optional
        Called as ``progress(k_done)`` every few hundred samples (e.g. a tqdm update).

    Returns
    -------
    LoopResult
    """
    check_controller(controller)
    sim = scenario.simulation
    dt, substeps = sim.dt, sim.substeps
    p = P.scenario_params(scenario)
    p.update(params or {})
    p = {k: np.asarray(v, dtype=float) for k, v in p.items()}
    q = np.asarray(sim.initial_pose if initial_pose is None else initial_pose, dtype=float)
    source = make_disturbance(scenario.disturbance) if disturbance is None else disturbance
    times = scenario.times
    # The reference has no state: evaluate it on the whole grid at once.
    ref = make_reference(scenario.reference, sim.duration)(times)
    run_shape = np.broadcast_shapes(q.shape[:-1], *(v.shape for v in p.values()))
    q = np.broadcast_to(q, run_shape + (3,)).copy()

    names = list(COMMON_OUTPUTS) + list(CONTROLLER_OUTPUTS[controller])
    out = {n: np.empty((times.size,) + run_shape) for n in names}
    out["x_ref"][:] = ref.x[(...,) + (None,) * len(run_shape)]
    out["y_ref"][:] = ref.y[(...,) + (None,) * len(run_shape)]
    out["theta_ref"][:] = ref.theta[(...,) + (None,) * len(run_shape)]
    out["v_ref"][:] = ref.v[(...,) + (None,) * len(run_shape)]
    out["w_ref"][:] = ref.w[(...,) + (None,) * len(run_shape)]

    fuzzy = controller == "fuzzy"
    if fuzzy:
        flc_v, flc_w = make_flcs(scenario.fuzzy)
        mode = scenario.fuzzy.velocity_error
        ff_state = law.feedforward_initial_state(q)
        int_ex = np.zeros(run_shape)
        scale = P.input_scale(p)
        limit = p["fuzzy_integral_limit"] * p["fuzzy_scale_iex"]
    diverged_at = np.full(run_shape, np.nan)
    alive = np.ones(run_shape, dtype=bool)

    for k, t in enumerate(times):
        q_ref = np.stack(np.broadcast_arrays(ref.x[k], ref.y[k], ref.theta[k]), axis=-1)
        v_ref, w_ref = ref.v[k], ref.w[k]
        e = posture_error(q_ref, q)
        if fuzzy:
            v_ff, w_ff = law.feedforward(
                ff_state, q, e[..., 2], v_ref, w_ref, p["ff_gamma_v"], p["ff_gamma_w"], dt, mode
            )
            v_fb, w_fb = law.fuzzy_feedback(
                e, int_ex, flc_v, flc_w, p["fuzzy_kv"], p["fuzzy_kw"], scale
            )
            v_cmd, w_cmd = v_ff + v_fb, w_ff + w_fb
            out["v_ff"][k], out["w_ff"][k], out["v_fb"][k], out["w_fb"][k] = v_ff, w_ff, v_fb, w_fb
        else:
            v_cmd, w_cmd = law.backstepping(e, v_ref, w_ref, p["bs_kx"], p["bs_ky"], p["bs_ktheta"])
        v, w = law.saturate(v_cmd, w_cmd, p["limiter_v_max"], p["limiter_w_max"])
        d = source(t)
        for name, value in (
            ("x", q[..., 0]), ("y", q[..., 1]), ("theta", q[..., 2]),
            ("e_x", e[..., 0]), ("e_y", e[..., 1]), ("e_theta", e[..., 2]),
            ("v_cmd", v_cmd), ("w_cmd", w_cmd), ("v", v), ("w", w),
            ("d_x", d[..., 0]), ("d_y", d[..., 1]), ("d_theta", d[..., 2]),
        ):  # fmt: skip
            out[name][k] = value
        if k == times.size - 1:
            break
        u = np.stack(np.broadcast_arrays(v, w), axis=-1)
        q_next = unicycle_step(t, q, u, dt, p["plant_uncertainty"], source, substeps)
        finite = np.isfinite(q_next).all(axis=-1) & np.isfinite(u).all(axis=-1)
        newly = alive & ~finite
        diverged_at = np.where(newly, t + dt, diverged_at)
        alive &= finite
        if not alive.any():
            for arr in out.values():
                arr[k + 1 :] = np.nan
            break
        # Frozen runs keep their last finite state so that they cannot poison the batch.
        keep = alive[..., None]
        if fuzzy:
            u_ff = np.stack(np.broadcast_arrays(v_ff, w_ff), axis=-1)
            ff_state = np.where(keep, law.feedforward_update(q, u, u_ff), ff_state)
            int_ex = np.where(alive, law.integral_update(int_ex, e[..., 0], dt, limit), int_ex)
        q = np.where(keep, q_next, q)
        if progress is not None and k % 500 == 0:
            progress(k)
    # A diverged run's samples from its divergence on are not results: blank them.
    after = times.reshape((-1,) + (1,) * len(run_shape)) >= diverged_at
    for arr in out.values():
        arr[after] = np.nan
    return LoopResult(times, out, diverged_at)
