"""Linear time-varying MPC on the sampled posture-error model, registered as "mpc".

The standard constrained opponent for kinematic tracking: F. Kühne, W. F. Lages, J. M. G. da
Silva, "Model predictive control of a mobile robot using linearization", Proc. Mechatronics and
Robotics, 2004; G. Klančar et al., *Wheeled Mobile Robotics*, 2017, §3.3 (predictive control).

Model
-----
The error model of ``lqr`` (:func:`wmrctl.controllers.lqr.zoh`, the one place it lives): with
the command ``v = v_r cos e_θ + δv``, ``w = w_r + δw``, the ZOH discretisation over the MPC
sample ``h`` gives ``e_{j+1} = A_j e_j + B_j δu_j``, ``(A_j, B_j) = zoh(v_r(t + j h),
w_r(t + j h), h)``: linearised along the reference over the horizon (the reference function of
``setup``, :class:`~wmrctl.controllers.spec.Context`, gives it at the future times).

The QP (condensed, dense)
-------------------------
Decision: the feedback increments ``U = (δu_0, ..., δu_{N−1})`` (2N variables). Cost::

    Σ_{j=1..N} e_jᵀ Q e_j  +  Σ_{j=0..N−1} δu_jᵀ R δu_j  +  Σ_{j=0..N−1} Δ_jᵀ S Δ_j,

``Δ_j = δu_j − δu_{j−1}`` (``δu_{−1}`` the increment applied before; ``S = diag(r_rate)``,
default 0). With ``E = Φ e_0 + Γ U`` it is ``½ Uᵀ H U + fᵀ U`` + const with
``H = 2 (Γᵀ Q̄ Γ + R̄ + Dᵀ S̄ D)``, ``f = 2 (Γᵀ Q̄ Φ e_0 − Dᵀ S̄ d_0)``. Constraints: the
``[robot]`` limits on the command, ``|v_ff,j + δv_j| <= v_max``, ``|w_r,j + δw_j| <= w_max``
(``v_ff,0 = v_r cos e_θ`` now, ``v_ff,j = v_r,j`` ahead): box constraints on U, never empty,
so the optimiser, not the limiter, keeps the command feasible. Between solves the increment is
held (``sample`` rounded to a whole number of simulation samples, at least one) and the
feed-forward follows the reference at every dt (a held *command* would leave a perfect tracker
as soon as v_r changes).

Solver
------
DAQP (D. Arnström, A. Bemporad, D. Axehill, "A dual active-set solver for embedded quadratic
programming using recursive LDLᵀ updates", IEEE TAC 67(8), 2022), chosen by measurement
(``benchmarks/bench_mpc_solvers.py``, ``reports/benchmarks.md``): an active-set method gives
the optimum of its active set to rounding, so every engine gets the same command to 1e-10,
and it is warm-started by the previous solve's active set, shifted one step (kept per run in
the setup: it changes the iterations, not the answer). A solve that DAQP does not report
optimal (iteration limit, numerical failure) gives a NaN command and the signal
``solve_failed`` = DAQP's exit flag (0 when optimal): the run stops with the status
``solve_failed`` (:data:`wmrctl.engines.checks.SOLVE_FAILED`), never a silent zero command.

Linearisation
-------------
About zero error with inactive constraints the QP's first move is the finite-horizon LQR gain of
the same weights (the Riccati recursion ``P_N = Q``, ``P_j = Q + A_jᵀ P_{j+1} (A_j − B_j
K_j)``): :func:`finite_horizon_gain`, given to the studies analytically (reference held constant
over the horizon, the studies' frozen (v_r, w_r); with ``sample`` > dt the hold is not in it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..scenario.schema import Pair, Section, Triple, between, ge, key, le
from .lqr import zoh
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

WEIGHTS = ("q_x", "q_y", "q_theta", "r_v", "r_w", "r_rate_v", "r_rate_w")
#: DAQP's exit flags (``daqp.solve``'s third value): 1 optimal, the others failures.
DAQP_FLAGS = {
    1: "optimal",
    2: "soft optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "not convex",
    -6: "initially overdetermined",
}

_WEIGHT_RANGE = between(1e-6, 1e6)


@dataclass(frozen=True)
class MpcConfig(Section):
    """LTV-MPC on the ZOH error model: box-constrained QP in the feedback increments (DAQP)."""

    q: Triple = key(
        (1.0, 10.0, 1.0),
        "1/m^2, 1/m^2, 1/rad^2",
        "state weights Q = diag(q) on [e_x, e_y, e_theta] (per MPC sample, terminal too)",
        _WEIGHT_RANGE,
        components=("x", "y", "theta"),
    )
    r: Pair = key(
        (1.0, 1.0),
        "s^2/m^2, s^2/rad^2",
        "input weights R = diag(r) on [dv, dw] (per MPC sample)",
        _WEIGHT_RANGE,
        components=("v", "w"),
    )
    r_rate: Pair = key(
        (0.0, 0.0),
        "s^2/m^2, s^2/rad^2",
        "input-rate weights S = diag(r_rate) on the change of [dv, dw] between MPC samples",
        between(0.0, 1e6),
        components=("v", "w"),
    )
    horizon: int = key(
        15, "", "prediction horizon N (MPC samples; 2N decision variables)", between(1, 100),
        per_run=False,
    )  # fmt: skip
    sample: float = key(
        0.1,
        "s",
        "MPC sample h, rounded to a whole number (>= 1) of [simulation] dt (0: dt); the increment "
        "is held between solves",
        ge(0),
        # At most 60 s: a longer sample is no tracking controller, and its ZOH model overflows
        # (1e300 s raised OverflowError instead of a one-line error).
        le(60.0),
        per_run=False,
    )
    tolerance: float = key(
        1e-9,
        "m/s, rad/s",
        "DAQP primal feasibility tolerance (on the bounds of dv, dw)",
        between(1e-14, 1e-3),
        per_run=False,
    )
    warm_start: bool = key(
        True, "", "start each solve from the previous one's active set, shifted one sample",
        per_run=False,
    )  # fmt: skip
    iter_limit: int = key(
        1000, "", "DAQP iteration limit per solve (beyond: status solve_failed)", between(1, 1e6),
        per_run=False,
    )  # fmt: skip


def prediction(A, B):
    """Condensed prediction ``E = Φ e_0 + Γ U`` of ``e_{j+1} = A_j e_j + B_j δu_j``.

    Row block by row block: ``[Φ_{j+1} Γ_{j+1}] = A_j [Φ_j Γ_j] + [0 … B_j … 0]`` (N small
    matrix products instead of N² block products).

    Parameters
    ----------
    A : numpy.ndarray, shape (N, 3, 3)
    B : numpy.ndarray, shape (N, 3, 2)

    Returns
    -------
    Phi : numpy.ndarray, shape (3N, 3)
        Rows ``3(j−1)..3j`` give e_j, j = 1..N.
    Gamma : numpy.ndarray, shape (3N, 2N)
    """
    n = A.shape[0]
    out = np.zeros((n, 3, 3 + 2 * n))
    row = np.zeros((3, 3 + 2 * n))
    row[:, :3] = np.eye(3)
    for j in range(n):
        row = A[j] @ row
        row[:, 3 + 2 * j : 5 + 2 * j] += B[j]
        out[j] = row
    out = out.reshape(3 * n, 3 + 2 * n)
    return out[:, :3], out[:, 3:]


class MpcProblem:
    """The MPC's QP for one horizon of reference samples: ``½ Uᵀ H U + fᵀ U``, box bounds.

    Parameters
    ----------
    horizon : int
        N, the number of MPC samples predicted.
    sample : float
        The MPC sample h [s].
    q, r : sequence of float
        Diagonals of Q (3) and R (2).
    r_rate : float or sequence of float
        Diagonal of S (2; a scalar for both).
    """

    def __init__(self, horizon, sample, q, r, r_rate=0.0):
        self.n = int(horizon)
        self.h = float(sample)
        self.q = np.asarray(q, dtype=float)
        self.r = np.asarray(r, dtype=float)
        self.s = np.broadcast_to(np.asarray(r_rate, dtype=float), (2,))
        n = self.n
        self._qbar = np.tile(self.q, n)
        # R̄ + Dᵀ S̄ D does not depend on the reference: once. D is the rate term's difference
        # matrix (Δ = D U − d_0, d_0 = [δu_{−1}, 0, ...]).
        D = np.eye(2 * n) - np.eye(2 * n, k=-2)
        self._fixed = np.diag(np.tile(self.r, n)) + (D.T * np.tile(self.s, n)) @ D
        # −2 Dᵀ S̄ d_0: only d_0's first block is non-zero.
        self._G = np.zeros((2 * n, 2))
        self._G[:2] = -2.0 * np.diag(self.s)

    def matrices(self, v_ref, w_ref):
        """``(H, F, G)`` with ``f = F e_0 + G δu_{−1}``, for the reference ahead (N,) each."""
        return self.condensed(*prediction(*zoh(v_ref, w_ref, self.h)))

    def condensed(self, Phi, Gamma):
        """:meth:`matrices` from the prediction ``(Φ, Γ)`` of the reference ahead.

        The prediction depends on the reference only, not on the weights: a batch whose runs
        have other weights (a tuner's generation) computes it once per solve, not per weight.
        """
        GtQ = Gamma.T * self._qbar
        H = 2.0 * (GtQ @ Gamma + self._fixed)
        H = 0.5 * (H + H.T)
        return H, 2.0 * GtQ @ Phi, self._G

    def qp(self, v_ref, w_ref, e0, du_prev, v_max, w_max, cos_e_theta):
        """The QP ``(H, f, lb, ub)`` of one run at error ``e0`` (3,).

        ``v_max``, ``w_max`` the limits (inf: none); ``cos_e_theta`` the first sample's
        feed-forward factor (``v_ff,0 = v_r,0 cos e_θ``).
        """
        H, F, G = self.matrices(v_ref, w_ref)
        f = F @ e0 + G @ du_prev
        lb, ub = bounds(v_ref, w_ref, v_max, w_max, cos_e_theta)
        return H, f, lb, ub


def bounds(v_ref, w_ref, v_max, w_max, cos_e_theta):
    """Box ``lb <= U <= ub`` of the limits on ``v = v_ff + δv``, ``w = w_r + δw``, (..., 2N)."""
    v_ref = np.asarray(v_ref, dtype=float)
    cos_e_theta = np.asarray(cos_e_theta, dtype=float)
    v_ff = np.broadcast_to(v_ref, cos_e_theta.shape + v_ref.shape).copy()
    v_ff[..., 0] = v_ref[0] * cos_e_theta
    w_ff = np.broadcast_to(np.asarray(w_ref, dtype=float), v_ff.shape)
    lb = np.stack([-v_max - v_ff, -w_max - w_ff], axis=-1).reshape(v_ff.shape[:-1] + (-1,))
    ub = np.stack([v_max - v_ff, w_max - w_ff], axis=-1).reshape(lb.shape)
    return lb, ub


def solve_daqp(H, f, lb, ub, sense, tolerance, iter_limit):
    """One QP with DAQP: ``(x, flag, sense_out)``.

    ``sense`` is the warm start (DAQP's active set: 1 at the upper, 3 at the lower bound, 0
    free); ``sense_out`` the active set of the optimum, read from the signs of its multipliers.
    """
    import daqp

    x, _, flag, info = daqp.solve(
        H, f, _NO_ROWS[f.size], ub, lb, sense, primal_tol=tolerance, iter_limit=int(iter_limit)
    )
    lam = info["lam"]
    return np.asarray(x, dtype=float), int(flag), (lam > 0) * np.int32(1) + (lam < 0) * np.int32(3)


class _NoRows(dict):
    """``(0, n)`` constraint matrices, one per size: DAQP reads ``ub``, ``lb`` as bounds."""

    def __missing__(self, n):
        self[n] = np.zeros((0, n))
        return self[n]


_NO_ROWS = _NoRows()


def shifted(sense):
    """The active set of the next solve's warm start: one MPC sample on, the last repeated."""
    out = np.empty_like(sense)
    out[..., :-2] = sense[..., 2:]
    out[..., -2:] = sense[..., -2:]
    return out


class MpcSetup:
    """The run's fixed settings, the warm starts and the solve timing.

    Attributes
    ----------
    solves : int
        Number of QPs solved (every run of a batch counts).
    solve_time : float
        Their total wall time [s] (the QP assembly and DAQP, from Python); ``timing()`` gives
        the time per solve.
    """

    def __init__(self, config, context):
        self.dt = float(context.dt)
        # A whole number of simulation samples (at least one): the nearest to ``sample``, so
        # that a study sweeping dt (the stability map) never meets an impossible hold.
        hold = max(1, round((float(config.sample) or self.dt) / self.dt))
        self.hold = int(hold)
        self.h = hold * self.dt
        self.n = int(config.horizon)
        self.tolerance = float(config.tolerance)
        self.iter_limit = int(config.iter_limit)
        self.warm_start = bool(config.warm_start)
        self.reference = context.reference
        v_max, w_max = getattr(context, "v_max", None), getattr(context, "w_max", None)
        self.v_max = np.inf if v_max is None else float(v_max)
        self.w_max = np.inf if w_max is None else float(w_max)
        self._problems = {}
        self._warm = {}
        self.solves = 0
        self.solve_time = 0.0

    def problem(self, weights):
        """The :class:`MpcProblem` of one weight set ``(q_x, q_y, q_theta, r_v, r_w, s_v, s_w)``."""
        key_ = tuple(float(w) for w in weights)
        if key_ not in self._problems:
            self._problems[key_] = MpcProblem(self.n, self.h, key_[:3], key_[3:5], key_[5:])
        return self._problems[key_]

    def ahead(self, t, v_r, w_r):
        """The reference's ``(v_r, w_r)`` at ``t + j h``, j = 0..N−1 (j = 0: the step's)."""
        if self.n == 1:
            return np.array([float(v_r)]), np.array([float(w_r)])
        ref = self.reference(t + self.h * np.arange(1, self.n))
        v = np.r_[float(v_r), np.asarray(ref.v, dtype=float).reshape(-1)]
        w = np.r_[float(w_r), np.asarray(ref.w, dtype=float).reshape(-1)]
        return v, w

    def timing(self):
        """``{"solves": int, "us_per_solve": float}``: the QPs solved so far and their mean cost."""
        per = self.solve_time / self.solves * 1e6 if self.solves else float("nan")
        return {"solves": self.solves, "us_per_solve": per}

    def solve(self, t, v_r, w_r, error, du_prev, weights):
        """The first move ``δu_0`` of every run, shape (R, 2), and each solve's failure: 0 when
        optimal, else DAQP's exit flag (:data:`DAQP_FLAGS`; the move is then NaN)."""
        clock = time.perf_counter()
        v_ahead, w_ahead = self.ahead(t, v_r, w_r)
        runs = error.shape[0]
        lb, ub = bounds(v_ahead, w_ahead, self.v_max, self.w_max, np.cos(error[:, 2]))
        warm = self._warm.get(runs)
        if warm is None:
            warm = np.zeros((runs, 2 * self.n), dtype=np.int32)
        out = np.empty((runs, 2))
        failed = np.zeros(runs)
        cache = {}
        ahead = prediction(*zoh(v_ahead, w_ahead, self.h))  # the same for every weight set
        for i in range(runs):
            wkey = tuple(weights[i])
            if wkey not in cache:
                cache[wkey] = self.problem(wkey).condensed(*ahead)
            H, F, G = cache[wkey]
            f = F @ error[i] + G @ du_prev[i]
            start = warm[i] if self.warm_start else np.zeros(2 * self.n, dtype=np.int32)
            x, flag, sense = solve_daqp(H, f, lb[i], ub[i], start.copy(), self.tolerance,
                                        self.iter_limit)  # fmt: skip
            if flag == 1:
                out[i] = x[:2]
                warm[i] = shifted(sense)
            else:
                out[i] = np.nan
                failed[i] = flag
                warm[i] = 0
        self._warm[runs] = warm
        self.solves += runs
        self.solve_time += time.perf_counter() - clock
        return out, failed


def setup(config, context):
    """The horizon, the MPC sample and the limits (:class:`MpcSetup`)."""
    return MpcSetup(config, context)


def weights_of(g):
    """The weights of the gains ``g``, shape (R, 7) (R = 1 for scalar gains)."""
    values = [np.asarray(g[name], dtype=float) for name in WEIGHTS]
    return np.stack(np.broadcast_arrays(*values), axis=-1).reshape(-1, len(WEIGHTS))


def initial_state(q0, config):
    """No increment held and the first sample a solve: zeros (``hold_left`` = 0)."""
    return np.zeros(np.shape(q0)[:-1] + (3,))


def law(step):
    """Solve the QP at a solve sample (``hold_left`` = 0), else hold; feed-forward at every dt."""
    s, r = step.setup, step.reference
    state = step.state
    dv, dw, left = state["dv_held"], state["dw_held"], state["hold_left"]
    # A solve at hold_left = 0; < 0.5 so that a linearisation's perturbation does not skip it.
    due = left < 0.5
    failed = np.zeros(np.shape(left))
    if np.any(due):
        e = np.asarray(step.error, dtype=float)
        shape = np.broadcast_shapes(e.shape[:-1], np.shape(left))
        e2 = np.broadcast_to(e, shape + (3,)).reshape(-1, 3)
        held = np.stack(np.broadcast_arrays(dv, dw), axis=-1)
        held = np.broadcast_to(held, shape + (2,)).reshape(-1, 2)
        weights = np.broadcast_to(weights_of(step.gains), (e2.shape[0], len(WEIGHTS)))
        idx = np.flatnonzero(np.broadcast_to(due, shape))
        du = held.copy()
        bad = np.zeros(e2.shape[0])
        new, fail = s.solve(float(step.t), float(r.v), float(r.w), e2[idx], held[idx], weights[idx])
        du[idx], bad[idx] = new, fail
        dv, dw, failed = du[:, 0].reshape(shape), du[:, 1].reshape(shape), bad.reshape(shape)
    v = r.v * np.cos(step.e_theta) + dv
    w = r.w + dw
    return Command(v, w, {"dv": dv, "dw": dw, "solve_failed": failed})


def update(step, sent):
    """Keep the increment of a solve for ``hold`` samples: ``hold_left`` counts them down."""
    s = step.setup
    left = np.asarray(step.state["hold_left"], dtype=float)
    # A solve at hold_left = 0; < 0.5 so that a linearisation's perturbation does not skip it.
    due = left < 0.5
    dv = np.where(due, sent.logged["dv"], step.state["dv_held"])
    dw = np.where(due, sent.logged["dw"], step.state["dw_held"])
    new_left = np.where(due, s.hold - 1, left - 1)
    dv, dw, new_left = np.broadcast_arrays(dv, dw, new_left)
    return {"dv_held": dv, "dw_held": dw, "hold_left": new_left.astype(float)}


def finite_horizon_gain(A, B, q, r, horizon):
    """First gain ``K_0`` of the finite-horizon LQR, vectorised over a leading axis.

    Riccati recursion ``P_N = Q``, ``K_j = (R + B_jᵀ P_{j+1} B_j)⁻¹ B_jᵀ P_{j+1} A_j``,
    ``P_j = Q + A_jᵀ P_{j+1} (A_j − B_j K_j)``; ``A_j``, ``B_j`` given per step (time-varying)
    or once (held).

    Parameters
    ----------
    A : numpy.ndarray, shape (..., N, 3, 3) or (..., 3, 3)
    B : numpy.ndarray, shape (..., N, 3, 2) or (..., 3, 2)
    q, r : array_like, shape (3,), (2,)
    horizon : int

    Returns
    -------
    numpy.ndarray, shape (..., 2, 3)
        ``δu_0 = −K_0 e_0``.
    """
    Q, R = np.diag(np.asarray(q, float)), np.diag(np.asarray(r, float))
    varying = A.ndim >= 3 and A.shape[-3] == horizon and B.shape[-3] == horizon and horizon > 1
    P = np.broadcast_to(Q, A.shape[: -3 if varying else -2] + (3, 3))
    K = None
    for j in range(horizon - 1, -1, -1):
        Aj = A[..., j, :, :] if varying else A
        Bj = B[..., j, :, :] if varying else B
        BtP = np.swapaxes(Bj, -1, -2) @ P
        K = np.linalg.solve(R + BtP @ Bj, BtP @ Aj)
        P = Q + np.swapaxes(Aj, -1, -2) @ P @ (Aj - Bj @ K)
        P = 0.5 * (P + np.swapaxes(P, -1, -2))
    return K


def linearization(g, s, v_ref, w_ref):
    """``δu = −K_0(v_r, w_r) δe``: the finite-horizon LQR of the weights, reference held."""
    weights = weights_of(g)
    if weights.shape[0] != 1:
        raise ValueError("mpc linearization: one weight set (scalar gains) at a time")
    w = weights[0]
    if np.any(w[5:] != 0):
        raise ValueError(
            "mpc linearization: with r_rate > 0 the first move depends on the held increment "
            "(not a static gain); linearise with r_rate = 0"
        )
    v_ref, w_ref = np.broadcast_arrays(np.asarray(v_ref, float), np.asarray(w_ref, float))
    A, B = zoh(v_ref, w_ref, s.h)
    K = finite_horizon_gain(A, B, w[:3], w[3:5], s.n)
    return Linearization.static(-K)


_WEIGHT_DOC = (
    "; only the ratio of Q to R sets the QP's optimum (scaling all weights leaves it unchanged), "
    "so r_v stays fixed and the others span 1e-2..1e4 on a log scale"
)

#: The studies' remark on the MPC's linearisation (``AnalysisHooks.notes``).
_NOTES = {
    "closed_loop": (
        "The MPC's linearisation is the finite-horizon LQR gain of its weights (constraints "
        "inactive, the reference held over the horizon); with `sample` > dt the hold between "
        "solves is not in it."
    ),
}


CONTROLLER = Controller(
    name="mpc",
    config=MpcConfig,
    law=law,
    update=update,
    setup=setup,
    initial_state=initial_state,
    states=("dv_held", "dw_held", "hold_left"),
    signals=("dv", "dw", "solve_failed"),
    prefix="mpc",
    version="1",
    presentation=Presentation(
        label="LTV-MPC (DAQP)",
        style={"color": "tab:cyan", "linestyle": (0, (3, 1, 1, 1)), "linewidth": 1.5},
        citation=(
            "linear time-varying MPC on the ZOH error model of eq. (5), box constraints of the "
            "robot's limits, solved by DAQP; Kuhne, Lages & da Silva 2004; Klancar et al., "
            "Wheeled Mobile Robotics, 2017, sec. 3.3"
        ),
    ),
    tunables=(
        Tunable("q_x", "q", 1e-2, 1e4, True, "Q weight on e_x" + _WEIGHT_DOC, index=0),
        Tunable("q_y", "q", 1e-2, 1e4, True, "Q weight on e_y" + _WEIGHT_DOC, index=1),
        Tunable("q_theta", "q", 1e-2, 1e4, True, "Q weight on e_theta" + _WEIGHT_DOC, index=2),
        Tunable("r_w", "r", 1e-2, 1e4, True, "R weight on dw" + _WEIGHT_DOC, index=1),
    ),
    analysis=AnalysisHooks(
        linearization=linearization,
        tracking_state=None,
        notes=lambda g, s, v_ref, w_ref: _NOTES,
    ),
)
