"""Linearisations of the plant, the error dynamics and every registered controller's loop.

Everything here is about small errors around perfect tracking of the reference by the *nominal*
loop (Δ = 0, d = 0; :func:`wmrctl.systems.stability.nominal`), the one operating point of
wmrctl's linearisations: it is the only point at which perfect tracking is an actual solution
of the loop, so a Jacobian there is the variational equation along a true trajectory (what Δ
and d do is a robustness question, for Monte Carlo and the sweeps). Points along the reference
are studied *frozen in time*: the reference's v_r, w_r are held at their values at that point.

* Plant (eq. 1): ``control.linearize`` of :func:`wmrctl.systems.blocks.continuous_plant_block`
  against :func:`wmrctl.core.plant.unicycle_jacobian`.
* Error dynamics (eq. 5) about e = 0, u = (v_r, w_r)::

      A = [[0, w_r, 0], [−w_r, 0, v_r], [0, 0, 0]],   B = [[−1, 0], [0, 0], [0, −1]],

  checked against a finite-difference linearisation of the *simulated* error map (the sampled
  plant step followed by eq. 4). The Kalman matrix ``[B, AB, A²B]`` has rank 3 unless
  v_r = w_r = 0, where e_y can no longer be influenced to first order (rank 2): the
  nonholonomic loss of linear controllability of a reference that stops.
* Controllers (:func:`controller_model`): each controller linearised about zero error is a
  :class:`~wmrctl.controllers.Linearization`, ``ζ_{k+1} = F ζ_k + G δe_k``,
  ``δu_k = H ζ_k + D δe_k``. A controller that declares an analytic one
  (``spec.analysis.linearization``) is studied with it; for any other the same matrices come from
  ``control.linearize`` of its python-control block (:func:`numeric_linearization`: the
  generated block of :func:`wmrctl.systems.blocks.controller_block`, which calls the same
  ``law``/``update`` as every engine), at the operating point
  (:func:`wmrctl.systems.stability.tracking_state`), with the pose and the controller's pose
  states mapped to error coordinates and the command sent fed back into the state update.
* Closed loops, continuous (frozen time): ``[[A + B D, B H], [G_c, F_c]]`` with the
  controller's ``F_c, G_c`` (or (F − I)/dt, G/dt).
* Sampled data: the command is held over dt (zero-order hold), so
  ``e_{k+1} = A_d e_k + B_d δu_k`` with ``[A_d, B_d] = expm([[A, B], [0, 0]]·dt)``, closed with
  the discrete controller model: Φ = ``[[A_d + B_d D, B_d H], [G, F]]``. Its spectral radius ρ
  decides local stability at that point (ρ < 1). The one linearisation of the sampled loop
  itself, :func:`wmrctl.systems.stability.sampled_error_map` (``control.linearize`` of the
  python-control closed loop, the map behind the ``unstable`` run status), checks this model at
  the same operating point.

No function here knows a controller by name: they take any registered one.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pandas as pd
from scipy.optimize import brentq

from ..controllers import params as P
from ..controllers.guarded import guard
from ..controllers.spec import Linearization
from ..core.plant import unicycle_jacobian, unicycle_step
from ..core.posture import SIGNALS as ERROR_SIGNALS
from ..core.posture import posture_error
from ..core.trajectory import make_reference
from ..registry import get_controller
from ..scenario.schema import NoDesignError
from ..systems import blocks
from ..systems import stability as S
from ..systems.compat import jacobians
from ..systems.stability import nominal  # noqa: F401  (part of this module's API)


def reference_of(scenario, horizon=None):
    """The scenario's reference, with its heading table over ``horizon`` (default: duration)."""
    return make_reference(scenario.reference, horizon or scenario.simulation.duration)


# --------------------------------------------------------------------------------------------
# Study 1: the plant


def plant_linearization(scenario, times):
    """``control.linearize`` of the continuous plant vs the analytic Jacobian of eq. (1).

    The plant is linearised on the reference pose with the reference velocities as input, at
    the scenario's Δ, with the disturbance as a further input (its input matrix is I).

    Parameters
    ----------
    scenario : Scenario
    times : array_like
        Points along the reference [s].

    Returns
    -------
    pandas.DataFrame
        One row per time: ``time, x, y, theta, v, w`` and the largest absolute differences
        ``max_abs_dA`` (∂q̇/∂q), ``max_abs_dB`` (∂q̇/∂u), ``max_abs_dBd`` (∂q̇/∂d against I).
    """
    params = P.common_params(scenario)
    sys = blocks.continuous_plant_block(params)
    ref = reference_of(scenario)(np.asarray(times, dtype=float))
    rows = []
    for t, x, y, th, v, w in zip(
        np.atleast_1d(times), ref.x, ref.y, ref.theta, ref.v, ref.w, strict=True
    ):
        q, u = np.array([x, y, th]), np.array([v, w])
        lin = ct.linearize(sys, q, np.concatenate([u, np.zeros(3)]), t=float(t))
        A, B = unicycle_jacobian(q, u, params["plant_uncertainty"])
        rows.append(
            {
                "time": float(t), "x": x, "y": y, "theta": th, "v": v, "w": w,
                "max_abs_dA": float(np.max(np.abs(lin.A - A))),
                "max_abs_dB": float(np.max(np.abs(lin.B[:, :2] - B))),
                "max_abs_dBd": float(np.max(np.abs(lin.B[:, 2:] - np.eye(3)))),
            }
        )  # fmt: skip
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# Study 2: the error dynamics


def error_jacobians(v_ref, w_ref):
    """A(t), B(t) of eq. (5) linearised about e = 0, u = (v_r, w_r) (module docstring).

    Returns
    -------
    A : numpy.ndarray, shape (..., 3, 3)
    B : numpy.ndarray, shape (..., 3, 2)
    """
    v_ref, w_ref = np.broadcast_arrays(np.asarray(v_ref, float), np.asarray(w_ref, float))
    A = np.zeros(v_ref.shape + (3, 3))
    A[..., 0, 1] = w_ref
    A[..., 1, 0] = -w_ref
    A[..., 1, 2] = v_ref
    B = np.zeros(v_ref.shape + (3, 2))
    B[..., 0, 0] = -1.0
    B[..., 2, 1] = -1.0
    return A, B


def pose_from_error(q_ref, e):
    """The robot pose whose posture error (eq. 4) from ``q_ref`` is ``e`` (eq. 4 inverted)."""
    q_ref, e = np.asarray(q_ref, float), np.asarray(e, float)
    theta = q_ref[..., 2] - e[..., 2]
    c, s = np.cos(theta), np.sin(theta)
    x = q_ref[..., 0] - (c * e[..., 0] - s * e[..., 1])
    y = q_ref[..., 1] - (s * e[..., 0] + c * e[..., 1])
    return np.stack([x, y, theta], axis=-1)


def error_map_jacobians(reference, t, h=1e-3, delta=1e-6, substeps=4):
    """A(t), B(t) by finite differences of the simulated error map, about e = 0.

    The map takes the error e and the command u at t, builds the robot pose (eq. 4 inverted),
    advances it with the sampled plant (:func:`wmrctl.core.plant.unicycle_step`, nominal) over
    +h and −h, and takes the posture error to the reference at t ± h. Central differences in e
    and u (step ``delta``) and in time give ``(J(+h) − J(−h)) / 2h = A + O(h²)``, except at
    an instant where the reference starts or stops: its acceleration jumps there, and the
    difference is first-order accurate only (an error ~h·|jump|).

    Returns
    -------
    A, B : numpy.ndarray, shapes (3, 3) and (3, 2)
    """
    r0 = reference(t)
    q_ref = np.array([r0.x, r0.y, r0.theta], dtype=float)
    u0 = np.array([r0.v, r0.w], dtype=float)

    def error_after(e, u, step):
        q = pose_from_error(q_ref, e)
        q1 = unicycle_step(t, q, u, step, 0.0, None, substeps)
        r1 = reference(t + step)
        return posture_error(np.array([r1.x, r1.y, r1.theta], dtype=float), q1)

    def jac(step):
        cols_e, cols_u = [], []
        for j in range(3):
            d = np.zeros(3)
            d[j] = delta
            cols_e.append((error_after(d, u0, step) - error_after(-d, u0, step)) / (2 * delta))
        for j in range(2):
            d = np.zeros(2)
            d[j] = delta
            zero = np.zeros(3)
            du = error_after(zero, u0 + d, step) - error_after(zero, u0 - d, step)
            cols_u.append(du / (2 * delta))
        return np.stack(cols_e, axis=-1), np.stack(cols_u, axis=-1)

    (ep, up), (em, um) = jac(h), jac(-h)
    return (ep - em) / (2 * h), (up - um) / (2 * h)


def controllability(A, B):
    """Kalman controllability of (A, B): rank, singular values, least controllable direction.

    Parameters
    ----------
    A : array_like, shape (..., n, n)
    B : array_like, shape (..., n, m)

    Returns
    -------
    rank : numpy.ndarray of int, shape (...)
        ``numpy.linalg.matrix_rank`` of ``[B, AB, …, A^{n−1}B]`` (its default tolerance).
    sv : numpy.ndarray, shape (..., n)
        Its singular values, largest first.
    direction : numpy.ndarray, shape (..., n)
        The left singular vector of the smallest singular value: the error direction that the
        input reaches least (exactly not at all where the rank drops).
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    n = A.shape[-1]
    blocks_ = [B]
    for _ in range(n - 1):
        blocks_.append(A @ blocks_[-1])
    W = np.concatenate(blocks_, axis=-1)
    U, sv, _ = np.linalg.svd(W)
    rank = np.linalg.matrix_rank(W)
    direction = U[..., :, -1]
    # Sign convention (largest component positive), so that directions compare along a path.
    big = np.take_along_axis(direction, np.argmax(np.abs(direction), -1)[..., None], -1)
    return rank, sv, np.where(big < 0, -direction, direction)


def error_dynamics_table(reference, times, label, substeps=4, fd_every=1):
    """A(t), B(t), their finite-difference check and the controllability along a reference.

    Parameters
    ----------
    reference : wmrctl.core.trajectory.Reference
    times : array_like
        Points [s].
    label : str
        Name of the reference (a column of the table).
    fd_every : int
        Check every n-th point against :func:`error_map_jacobians` (others get NaN).

    Returns
    -------
    pandas.DataFrame
        ``reference, time, v_ref, w_ref, A_01, A_10, A_12`` (the non-zero entries of A; B is
        constant), ``fd_max_abs_dA, fd_max_abs_dB``, ``rank``, ``sv_1..sv_3`` and the least
        controllable direction ``dir_e_x, dir_e_y, dir_e_theta``.
    """
    times = np.asarray(times, dtype=float)
    r = reference(times)
    A, B = error_jacobians(r.v, r.w)
    rank, sv, direction = controllability(A, B)
    fd_a = np.full(times.size, np.nan)
    fd_b = np.full(times.size, np.nan)
    for k in range(0, times.size, max(1, int(fd_every))):
        A_fd, B_fd = error_map_jacobians(reference, times[k], substeps=substeps)
        fd_a[k] = np.max(np.abs(A_fd - A[k]))
        fd_b[k] = np.max(np.abs(B_fd - B[k]))
    return pd.DataFrame(
        {
            "reference": label, "time": times, "v_ref": r.v, "w_ref": r.w,
            "A_01": A[:, 0, 1], "A_10": A[:, 1, 0], "A_12": A[:, 1, 2],
            "fd_max_abs_dA": fd_a, "fd_max_abs_dB": fd_b, "rank": rank,
            "sv_1": sv[:, 0], "sv_2": sv[:, 1], "sv_3": sv[:, 2],
            "dir_e_x": direction[:, 0], "dir_e_y": direction[:, 1],
            "dir_e_theta": direction[:, 2],
        }
    )  # fmt: skip


# --------------------------------------------------------------------------------------------
# The controllers linearised about zero error


def _setup(spec, scenario, dt):
    """``spec``'s setup for ``scenario`` at sample time ``dt`` (the setup may depend on dt).

    Called as :meth:`~wmrctl.controllers.spec.Controller.make_setup` calls it in the engines: a
    plug-in's setup that cannot be built for these settings (ValueError, ArithmeticError) is
    one line ``setup failed at dt = ...``; any other failure of its code a
    :class:`~wmrctl.registry.UserCodeError` (:mod:`wmrctl.controllers.guarded`). A built-in's
    errors keep their meaning (e.g. :class:`NoDesignError`: a finding of the dt sweeps).
    """
    from ..controllers.guarded import is_signal, lets_through, user_failure
    from ..controllers.spec import Context
    from ..registry import PluginError

    sim = scenario.simulation
    reference = reference_of(scenario)
    config = scenario.controller_config(spec)
    try:
        return spec.setup(config, Context(float(dt), reference, sim.duration))
    except BaseException as exc:
        if is_signal(exc) or lets_through(exc, spec.setup):
            raise
        if isinstance(exc, ValueError | ArithmeticError):
            raise PluginError(
                f"controller {spec.name!r}: setup failed at dt = {float(dt):g} s: {exc}"
            ) from None
        what = f"setup (at dt = {float(dt):g} s)"
        raise user_failure(spec, what, exc, spec.setup, None) from None


def _gains(spec, scenario, params):
    merged = P.block_params(scenario, spec, params)
    return merged, spec.gains(merged)


def numeric_linearization(scenario, controller, t, dt=None, params=None, setup=None,
                          _block=None):  # fmt: skip
    """The controller linearised about zero error at time ``t`` by ``control.linearize``.

    ``control.linearize`` of the controller's generated python-control block
    (:func:`wmrctl.systems.blocks.controller_block`) at the operating point: posture error 0,
    the reference sample at t, the robot on the reference pose and the controller in its
    tracking state (:func:`wmrctl.systems.stability.tracking_state`), the command sent equal
    to the command (the actuator limits are inactive at perfect tracking of a reference within
    them). In error coordinates: the measured pose is q(δe) (eq. 4 inverted, δq = E⁻¹ δe) and
    each pose state triple of ``spec.analysis.pose_states`` is the posture error of the pose it
    holds with respect to the reference sample it tracks; the command sent enters the state update,
    so ``F = T₁ (A + B_u C) T₀⁻¹``, ``G = T₁ (B_e + B_u D)``, ``H = C T₀⁻¹``.

    Parameters
    ----------
    scenario : Scenario
    controller : str or Controller
    t : float
        Sample time [s] of the point.
    dt : float, optional
        Sample time [s] (default the scenario's).
    params : dict, optional
        Block-parameter overrides (gains).

    Returns
    -------
    wmrctl.controllers.Linearization
        Discrete-time, states named as the controller's (pose states as posture errors).
    """
    spec = get_controller(controller)
    dt = float(scenario.simulation.dt if dt is None else dt)
    sys, reference = _block or _numeric_block(spec, scenario, dt, params, setup)
    slots = S.pose_state_slots(spec)
    offsets = sorted({-1, 0} | {o + s for _, o in slots for s in (0, 1)})
    ref = dict(zip(offsets, reference(float(t) + dt * np.array(offsets)).stacked(), strict=True))
    r = ref[0]
    z0 = S.tracking_state(spec, scenario.controller_config(spec), ref[-1], r)
    u0 = np.concatenate([np.zeros(3), r, r[0:3], r[3:5]])
    # control.linearize's matrices bit for bit, without the StateSpace objects around them.
    lin_A, lin_B, lin_C, lin_D = jacobians(sys, z0, u0, t=float(t))
    n = len(spec.states)
    m = len(blocks.CONTROLLER_INPUTS)
    A = np.asarray(lin_A, float).reshape(n, n)
    B = np.asarray(lin_B, float).reshape(n, m)
    C = np.asarray(lin_C, float).reshape(2 + len(spec.signals), n)[0:2]
    Dfull = np.asarray(lin_D, float)[0:2]
    Q = np.linalg.inv(S.to_error_frame(r[2]))  # δq = Q δe at zero error
    D = Dfull[:, 0:3] + Dfull[:, 8:11] @ Q
    B_e = B[:, 0:3] + B[:, 8:11] @ Q
    B_u = B[:, 11:13]
    T0, T1 = np.eye(n), np.eye(n)
    for j, off in slots:
        T0[j : j + 3, j : j + 3] = S.to_error_frame(ref[off][2])
        T1[j : j + 3, j : j + 3] = S.to_error_frame(ref[off + 1][2])
    T0i = np.linalg.inv(T0)
    F = T1 @ (A + B_u @ C) @ T0i
    G = T1 @ (B_e + B_u @ D)
    H = C @ T0i
    return Linearization(D, H, F, G, tuple(spec.states))


def _numeric_block(spec, scenario, dt, params, setup):
    """The controller's block at ``dt`` and the reference it is linearised on, for
    :func:`numeric_linearization` (built once for all the points of a model: a block's output
    cache is keyed by t, x and u, so sharing it does not change a number)."""
    merged, _ = _gains(spec, scenario, params)
    setup = _setup(spec, scenario, dt) if setup is None else setup
    own = {k: merged[k] for k in spec.param_names}
    sys = blocks.controller_block(spec, own, setup, dt)
    return sys, reference_of(scenario, scenario.simulation.duration + 2 * dt)


def equilibrium_residual(scenario, controller, times, dt=None, params=None):
    """How far the command at perfect tracking is from the reference's velocities.

    At the operating point (robot on the reference pose, controller in its tracking state) one
    control step (:func:`wmrctl.controllers.step.control_step`) should command (v_r, w_r). For
    a law whose zero error is an equilibrium of the frozen-time loop the difference is only the
    reference's change within a sample, O(dt·|dv_r/dt|) (the paper's feed-forward sees it
    through its delayed velocity error); a law for which it is O(1) (e.g. a geometric law that
    cuts corners) has no trajectory at zero error, so its linearisation there is not a
    variational equation and its ρ is indicative only.

    Returns
    -------
    float
        Largest ``|u_cmd − (v_r, w_r)|`` [m/s or rad/s] over ``times``.
    """
    from ..controllers.step import control_step

    spec = get_controller(controller)
    dt = float(scenario.simulation.dt if dt is None else dt)
    _, g = _gains(spec, scenario, params)
    setup = _setup(spec, scenario, dt)
    config = scenario.controller_config(spec)
    reference = reference_of(scenario, scenario.simulation.duration + 2 * dt)
    worst = 0.0
    for t in np.atleast_1d(np.asarray(times, dtype=float)):
        r_prev, r = reference(float(t) + dt * np.array([-1.0, 0.0])).stacked()
        z = S.tracking_state(spec, config, r_prev, r)
        step = control_step(spec, float(t), r, r[0:3], z, g, setup, dt=dt)
        worst = max(worst, abs(float(step.v_cmd) - r[3]), abs(float(step.w_cmd) - r[4]))
    return worst


def _stack(lins):
    """One Linearization with a leading point axis from a list of them."""
    first = lins[0]
    return Linearization(
        *(np.stack([getattr(x, a) for x in lins]) for a in ("D", "H", "F", "G")),
        first.states,
        None if first.F_c is None else np.stack([x.F_c for x in lins]),
        None if first.G_c is None else np.stack([x.G_c for x in lins]),
    )


def has_analytic(controller):
    """True when the controller declares an analytic linearisation (``analysis.linearization``)."""
    return get_controller(controller).analysis.linearization is not None


def controller_model(scenario, controller, times, dt=None, params=None, numeric=False,
                     reference=None):  # fmt: skip
    """The controller linearised about zero error at the points ``times``, analytic or numeric.

    Parameters
    ----------
    scenario : Scenario
    controller : str or Controller
    times : array_like, shape (P,)
        Points along the reference [s].
    dt : float, optional
        Sample time [s] (default the scenario's).
    params : dict, optional
        Block-parameter overrides (gains).
    numeric : bool
        Use :func:`numeric_linearization` even if the controller has an analytic one (to check
        the two against each other).

    Returns
    -------
    wmrctl.controllers.Linearization
        Arrays with a leading axis of length P.
    """
    spec = get_controller(controller)
    dt = float(scenario.simulation.dt if dt is None else dt)
    times = np.atleast_1d(np.asarray(times, dtype=float))
    key = (spec.name, dt, times.tobytes(), bool(numeric), repr(sorted((params or {}).items())))
    hit = _MODEL_CACHE.get(key)
    # The cache holds the scenario and spec it was made for: a hit must be for these objects.
    if hit is not None and hit[0] is scenario and hit[1] is spec and reference is None:
        return hit[2]
    model = _controller_model(spec, scenario, times, dt, params, numeric, reference)
    if len(_MODEL_CACHE) >= _MODEL_CACHE_SIZE:
        _MODEL_CACHE.pop(next(iter(_MODEL_CACHE)))
    if reference is None:
        _MODEL_CACHE[key] = (scenario, spec, model)
    return model


# The dt sweeps ask for the same controller model once per gain factor; a numeric model costs
# one control.linearize per point, so the last few hundred are kept.
_MODEL_CACHE: dict = {}
_MODEL_CACHE_SIZE = 512


def _controller_model(spec, scenario, times, dt, params, numeric, reference):
    setup = _setup(spec, scenario, dt)
    if spec.analysis.linearization is not None and not numeric:
        reference = reference or reference_of(scenario)
        r = reference(times)
        v = np.broadcast_to(np.asarray(r.v, float), times.shape)
        w = np.broadcast_to(np.asarray(r.w, float), times.shape)
        _, g = _gains(spec, scenario, params)
        lin = guard(spec, "linearization", spec.analysis.linearization, g, setup, v, w)
        n = len(lin.states)
        shape = times.shape
        full = Linearization(
            np.broadcast_to(lin.D, shape + (2, 3)), np.broadcast_to(lin.H, shape + (2, n)),
            np.broadcast_to(lin.F, shape + (n, n)), np.broadcast_to(lin.G, shape + (n, 3)),
            tuple(lin.states),
            None if lin.F_c is None else np.broadcast_to(lin.F_c, shape + (n, n)),
            None if lin.G_c is None else np.broadcast_to(lin.G_c, shape + (n, 3)),
        )  # fmt: skip
        return full
    block = _numeric_block(spec, scenario, dt, params, setup)
    return _stack([numeric_linearization(scenario, spec, t, dt, params, setup, block)
                   for t in times])  # fmt: skip


def state_labels(controller, scenario=None):
    """States of the linearised error-space loop: e, then the controller's linear states."""
    spec = get_controller(controller)
    if spec.analysis.linearization is not None:
        from ..controllers.scenarios import load_scenario

        sc = scenario or load_scenario()
        states = controller_model(sc, spec, [0.0]).states
    else:
        states = spec.states
    return list(ERROR_SIGNALS) + list(states)


# --------------------------------------------------------------------------------------------
# Study 3: the closed loops, continuous time


def _close_continuous(A, B, lin, dt, gain_scale):
    n = lin.F.shape[-1]
    F_c = (lin.F - np.eye(n)) / dt if lin.F_c is None else lin.F_c
    G_c = lin.G / dt if lin.G_c is None else lin.G_c
    M = np.zeros(A.shape[:-2] + (3 + n, 3 + n))
    M[..., :3, :3] = A + B @ (gain_scale * lin.D)
    M[..., :3, 3:] = B @ (gain_scale * lin.H)
    M[..., 3:, :3] = G_c
    M[..., 3:, 3:] = F_c
    return M


def closed_loop_matrix(scenario, controller, times, gain_scale=1.0, reference=None,
                       numeric=False, model=None):  # fmt: skip
    """Continuous frozen-time closed-loop matrix about zero error at the points ``times``.

    ``[[A + B D, B H], [G_c, F_c]]`` with eq. (5)'s A, B at (v_r(t), w_r(t)) and the
    controller's model (:func:`controller_model`); ``gain_scale`` multiplies D and H.

    Returns
    -------
    numpy.ndarray, shape (P, 3 + n_z, 3 + n_z)
    """
    reference = reference or reference_of(scenario)
    times = np.atleast_1d(np.asarray(times, dtype=float))
    r = reference(times)
    A, B = error_jacobians(np.broadcast_to(r.v, times.shape), np.broadcast_to(r.w, times.shape))
    lin = model or controller_model(scenario, controller, times, numeric=numeric)
    return _close_continuous(A, B, lin, scenario.simulation.dt, gain_scale)


def modes(eigenvalues):
    """Natural frequency ω_n = |λ| [rad/s] and damping ratio ζ = −Re λ / |λ| of eigenvalues.

    A zero eigenvalue gets ω_n = 0 and ζ = NaN (no oscillation to damp).
    """
    lam = np.asarray(eigenvalues)
    wn = np.abs(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(wn > 0, -lam.real / np.where(wn > 0, wn, 1.0), np.nan)
    return wn, zeta


def sorted_eigenvalues(M):
    """Eigenvalues of a stack of matrices, each row sorted by real part, then imaginary part."""
    lam = np.linalg.eigvals(M)
    order = np.lexsort((lam.imag, lam.real), axis=-1)
    return np.take_along_axis(lam, order, axis=-1)


def expm_batch(M):
    """Matrix exponential of a stack of small matrices, vectorised over the stack.

    Scaling and squaring with a degree-16 Taylor polynomial: the stack is scaled by 2^-s so
    that every matrix has ∞-norm ≤ 1/2 (truncation error < 1e-20 relative), and the result
    squared s times. ``scipy.linalg.expm`` loops over a stack in Python, which for the
    thousands of 5×5 and 6×6 matrices of a dt sweep costs seconds; this is a few batched
    matrix products (a test checks it against scipy).
    """
    M = np.asarray(M, dtype=float)
    norm = float(np.max(np.abs(M).sum(axis=-1))) if M.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = M / 2.0**s
    E = np.broadcast_to(np.eye(M.shape[-1]), M.shape).copy()
    term = E.copy()
    for k in range(1, 17):
        term = term @ X / k
        E += term
    for _ in range(s):
        E = E @ E
    return E


def zoh(A, B, dt):
    """Zero-order-hold discretisation: ``A_d = e^{A dt}``, ``B_d = ∫_0^dt e^{A s} ds B``.

    Broadcasts over leading axes of ``A``, ``B`` and ``dt`` (a scalar, or an array whose shape
    leads the matrices' stack shape).
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    dt = np.asarray(dt, dtype=float)
    n, m = A.shape[-1], B.shape[-1]
    shape = np.broadcast_shapes(A.shape[:-2], B.shape[:-2])
    M = np.zeros(shape + (n + m, n + m))
    M[..., :n, :n] = A
    M[..., :n, n:] = B
    E = expm_batch(M * dt.reshape(dt.shape + (1,) * (len(shape) + 2)))
    return E[..., :n, :n], E[..., :n, n:]


# --------------------------------------------------------------------------------------------
# Study 4: sampled data


def _close_sampled(Ad, Bd, lin, gain_scale):
    n = lin.F.shape[-1]
    shape = np.broadcast_shapes(Ad.shape[:-2], lin.D.shape[:-2])
    Phi = np.zeros(shape + (3 + n, 3 + n))
    Phi[..., :3, :3] = Ad + Bd @ (gain_scale * lin.D)
    Phi[..., :3, 3:] = Bd @ (gain_scale * lin.H)
    Phi[..., 3:, :3] = lin.G
    Phi[..., 3:, 3:] = lin.F
    return Phi


def sampled_closed_loop(scenario, controller, times, dt, gain_scale=1.0, reference=None,
                        numeric=False):  # fmt: skip
    """Discrete closed-loop matrix Φ of the sampled loop about zero error (module docstring).

    Parameters
    ----------
    times : array_like, shape (P,)
        Points along the reference [s].
    dt : float or array_like, shape (D,)
        Sample time(s) [s]; an array adds a leading axis. The controller model is re-made at
        each dt (a discrete controller's matrices depend on it).
    gain_scale : float
        Factor on the linearised controller's output, δu = g (D δe + H ζ).

    Returns
    -------
    numpy.ndarray, shape ([D,] P, 3 + n_z, 3 + n_z)
        NaN at a dt where the controller has no design
        (:class:`~wmrctl.scenario.schema.NoDesignError`, e.g. no stabilising LQR): a finding
        about that dt (:func:`design_failures` says what), whose ρ is NaN.
    """
    reference = reference or reference_of(scenario)
    times = np.atleast_1d(np.asarray(times, dtype=float))
    r = reference(times)
    A, B = error_jacobians(np.broadcast_to(r.v, times.shape), np.broadcast_to(r.w, times.shape))
    out = []
    for step in np.atleast_1d(np.asarray(dt, dtype=float)):
        Ad, Bd = zoh(A, B, step)
        try:
            lin = controller_model(scenario, controller, times, step, numeric=numeric)
        except NoDesignError:
            out.append(None)
            continue
        out.append(_close_sampled(Ad, Bd, lin, gain_scale))
    shape = next((x.shape for x in out if x is not None), None)
    if shape is None:
        # No design at any of these dt: the size of the loop is the controller's own states'.
        n = 3 + len(get_controller(controller).states)
        shape = times.shape + (n, n)
    out = [np.full(shape, np.nan) if x is None else x for x in out]
    return np.stack(out) if np.ndim(dt) else out[0]


def design_failures(scenario, controller, times, dt, numeric=False):
    """The sample times of ``dt`` at which the controller has no design, and why.

    Returns
    -------
    dict
        ``{dt: message}`` of each dt at which building the controller model at the points
        ``times`` raises :class:`~wmrctl.scenario.schema.NoDesignError` (e.g. "no stabilising
        LQR at dt = 10 s: ..."); empty if it exists everywhere.
    """
    times = np.atleast_1d(np.asarray(times, dtype=float))
    found = {}
    for step in np.atleast_1d(np.asarray(dt, dtype=float)):
        try:
            controller_model(scenario, controller, times, step, numeric=numeric)
        except NoDesignError as exc:
            found[float(step)] = str(exc)
    return found


def spectral_radius(M):
    """Largest eigenvalue magnitude of each matrix of a stack.

    NaN for a matrix with a NaN entry (no design at that dt, :func:`sampled_closed_loop`), inf
    for one that overflowed.
    """
    M = np.asarray(M, dtype=float)
    finite = np.isfinite(M).all(axis=(-2, -1))
    if finite.all():
        return np.max(np.abs(np.linalg.eigvals(M)), axis=-1)
    out = np.where(np.isnan(M).any(axis=(-2, -1)), np.nan, np.inf)
    if finite.any():
        out[finite] = np.max(np.abs(np.linalg.eigvals(M[finite])), axis=-1)
    return out


def rho_along(scenario, controller, times, dt, gain_scale=1.0, reference=None, numeric=False):
    """Spectral radius of the sampled loop's ZOH model at each point ``times`` of the reference.

    ``dt`` may be an array (D,): the result is then (D, len(times)).
    """
    Phi = sampled_closed_loop(scenario, controller, times, dt, gain_scale, reference, numeric)
    return spectral_radius(Phi)


def stability_boundary(scenario, controller, times, dt_grid, gain_scale=1.0, reference=None):
    """The sample time beyond which the sampled loop loses local stability somewhere.

    ``ρ_max(dt) = max over times of ρ`` is evaluated on ``dt_grid`` (ascending); the first
    crossing of 1 is refined with Brent's method to a relative 1e-9.

    Returns
    -------
    dt_star : float
        NaN if ρ_max stays below 1 on the grid (or is above 1 at its start, or has no value
        below 1 before the crossing): no boundary found up to ``dt_grid[-1]``.
    rho_max : numpy.ndarray
        ρ_max on ``dt_grid``; NaN at a dt where the controller has no design (e.g. no
        stabilising LQR: :func:`design_failures`), which is neither side of the boundary.
    """
    reference = reference or reference_of(scenario)
    grid = np.asarray(dt_grid, dtype=float)
    rho = np.max(rho_along(scenario, controller, times, grid, gain_scale, reference), axis=-1)
    above = np.flatnonzero(rho > 1.0)
    if above.size == 0 or above[0] == 0:
        return float("nan"), rho
    # The bracket's lower end: the last dt before the crossing with a design (ρ < 1 there).
    below = np.flatnonzero(rho[: above[0]] <= 1.0)
    if below.size == 0:
        return float("nan"), rho

    def excess(dt):
        rho_dt = float(np.max(rho_along(scenario, controller, times, dt, gain_scale, reference)))
        if np.isnan(rho_dt):
            raise NoDesignError("no design inside the bracket", dt)
        return rho_dt - 1.0

    lo, hi = grid[below[-1]], grid[above[0]]
    try:
        return float(brentq(excess, lo, hi, xtol=1e-12, rtol=1e-9)), rho
    except NoDesignError:
        # A dt without a design inside the bracket: the crossing is not a boundary of ρ alone.
        return float("nan"), rho


def loop_error_map(scenario, controller, t, loop=None):
    """:func:`wmrctl.systems.stability.sampled_error_map` at the sample nearest time ``t``."""
    k = int(round(t / scenario.simulation.dt))
    return S.sampled_error_map(nominal(scenario), controller, k, loop=loop)


def match_eigenvalues(small, big):
    """Largest distance from each eigenvalue of ``small`` to the nearest one of ``big``."""
    lam_s, lam_b = np.linalg.eigvals(small), np.linalg.eigvals(big)
    if lam_s.size == 0:
        return 0.0
    return float(np.max(np.min(np.abs(lam_s[:, None] - lam_b[None, :]), axis=1)))
