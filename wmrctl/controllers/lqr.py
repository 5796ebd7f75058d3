"""LQR on the sampled posture-error dynamics, gain-scheduled per sample, registered as "lqr".

The design (python-control's :func:`control.dlqr`) follows the linear-quadratic tracking
controller of the textbooks, e.g. G. Klančar, A. Zdešar, S. Blažič, I. Škrjanc, *Wheeled
Mobile Robotics*, Butterworth-Heinemann, 2017, §3.3 (error model) and K. Ogata,
*Discrete-Time Control Systems*, 2nd ed., 1995, ch. 8 (discrete LQR).

Error model
-----------
Eq. (5) linearised about zero error and the reference command u_r = (v_r, w_r)
(:func:`wmrctl.analysis.linearize.error_jacobians`)::

    de/dt = A e + B δu,   A = [[0, w_r, 0], [−w_r, 0, v_r], [0, 0, 0]],
                          B = [[−1, 0], [0, 0], [0, −1]],

with the command ``v = v_r cos e_θ + δv``, ``w = w_r + δw`` (the feed-forward ``v_r cos e_θ``
cancels eq. (5)'s ``v_r cos e_θ`` exactly, so only ``w e_y`` and ``v_r sin e_θ`` are
linearised). The controller holds its command over a sample, so the design model is the
zero-order-hold discretisation over ``dt`` (:func:`zoh`, in closed form: the (e_x, e_y) block
of exp(A t) is a rotation by −w_r t) and the law is ``δu_k = −K_k e_k`` with
``K_k = dlqr(A_d(v_r, w_r), B_d(v_r, w_r), Q, R)``, ``Q = diag(q)``, ``R = diag(r)``.

Gain schedule: per sample, exact
--------------------------------
K is the exact discrete LQR gain at the reference's (v_r, w_r) of each sample. It is *not*
interpolated on a (v_r, w_r) grid: K changes steeply with w_r near w_r = 0 (the e_x–e_y
coupling switches on; e.g. the (v, e_y) entry goes from 0 to 0.8 m/s/m between w_r = 0 and
0.12 rad/s for the defaults), so bilinear interpolation on a 17 × 17 grid over the paper's
lemniscate is still off by 1 % and Chebyshev interpolation converges no faster. A call of
``control.dlqr`` costs about a millisecond (the schedule makes its arithmetic directly,
:func:`dlqr_arithmetic`: the same bytes, a sixth faster), too much for every sample of a long
run, so
``setup`` solves the whole schedule at once: ``control.dlqr`` at an anchor sample every
:data:`ANCHOR_SPACING` seconds, then at every sample Hewer's Newton iteration on the discrete
Riccati equation (G. A. Hewer, "An iterative technique for the computation of the steady state
gains for the discrete optimal regulator", IEEE TAC 16(4), 1971), started from the nearest
anchor's gain and vectorised over the samples, until the gain changes by less than 1e-13
relative (a few iterations; the tests pin it to ``control.dlqr`` at given points). A sample
whose start is not stabilising or that does not converge falls back to ``control.dlqr``. A
time off the sample grid (the step API on a robot's clock), or a reference sample that is not
the one ``setup`` saw, is designed on the spot, by the same iteration from the nearest
sample's gain (``control.dlqr`` beyond the grid); so K is a function of (v_r, w_r) and the
weights alone, whichever engine asks.

Weights per run
---------------
The weights are gains (they may differ per run of a batch, for ``wmrctl tune``): a weight
set's schedule is solved the first time a run asks for it and kept in the setup.

A stopped reference
-------------------
At v_r = w_r = 0 the pair (A, B) loses controllability (rank 2: a robot cannot move
sideways), and the Riccati equation has no stabilising solution. The design therefore uses
the speed ``v_d = sign(v_r) max(|v_r|, v_min)`` (``+v_min`` at v_r = 0): below ``v_min`` the
gain of a slowly moving reference is kept. This is a design choice only: the command still
uses the real v_r, and at a stopped reference only e_x and e_θ are steered back.
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..scenario.schema import NoDesignError, Pair, Section, Triple, between, gt, key, le
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

#: Seconds between the samples where the schedule calls ``control.dlqr`` itself; the others
#: start Hewer's iteration from the nearest of these (a start that does not stabilise its
#: sample, or does not converge, falls back to ``control.dlqr``).
ANCHOR_SPACING = 1.0
#: Convergence of Hewer's iteration: largest change of K relative to its largest entry.
_TOLERANCE = 1e-13
_MAX_ITERATIONS = 50
WEIGHTS = ("q_x", "q_y", "q_theta", "r_v", "r_w")


@dataclass(frozen=True)
class DesignModel:
    """What the gain schedule designs on: the sampled model and the names of its weights.

    The schedule (:class:`LqrSetup`, :func:`batch_gains`, :func:`hewer`) works for any
    number of states; ``lqr`` designs on :func:`zoh` (3 states), ``lqi``
    (:mod:`wmrctl.controllers.lqi`) on the same model augmented with integral states.

    Attributes
    ----------
    name : str
        The controller's name, in error messages (``"lqr"``).
    weights : tuple of str
        Gain names of the diagonal weights, ``Q``'s (one per state) then ``R``'s (``r_v``,
        ``r_w``).
    discretise : callable
        ``discretise(v_design, w_ref, dt) -> (A_d, B_d)``, broadcasting over the speeds:
        shapes (..., n, n) and (..., n, 2).
    schedule : {"anchored", "doubling"}
        How :class:`LqrSetup` solves a weight set's schedule: ``"anchored"`` (``lqr``'s, kept
        so that its published numbers stay byte-identical) starts Hewer's iteration from
        ``control.dlqr`` at anchors :data:`ANCHOR_SPACING` apart; ``"doubling"`` is
        :func:`batch_gains` (a doubling start at every sample, no anchors: 2-3x faster for
        weights far from the defaults, where anchored starts fail and fall back to
        ``control.dlqr``). Both give the gain ``control.dlqr`` gives, to ~1e-11 relative.
    """

    name: str
    weights: tuple[str, ...]
    discretise: Callable
    schedule: str = "anchored"

    def __post_init__(self):
        if self.schedule not in ("anchored", "doubling"):
            raise ValueError(f"schedule: must be 'anchored' or 'doubling', got {self.schedule!r}")

    @property
    def n_states(self) -> int:
        """Number of states of the design model (the weights less the two of R)."""
        return len(self.weights) - 2


#: Weights span at most 1e-6 ... 1e6: beyond, the Riccati equation of the design is so
#: ill-conditioned (Q/R ratios past 1e12) that no gain can be computed reliably.
_WEIGHT_RANGE = between(1e-6, 1e6)


@dataclass(frozen=True)
class LqrConfig(Section):
    """Discrete LQR on the ZOH error model: du = -K(v_r, w_r) e, K = dlqr(A_d, B_d, Q, R)."""

    q: Triple = key(
        (1.0, 10.0, 1.0),
        "1/m^2, 1/m^2, 1/rad^2",
        "state weights Q = diag(q) on [e_x, e_y, e_theta] (per sample)",
        _WEIGHT_RANGE,
        components=("x", "y", "theta"),
    )
    r: Pair = key(
        (1.0, 1.0),
        "s^2/m^2, s^2/rad^2",
        "input weights R = diag(r) on [dv, dw] (per sample)",
        _WEIGHT_RANGE,
        components=("v", "w"),
    )
    v_min: float = key(
        0.05,
        "m/s",
        "design speed floor: the gain is designed at max(|v_r|, v_min) (controllable at a stop)",
        gt(0),
        le(100),
        per_run=False,
    )


def zoh(v_ref, w_ref, dt):
    """ZOH discretisation ``(A_d, B_d)`` of the linearised error model over ``dt``, closed form.

    ``A_d = exp(A dt)``, ``B_d = ∫_0^dt exp(A s) ds B``, written with sin(x)/x so that
    ``w_ref = 0`` (a line) needs no special case. Broadcasts over ``v_ref``, ``w_ref``.

    Returns
    -------
    Ad : numpy.ndarray, shape (..., 3, 3)
    Bd : numpy.ndarray, shape (..., 3, 2)
    """
    v, w = np.broadcast_arrays(np.asarray(v_ref, dtype=float), np.asarray(w_ref, dtype=float))
    phi = w * dt
    c = np.cos(phi)
    s = np.sin(phi)
    # sin(w dt)/w and (1 − cos w dt)/w = sin(φ/2)·sinc(φ/2)·dt, exact at w = 0.
    s1 = dt * np.sinc(phi / np.pi)
    c1 = dt * np.sin(0.5 * phi) * np.sinc(phi / (2.0 * np.pi))
    # (dt − sin(w dt)/w)/w and (1 − cos w dt)/w²: their Taylor series below |φ| = 1e-2, where
    # the closed form of the first loses digits to cancellation (≈ 1e-16/φ² relative, 1e-12 at
    # the switch; the series' first omitted term is φ⁶/1e5 ≈ 1e-17 there).
    small = np.abs(phi) < 1e-2
    safe = np.where(small, 1.0, w)
    p2 = phi * phi
    x = np.where(small, w * dt**3 / 6.0 * (1.0 - p2 / 20.0 + p2 * p2 / 840.0), (dt - s1) / safe)
    y = np.where(small, dt * dt / 2.0 * (1.0 - p2 / 12.0 + p2 * p2 / 360.0), c1 / safe)
    Ad = np.zeros(v.shape + (3, 3))
    Ad[..., 0, 0], Ad[..., 0, 1], Ad[..., 0, 2] = c, s, v * c1
    Ad[..., 1, 0], Ad[..., 1, 1], Ad[..., 1, 2] = -s, c, v * s1
    Ad[..., 2, 2] = 1.0
    Bd = np.zeros(v.shape + (3, 2))
    Bd[..., 0, 0], Bd[..., 0, 1] = -s1, -v * x
    Bd[..., 1, 0], Bd[..., 1, 1] = c1, -v * y
    Bd[..., 2, 1] = -dt
    return Ad, Bd


def design_speed(v_ref, v_min):
    """``sign(v_r)·max(|v_r|, v_min)``, ``+v_min`` at ``v_r = 0`` (module docstring)."""
    v_ref = np.asarray(v_ref, dtype=float)
    return np.where(v_ref < 0.0, np.minimum(v_ref, -v_min), np.maximum(v_ref, v_min))


#: The design model of ``lqr``: the ZOH error model, weights ``(q_x, q_y, q_theta, r_v, r_w)``.
LQR_MODEL = DesignModel("lqr", WEIGHTS, zoh)


def dlqr_gain(v_ref, w_ref, weights, dt, v_min, model=LQR_MODEL):
    """K of one (v_r, w_r) with ``control.dlqr`` (the reference design), shape (2, n).

    ``model`` (:class:`DesignModel`, default ``lqr``'s) gives the sampled model and n.

    Raises
    ------
    wmrctl.scenario.schema.NoDesignError
        If the ZOH model at this (v_r, w_r) and dt has no stabilising LQR gain.
    """
    v_d = design_speed(v_ref, v_min)
    Ad, Bd = model.discretise(v_d, w_ref, dt)
    weights = _check_weights(weights, model)
    n = model.n_states
    return _dlqr(Ad, Bd, np.diag(weights[:n]), np.diag(weights[n:]), v_d, w_ref, dt, model)


def _dlqr(Ad, Bd, Q, R, v_design, w_ref, dt, model=LQR_MODEL):
    """``control.dlqr(Ad, Bd, Q, R)``'s K, or :class:`NoDesignError` naming the point and dt.

    The ZOH error model loses stabilisability where sampling hides the e_x–e_y rotation:
    w_r·dt a multiple of π (the pair's eigenvalues e^{±i w_r dt} meet on the unit circle), or
    a stopped reference. The Riccati equation then has no stabilising solution; that is a
    finding about the settings (no LQR at that dt), not a failure of the code.
    """
    try:
        K = dlqr_arithmetic(Ad, Bd, Q, R)
    except (np.linalg.LinAlgError, ValueError):
        K = None
    if K is None or not np.isfinite(K).all():
        v, w = float(v_design), float(w_ref)
        turns = w * dt / np.pi
        why = (
            "; w_r·dt is a multiple of π, where sampling hides the e_x–e_y rotation"
            if abs(turns) >= 0.5 and abs(turns - round(turns)) < 1e-3
            else ""
        )
        raise NoDesignError(
            f"no stabilising {model.name.upper()} at dt = {dt:.4g} s: the ZOH error model at "
            f"v_r = {v:.4g} m/s, "
            f"w_r = {w:.4g} rad/s (w_r·dt = {w * dt:.4g} rad) is not stabilisable{why}",
            dt,
        )
    return K


def dlqr_arithmetic(Ad, Bd, Q, R):
    """``control.dlqr(Ad, Bd, Q, R)[0]``, bit for bit, without its argument handling.

    python-control 0.10's ``dlqr`` (no slycot: SciPy's method) is SciPy's
    ``solve_discrete_are`` with the cross term ``N = 0``, then ``K = (BᵀXB + R)⁻¹ (BᵀXA + Nᵀ)``
    by ``scipy.linalg.solve``, then the closed-loop eigenvalues (which this design does not
    use). These are the same operations in the same order, so the gain is the same bytes
    (``tests/controllers/test_lqr_batch.py`` checks it against the installed python-control)
    at a sixth less time per call; a schedule of ``lqr`` makes 16-20 such calls per weight
    set, a tuner thousands.
    """
    from scipy import linalg

    A = np.array(Ad, ndmin=2, dtype=float)
    B = np.array(Bd, ndmin=2, dtype=float)
    N = np.zeros((A.shape[0], B.shape[1]))
    X = linalg.solve_discrete_are(A, B, Q, R, e=None, s=N)
    return np.asarray(linalg.solve(B.T @ X @ B + R, B.T @ X @ A + N.T), dtype=float)


def _check_weights(weights, model=LQR_MODEL):
    weights = np.asarray(weights, dtype=float)
    bad = ~(np.isfinite(weights) & (weights > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        name = f"{model.name}_{model.weights[i]}"
        raise ValueError(f"{model.name}: weight {name} must be finite and > 0, got {weights[i]}")
    return weights


def hewer(Ad, Bd, Q, R, K, per_point=False, stabilising=None):
    """Hewer's iteration on the discrete Riccati equation, vectorised over a leading axis.

    Each step solves the Lyapunov equation ``P = A_clᵀ P A_cl + Q + Kᵀ R K`` of the gain ``K``
    (``A_cl = A_d − B_d K``) and improves ``K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d``; from a
    stabilising start it converges to the stabilising solution, quadratically near it.

    ``per_point`` (the ``"doubling"`` schedule): a point stops iterating once its own gain has
    converged (the default iterates every point until all have: ``lqr``'s published numbers).
    A point that never reaches the tolerance (weights six decades apart) then costs its own
    iterations only, not the whole stack's.

    ``stabilising`` (bool array, shape (N,)) is the caller's own check that each start
    stabilises its point (the spectral radius of ``A_d − B_d K`` below 1, computed exactly as
    here); given, the check is not repeated (:func:`batch_gains` has just made it).

    Returns
    -------
    K : numpy.ndarray, shape (N, 2, n_x)
    ok : numpy.ndarray of bool, shape (N,)
        Whether the start was stabilising and the gain converged.
    """
    n = Ad.shape[0]
    if stabilising is None:
        ok = np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K)), axis=-1) < 1.0
    else:
        ok = np.asarray(stabilising, dtype=bool).reshape(n)
    if per_point:
        return _hewer_per_point(Ad, Bd, Q, R, K, ok)
    done = np.zeros(n, dtype=bool)
    for _ in range(_MAX_ITERATIONS):
        K_new = _newton_step(Ad, Bd, Q, R, K)
        change = np.max(np.abs(K_new - K), axis=(-2, -1))
        K = K_new
        done = change <= _TOLERANCE * np.max(np.abs(K), axis=(-2, -1))
        if done.all():
            break
    return K, ok & done & np.isfinite(K).all(axis=(-2, -1))


def _newton_step(Ad, Bd, Q, R, K):
    """One step of Hewer's iteration at every point of a stack (see :func:`hewer`)."""
    n, nx = Ad.shape[0], Ad.shape[-1]
    acl = Ad - Bd @ K
    xt = np.swapaxes(acl, -1, -2)
    # Row-major vec: vec(X P Xᵀ) = (X ⊗ X) vec(P) with X = A_clᵀ.
    lyap = np.eye(nx * nx) - np.einsum("nij,nkl->nikjl", xt, xt).reshape(n, nx * nx, nx * nx)
    rhs = (Q + np.swapaxes(K, -1, -2) @ R @ K).reshape(n, nx * nx, 1)
    P = np.linalg.solve(lyap, rhs).reshape(n, nx, nx)
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    bt_p = np.swapaxes(Bd, -1, -2) @ P
    return np.linalg.solve(R + bt_p @ Bd, bt_p @ Ad)


def _hewer_per_point(Ad, Bd, Q, R, K, ok):
    K = np.array(K, dtype=float)
    done = np.zeros(K.shape[0], dtype=bool)
    active = np.flatnonzero(ok)  # a start that does not stabilise is rejected anyway
    for _ in range(_MAX_ITERATIONS):
        if active.size == 0:
            break
        K_new = _newton_step(Ad[active], Bd[active], Q, R, K[active])
        change = np.max(np.abs(K_new - K[active]), axis=(-2, -1))
        K[active] = K_new
        conv = change <= _TOLERANCE * np.max(np.abs(K_new), axis=(-2, -1))
        done[active[conv]] = True
        active = active[~conv & np.isfinite(K_new).all(axis=(-2, -1))]
    return K, ok & done & np.isfinite(K).all(axis=(-2, -1))


class _Recent:
    """A small thread-safe cache of the most recently used values (least recent dropped)."""

    def __init__(self, size):
        self.size = size
        self._items = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, key):
        with self._lock:
            value = self._items.get(key)
            if value is not None:
                self._items.move_to_end(key)
            return value

    def put(self, key, value):
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)


#: Gain schedules by (model, dt, v_min, reference on the grid, weights): 64 of them, ~0.3 MB
#: each for a 60 s run at dt = 0.01 s. Each costs 0.5-1.5 s of Riccati solves.
_SCHEDULES = _Recent(64)


class LqrSetup:
    """The reference on the sample grid, and the gain schedule of each weight set asked for."""

    def __init__(self, config, context, model=LQR_MODEL):
        self.model = model
        self.dt = float(context.dt)
        self.v_min = float(config.v_min)
        n = round(context.duration / self.dt)
        self.times = np.arange(n + 1) * self.dt
        ref = context.reference(self.times)
        self.v_ref = np.asarray(ref.v, dtype=float)
        self.w_ref = np.asarray(ref.w, dtype=float)
        self._schedules = {}
        self._stacks = {}

    def schedule(self, weights):
        """K at every sample of the grid for one weight set (``(q_x, q_y, q_theta, r_v, r_w)``
        for ``lqr``; the names of ``model``).

        Also kept beyond this setup (:data:`_SCHEDULES`): a loop built again for the same
        reference, dt and weights (the stability check of every run of a bench family, which
        differ in their actuator lag, noise or Δ only) gets the same array without a new design.
        """
        weights = tuple(float(w) for w in weights)
        if weights not in self._schedules:
            key = (
                self.model, self.dt, self.v_min,
                self.v_ref.tobytes(), self.w_ref.tobytes(), weights,
            )  # fmt: skip
            K = _SCHEDULES.get(key)
            if K is None:
                K = self._solve(weights)
                K.setflags(write=False)
                _SCHEDULES.put(key, K)
            self._schedules[weights] = K
        return self._schedules[weights]

    def _solve(self, weights):
        w = _check_weights(weights, self.model)
        if self.model.schedule == "doubling":
            return batch_gains(self.v_ref, self.w_ref, w, self.dt, self.v_min, self.model)
        nx = self.model.n_states
        Q, R = np.diag(w[:nx]), np.diag(w[nx:])
        v_d = design_speed(self.v_ref, self.v_min)
        Ad, Bd = self.model.discretise(v_d, self.w_ref, self.dt)
        step = max(1, round(ANCHOR_SPACING / self.dt))
        anchors = np.unique(np.r_[np.arange(0, self.times.size, step), self.times.size - 1])

        def dlqr(i):
            return _dlqr(Ad[i], Bd[i], Q, R, v_d[i], self.w_ref[i], self.dt, self.model)

        K_anchor = np.stack([dlqr(i) for i in anchors])
        nearest = np.abs(np.arange(self.times.size)[:, None] - anchors[None, :]).argmin(axis=1)
        K, ok = hewer(Ad, Bd, Q, R, K_anchor[nearest])
        for i in np.flatnonzero(~ok):
            K[i] = dlqr(i)
        K[anchors] = K_anchor
        return K

    def gain(self, t, v_ref, w_ref, weights):
        """K for the sample ``(t, v_r, w_r)``; ``weights`` (m,) or (R, m) -> (2, n) or (R, 2, n)
        (m weights, n states: 5 and 3 for ``lqr``)."""
        k = int(round(t / self.dt))
        on_grid = (
            0 <= k < self.times.size
            and self.times[k] == t
            and abs(v_ref - self.v_ref[k]) <= 1e-12 * (1.0 + abs(v_ref))
            and abs(w_ref - self.w_ref[k]) <= 1e-12 * (1.0 + abs(w_ref))
        )
        if weights.ndim == 1:
            if on_grid:
                return self.schedule(weights)[k]
            return self.design(k, v_ref, w_ref, weights)
        if on_grid:
            stack_key = weights.tobytes()
            if stack_key not in self._stacks:
                self._stacks[stack_key] = np.stack([self.schedule(w) for w in weights], axis=1)
            return self._stacks[stack_key][k]
        rows = {tuple(w): None for w in weights.tolist()}
        for w in rows:
            rows[w] = self.design(k, v_ref, w_ref, w)
        return np.stack([rows[tuple(w)] for w in weights.tolist()])

    def design(self, k, v_ref, w_ref, weights):
        """K at one (v_r, w_r) off the schedule: Hewer's iteration from sample ``k``'s gain.

        A robot stepping the controller on its own clock is never on the grid: starting from
        the nearest sample's gain, a few Newton steps give the exact solution in a fraction of
        a ``control.dlqr`` call; far from the grid (or without convergence) ``control.dlqr``.
        """
        w = _check_weights(weights, self.model)
        if 0 <= k < self.times.size:
            nx = self.model.n_states
            Ad, Bd = self.model.discretise(design_speed(v_ref, self.v_min), w_ref, self.dt)
            start = self.schedule(w)[k]
            K, ok = hewer(Ad[None], Bd[None], np.diag(w[:nx]), np.diag(w[nx:]), start[None])
            if ok[0]:
                return K[0]
        return dlqr_gain(v_ref, w_ref, w, self.dt, self.v_min, self.model)


def setup(config, context):
    """The reference on the sample grid; schedules solved on first use (:class:`LqrSetup`)."""
    return LqrSetup(config, context)


def weights_of(g, names=WEIGHTS):
    """The weights ``names`` of the gains ``g``: shape (m,) for one run, (R, m) for a batch
    (m = 5, ``lqr``'s :data:`WEIGHTS`, by default)."""
    values = [np.asarray(g[name], dtype=float) for name in names]
    if all(v.ndim == 0 for v in values):
        return np.array([float(v) for v in values])
    return np.stack(np.broadcast_arrays(*values), axis=-1)


def lqr(e, v_ref, w_ref, K):
    """``v = v_r cos e_θ + δv``, ``w = w_r + δw`` with ``δu = −K e``; K (2, 3) or (R, 2, 3)."""
    ex, ey, eth = e[..., 0], e[..., 1], e[..., 2]
    dv = -(K[..., 0, 0] * ex + K[..., 0, 1] * ey + K[..., 0, 2] * eth)
    dw = -(K[..., 1, 0] * ex + K[..., 1, 1] * ey + K[..., 1, 2] * eth)
    return v_ref * np.cos(eth) + dv, w_ref + dw, dv, dw


def law(step):
    """Feed-forward plus ``δu = −K(v_r, w_r) e`` (:func:`lqr`); stateless."""
    r = step.reference
    K = step.setup.gain(step.t, float(r.v), float(r.w), weights_of(step.gains))
    v, w, dv, dw = lqr(step.error, r.v, r.w, K)
    return Command(v, w, {"dv": dv, "dw": dw})


#: Doubling steps of :func:`_doubling` at most; each squares the convergence factor, so a loop
#: whose slowest closed-loop mode has |λ| = 0.999 is resolved in about 15.
_DOUBLING_STEPS = 60


def _doubling(Ad, Bd, Q, R, per_point=False):
    """A stabilising start for Hewer's iteration at every point of a stack: the structure-
    preserving doubling algorithm (SDA) on the discrete Riccati equation, vectorised.

    ``A₀ = A_d, G₀ = B_d R⁻¹ B_dᵀ, H₀ = Q``; ``W = I + G H``,
    ``A ← A W⁻¹ A, G ← G + A W⁻¹ G Aᵀ, H ← H + Aᵀ H W⁻¹ A``: H converges quadratically to
    the stabilising solution P of the DARE from the start Q, with no stabilising gain needed
    (Chu, Fan, Lin, Linear Algebra Appl. 2005). Stops when H changes by less than 1e-14
    relative at every point (or after :data:`_DOUBLING_STEPS`); Hewer's iteration (Newton's
    method) then polishes the gain ``K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d`` and checks it.

    Returns
    -------
    numpy.ndarray, shape (N, 2, n_x)
        Gains; NaN or not stabilising where the point has no stabilising solution (Hewer's
        check then rejects them).
    """
    n, nx = Ad.shape[0], Ad.shape[-1]
    eye = np.eye(nx)
    A = Ad.copy()
    G = np.broadcast_to(Bd @ np.linalg.solve(R, np.swapaxes(Bd, -1, -2)), (n, nx, nx)).copy()
    H = np.broadcast_to(Q, (n, nx, nx)).copy()
    if per_point:
        H = _doubling_per_point(A, G, H)
        bt_p = np.swapaxes(Bd, -1, -2) @ H
        with np.errstate(all="ignore"):
            return _solve_or_nan(R + bt_p @ Bd, bt_p @ Ad)
    with np.errstate(all="ignore"):
        for _ in range(_DOUBLING_STEPS):
            A, G, H, change = _doubling_step(A, G, H, eye)
            if np.all(change <= 1e-14 * np.max(np.abs(H), axis=(-2, -1))):
                break
        bt_p = np.swapaxes(Bd, -1, -2) @ H
        try:
            return np.linalg.solve(R + bt_p @ Bd, bt_p @ Ad)
        except np.linalg.LinAlgError:
            return np.full((n, Bd.shape[-1], nx), np.nan)


def _doubling_step(A, G, H, eye):
    """One doubling step at every point of a stack: ``(A, G, H, change)``, H symmetrised and
    ``change`` its largest change per point."""
    nx = A.shape[-1]
    W = eye + G @ H
    # W⁻¹ A and W⁻¹ G in one solve; ragged failures become NaN, rejected by the callers.
    try:
        X = np.linalg.solve(W, np.concatenate([A, G], axis=-1))
    except np.linalg.LinAlgError:
        X = np.stack([_solve_or_nan(w, np.concatenate([a, g], axis=-1))
                      for w, a, g in zip(W, A, G, strict=True)])  # fmt: skip
    WA, WG = X[..., :nx], X[..., nx:]
    At = np.swapaxes(A, -1, -2)
    H_new = H + At @ H @ WA
    G = G + A @ WG @ At
    A = A @ WA
    change = np.max(np.abs(H_new - H), axis=(-2, -1))
    return A, G, 0.5 * (H_new + np.swapaxes(H_new, -1, -2)), change


def _doubling_per_point(A, G, H):
    """:func:`_doubling`'s iteration, each point stopping at its own convergence; returns H
    (NaN where a step's solve failed)."""
    eye = np.eye(A.shape[-1])
    active = np.arange(A.shape[0])
    with np.errstate(all="ignore"):
        for _ in range(_DOUBLING_STEPS):
            if active.size == 0:
                break
            a, g, h, change = _doubling_step(A[active], G[active], H[active], eye)
            A[active], G[active], H[active] = a, g, h
            conv = change <= 1e-14 * np.max(np.abs(h), axis=(-2, -1))
            active = active[~conv & np.isfinite(h).all(axis=(-2, -1))]
    return H


def _solve_or_nan(a, b):
    try:
        return np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return np.full(b.shape, np.nan)


def batch_gains(v_ref, w_ref, weights, dt, v_min, model=LQR_MODEL):
    """K of many (v_r, w_r) at once, each the one ``control.dlqr`` gives, shape (N, 2, n).

    The distinct design points are solved together: :func:`_doubling` gives a stabilising
    start, :func:`hewer` converges from it to the tolerance of the schedule (K changes by
    less than 1e-13 of its largest entry) and checks that the start stabilises; a point where
    either fails is designed by ``control.dlqr`` (:func:`dlqr_gain`), which raises
    :class:`~wmrctl.scenario.schema.NoDesignError` where there is no stabilising gain. The
    tests pin the batch to ``control.dlqr`` (and to the Riccati equation) at random points.

    Parameters
    ----------
    v_ref, w_ref : array_like, shape (N,)
    weights : array_like, shape (m,)
        ``(q_x, q_y, q_theta, r_v, r_w)`` for ``lqr``; the weights of ``model`` in general.
    dt, v_min : float
    model : DesignModel, optional
        The design model (default ``lqr``'s: :func:`zoh`, n = 3).
    """
    weights = _check_weights(weights, model)
    nx = model.n_states
    v_ref = np.asarray(v_ref, dtype=float).reshape(-1)
    w_ref = np.asarray(w_ref, dtype=float).reshape(-1)
    if v_ref.size == 0:
        return np.zeros((0, 2, nx))
    v_d = design_speed(v_ref, v_min)
    # A line or a circle is one design point however many times the study asks for it.
    points, inverse = np.unique(np.stack([v_d, w_ref], axis=-1), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    Q, R = np.diag(weights[:nx]), np.diag(weights[nx:])
    Ad, Bd = model.discretise(points[:, 0], points[:, 1], dt)
    per_point = model.schedule == "doubling"
    K = _doubling(Ad, Bd, Q, R, per_point)
    # Hewer's iteration only from a start that is finite and stabilising (from any other its
    # Lyapunov equations may be singular); the rest go to control.dlqr.
    start = np.isfinite(K).all(axis=(-2, -1))
    start[start] = np.max(np.abs(np.linalg.eigvals(Ad[start] - Bd[start] @ K[start])), -1) < 1
    ok = np.zeros(points.shape[0], dtype=bool)
    if start.any():
        try:
            with np.errstate(all="ignore"):
                # Every start passed to hewer has just been checked to stabilise its point.
                K[start], ok[start] = hewer(
                    Ad[start], Bd[start], Q, R, K[start], per_point,
                    stabilising=np.ones(int(start.sum()), dtype=bool),
                )  # fmt: skip
        except np.linalg.LinAlgError:
            ok[:] = False
    for i in np.flatnonzero(~ok):
        K[i] = _dlqr(Ad[i], Bd[i], Q, R, points[i, 0], points[i, 1], dt, model)
    return K[inverse]


def linearization(g, s, v_ref, w_ref):
    """``δu = −K(v_r, w_r) δe`` about zero error (the feed-forward adds nothing at first order).

    Every (v_r, w_r) of the call is designed in one batch (:func:`batch_gains`: the gain
    ``control.dlqr`` gives, to 1e-13 relative); one weight set (scalar gains).
    """
    weights = weights_of(g)
    if weights.ndim != 1:
        raise ValueError("lqr linearization: one weight set (scalar gains) at a time")
    v_ref, w_ref = np.broadcast_arrays(np.asarray(v_ref, float), np.asarray(w_ref, float))
    K = batch_gains(v_ref.ravel(), w_ref.ravel(), weights, s.dt, s.v_min)
    return Linearization.static(-K.reshape(v_ref.shape + (2, 3)))


_WEIGHT_DOC = (
    "; only the ratio of Q to R sets K (scaling both leaves it unchanged), so r_v stays fixed "
    "and the other four span 1e-2..1e4 on a log scale (six decades of relative weight)"
)

CONTROLLER = Controller(
    name="lqr",
    config=LqrConfig,
    law=law,
    setup=setup,
    signals=("dv", "dw"),
    prefix="lqr",
    version="1",
    presentation=Presentation(
        label="LQR (scheduled dlqr)",
        style={"color": "tab:brown", "linestyle": (0, (5, 2, 1, 2)), "linewidth": 1.5},
        citation=(
            "discrete LQR (control.dlqr) on the ZOH error model of eq. (5), gain-scheduled "
            "per sample; Klancar et al., Wheeled Mobile Robotics, 2017, sec. 3.3; Hewer, IEEE "
            "TAC 1971"
        ),
    ),
    tunables=(
        Tunable("q_x", "q", 1e-2, 1e4, True, "Q weight on e_x" + _WEIGHT_DOC, index=0),
        Tunable("q_y", "q", 1e-2, 1e4, True, "Q weight on e_y" + _WEIGHT_DOC, index=1),
        Tunable("q_theta", "q", 1e-2, 1e4, True, "Q weight on e_theta" + _WEIGHT_DOC, index=2),
        Tunable("r_w", "r", 1e-2, 1e4, True, "R weight on dw" + _WEIGHT_DOC, index=1),
    ),
    analysis=AnalysisHooks(linearization=linearization),
)
