"""The tuning objective: what one run costs, from its recorded signals (smaller is better).

Two objectives, chosen by their type wherever an objective is accepted (:func:`run_costs`,
:func:`wmrctl.analysis.tuning.evaluate_cases`, :func:`wmrctl.analysis.tuning.tune`, the bench's
scoring of batch and MuJoCo runs); any other type is an error (:func:`check_objective`).

**v1** (:class:`Objective`, the bench ``wmr-track-v1`` and ``wmrctl tune``), per run ::

    J = ITAE + w_effort · U + w_limit · S

with, on the sample grid t_0 .. t_N (trapezoidal rule, as :mod:`wmrctl.core.metrics`):

- ``ITAE = ∫ t · ‖p_r(t) − p(t)‖ dt`` [m·s²], the ITAE of the *world-frame position error*
  (the Euclidean distance between the reference point and the robot; rotation invariant,
  unlike ``itae_err_x + itae_err_y``);
- ``U = ∫ ((v − v_r) / V)² + ((w − w_r) / W)² dt`` [s], the control effort beyond what the
  reference itself requires (the applied, saturated commands v, w against the reference
  velocities v_r, w_r of eqs. 6-7), so that the effort every controller must spend to move
  along the path at all is not penalised;
- ``S = ∫ (max(0, |v_cmd| − v_max) / V)² + (max(0, |w_cmd| − w_max) / W)² dt`` [s], the
  squared excess of the *pre-saturation* commands over the robot's ``[robot]`` limits (the
  simulation saturates the commands anyway; this term discourages gains that ask for what
  the actuators cannot give). A channel without a limit adds nothing;
- V, W: the limits ``v_max`` [m/s], ``w_max`` [rad/s], or where a limit is not set the peak
  reference speed max|v_r|, max|w_r|, so that U and S are dimensionless times seconds;
- a run that diverges (the batch engine's criteria) costs ``b · T² / 2 · (2 − t_d / T)``
  instead, with b its divergence bound [m] (:func:`wmrctl.engines.direct.divergence_bound`), T the
  duration and t_d the divergence time: at least the ITAE of a run that sits on the bound
  all the time, and more the earlier it diverged (large, finite, never NaN, and graded so
  that the optimiser can tell a late divergence from an early one).

v1 charges the limits only on the pre-limit command, so a law that bounds its own output (the
fuzzy law's ``|v_fb| <= k_v``) never pays for a high gain that a linear law of the same
small-signal gain pays for on every transient; it has no heading and no smoothness term.

**v2** (:class:`ObjectiveV2`) charges every controller alike, on what it *sends* ::

    J = ITAE + w_θ · ITAE_θ + w_effort · U + w_limit · (S + S_own) + w_time · L + w_rate · R

with ITAE, U, S, V, W and the divergence penalty of v1, and

- ``ITAE_θ = ∫ t · |wrap(θ_r − θ)| dt`` [rad·s²], the ITAE of the heading error (wrapped to
  (−π, π]: a full turn is no error);
- ``S_own = ∫ (e_v / V)² + (e_w / W)² dt`` [s], the law's *own* saturation excess: the logged
  signals ``own_excess_v`` = e_v [m/s] and ``own_excess_w`` = e_w [rad/s] (>= 0, how far its
  unsaturated small-signal extension would have gone beyond its own bound; a law that does
  not log them has none). With the same normalisation as S, a law that saturates inside pays
  what a linear law of the same small-signal gain clipped by the limiter pays in S;
- ``L`` [-], the fraction of samples at which a channel is *at a limit*: the sent command at
  the robot's limit, ``|v| >= (1 − ε) v_max`` (or ``|w| >= (1 − ε) w_max``), or the law in
  its own saturation (``own_excess_v > 0`` or ``own_excess_w > 0``). ε
  (``ObjectiveV2.limit_tolerance``, 1e-3) absorbs the rounding of a clipped command
  without counting a command that merely comes close;
- ``R = ∫ ((dv/dt) / A)² + ((dw/dt) / Α)² dt`` [s], the squared normalised rate of the sent
  command, with ``A = V / dt`` [m/s²] and ``Α = W / dt`` [rad/s²] (dt: ``[simulation] dt``,
  the controller's sample time): the sent command is held over each sample, so its rate is a
  jump per sample and ``R = dt · Σ_k (Δv_k / V)² + (Δw_k / W)²``: a jump across the whole
  range in one sample costs dt, a command that is constant costs nothing, and a smooth
  command (changing by a small fraction of its range per sample) almost nothing; it is the
  term that charges chatter (sample-to-sample noise and limit cycles).

The default weights and why are :class:`ObjectiveV2`'s.

:func:`run_costs` is THE cost arithmetic (the batch engine's runs through
:func:`wmrctl.analysis.tuning.evaluate_cases` and the MuJoCo runs of ``wmrctl bench`` use it);
:func:`record_signals` names the signals it needs for a controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..controllers.step import OWN_EXCESS_SIGNALS
from ..core.metrics import trapezoid
from ..core.posture import wrap_angle
from ..core.trajectory import make_reference
from ..engines.direct import divergence_bound
from ..registry import get_controller

__all__ = [
    "COST_COLUMNS",
    "COST_COLUMNS_V2",
    "OWN_EXCESS_SIGNALS",
    "Objective",
    "ObjectiveV2",
    "check_objective",
    "objective_from_settings",
    "objective_settings",
    "record_signals",
    "run_costs",
]


@dataclass(frozen=True)
class Objective:
    """Weights of the tuning objective ``J = ITAE + w_effort·U + w_limit·S`` (module docstring).

    Attributes
    ----------
    effort_weight : float
        w_effort [m·s]: ITAE [m·s²] per second of normalised effort U.
    limit_weight : float
        w_limit [m·s]: ITAE per second of normalised squared excess S over the limits.
    """

    effort_weight: float = 1.0
    limit_weight: float = 10.0

    def __post_init__(self):
        for name in ("effort_weight", "limit_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Objective.{name}: must be a finite number >= 0, got {value!r}")

    def text(self) -> str:
        """The objective in one line, with its weights."""
        return (
            f"J = mean over the training set of ITAE(|p_r - p|) + {self.effort_weight:g}·U "
            f"+ {self.limit_weight:g}·S"
        )


@dataclass(frozen=True)
class ObjectiveV2:
    """Weights of the v2 objective, which charges every controller alike (module docstring).

    ``J = ITAE + w_θ·ITAE_θ + w_effort·U + w_limit·(S + S_own) + w_time·L + w_rate·R``. The
    scale the weights are set against: the ITAE of the tuned laws of the bench (its committed
    ``tuned/*.toml``) on the 30 s training lap, 1-17 m·s² (8 Monte Carlo cases; a constant
    position error e costs e·T²/2 = 450 s²·e, so 1 cm costs 4.5 m·s²).

    Attributes
    ----------
    heading_weight : float
        w_θ [m/rad]: position error per heading error. 0.1 m/rad: a heading error of 0.1 rad
        (5.7°) costs like 1 cm of position error, the position error that heading error makes
        in 0.2 s at the lemniscate's 0.5 m/s. It ranks laws that reach the point with the
        robot crabbing behind it without outweighing the position: the heading error a law
        needs to reject the training family's lateral disturbance (a few hundredths of a rad)
        costs every tuned law 1.5-3 m·s² (ITAE_θ 15-32 rad·s² measured).
    effort_weight : float
        w_effort [m·s]: per second of normalised effort U. 1 m·s, as v1.
    limit_weight : float
        w_limit [m·s]: per second of normalised squared excess over a limit, the robot's (S)
        and the law's own (S_own) alike. 10 m·s, as v1's S, now paid by every law.
    limit_time_weight : float
        w_time [m·s²]: per unit fraction L of the samples at a limit. 10 m·s²: at a limit a
        law has lost its authority over that channel; a whole run at a limit costs what a
        constant error of 2.2 cm costs over the 30 s lap (10 m·s², the order of the tuned laws'
        ITAE), and the 2-4 % of the run a tuned law spends at a limit in its initial transient
        (measured) costs 0.2-0.4 m·s², so the tuner weighs a faster transient against it.
    rate_weight : float
        w_rate [m·s]: per second of normalised squared command rate R. 1 m·s, as w_effort: R
        and U are both seconds of a squared normalised command, so a jump across the whole
        range in one sample costs what a deviation of the whole range held for one sample
        costs. A command that chatters by 10 % of its range at every sample of the lap pays
        0.3 m·s², one that jumps between its limits at every sample 120 m·s² (more than any
        tuned law's ITAE); the tuned laws' commands without noise pay below 0.003 m·s², and
        under 1 cm of pose noise backstepping pays 0.05, the tuned fuzzy law 71 (measured).
    limit_tolerance : float
        ε [-] of L: a sent command within ε of the robot's limit is at it. 1e-3: the limiter
        clips exactly to the limit, so ε only absorbs rounding (a command that reaches 99.9 %
        of the limit has lost its margin anyway).
    """

    heading_weight: float = 0.1
    effort_weight: float = 1.0
    limit_weight: float = 10.0
    limit_time_weight: float = 10.0
    rate_weight: float = 1.0
    limit_tolerance: float = 1e-3

    #: The weight fields, in order.
    WEIGHTS = (
        "heading_weight", "effort_weight", "limit_weight", "limit_time_weight", "rate_weight",
    )  # fmt: skip

    def __post_init__(self):
        for name in self.WEIGHTS:
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value >= 0
            ):
                raise ValueError(f"ObjectiveV2.{name}: must be a finite number >= 0, got {value!r}")
        eps = self.limit_tolerance
        if isinstance(eps, bool) or not (isinstance(eps, int | float) and 0 <= eps < 1):
            raise ValueError(f"ObjectiveV2.limit_tolerance: must be in [0, 1), got {eps!r}")

    def text(self) -> str:
        """The objective in one line, with its weights."""
        return (
            f"J = mean over the training set of ITAE(|p_r - p|) "
            f"+ {self.heading_weight:g} m/rad·ITAE(|e_theta|) + {self.effort_weight:g}·U "
            f"+ {self.limit_weight:g}·(S + S_own) + {self.limit_time_weight:g}·L "
            f"+ {self.rate_weight:g}·R (objective v2; L: fraction of samples at a limit, "
            f"eps {self.limit_tolerance:g})"
        )


#: Per-run columns of v1 (besides ``status``): :func:`run_costs` and
#: :func:`wmrctl.analysis.tuning.evaluate_cases`.
COST_COLUMNS = (
    "cost", "itae", "effort", "excess", "penalty",
    "iae_pos", "maxabs_pos", "rmse_ss_pos", "saturated",
)  # fmt: skip

#: Per-run columns of v2: v1's, then ``heading`` (ITAE_θ [rad·s²]), ``own_excess`` (S_own [s]),
#: ``limit_time`` (L [-]) and ``rate`` (R [s]).
COST_COLUMNS_V2 = COST_COLUMNS + ("heading", "own_excess", "limit_time", "rate")


_RECORD = ("x", "y", "v_cmd", "w_cmd", "v", "w")


def check_objective(objective):
    """``objective`` if it is an :class:`Objective` or an :class:`ObjectiveV2`.

    Raises
    ------
    TypeError
        One line naming the type, for anything else.
    """
    if type(objective) not in (Objective, ObjectiveV2):
        raise TypeError(
            f"objective: expected Objective or ObjectiveV2, got {type(objective).__name__}"
        )
    return objective


def record_signals(objective, controller) -> tuple:
    """The signals :func:`run_costs` needs of ``controller``'s runs under ``objective``.

    v1: ``x, y, v_cmd, w_cmd, v, w``; v2 adds ``theta`` and, where the controller declares
    them (as signals or as diagnostics, ``Controller.diagnostics``),
    :data:`OWN_EXCESS_SIGNALS`.
    """
    if type(check_objective(objective)) is Objective:
        return _RECORD
    spec = get_controller(controller)
    declared = tuple(spec.signals) + tuple(spec.diagnostics)
    return _RECORD + ("theta",) + tuple(n for n in OWN_EXCESS_SIGNALS if n in declared)


def objective_settings(objective) -> dict:
    """The objective's weights by name, as a tuning or bench records them.

    v1: ``effort_weight, limit_weight`` (the keys v1 always wrote); v2: ``objective = "v2"``
    and every field of :class:`ObjectiveV2`.
    """
    if type(check_objective(objective)) is Objective:
        return {"effort_weight": objective.effort_weight, "limit_weight": objective.limit_weight}
    out = {"objective": "v2"}
    out.update({n: float(getattr(objective, n)) for n in ObjectiveV2.WEIGHTS})
    out["limit_tolerance"] = float(objective.limit_tolerance)
    return out


def objective_from_settings(settings):
    """Inverse of :func:`objective_settings` (a mapping without ``objective`` is v1)."""
    kind = settings.get("objective", "v1")
    if kind == "v1":
        return Objective(settings["effort_weight"], settings["limit_weight"])
    if kind == "v2":
        names = (*ObjectiveV2.WEIGHTS, "limit_tolerance")
        return ObjectiveV2(**{n: settings[n] for n in names})
    raise ValueError(f"objective: unknown objective {kind!r} (known: v1, v2)")


def _scales(scenario):
    """V [m/s], W [rad/s] of the effort terms, and the limits (inf where none)."""
    ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
    rb = scenario.robot
    v_lim = math.inf if rb.v_max is None else rb.v_max
    w_lim = math.inf if rb.w_max is None else rb.w_max
    v_scale = rb.v_max if rb.v_max is not None else float(np.max(np.abs(ref.v)))
    w_scale = rb.w_max if rb.w_max is not None else float(np.max(np.abs(ref.w)))
    # A reference that stands still or never turns has a zero peak: fall back to 1 m/s, 1 rad/s.
    return ref, v_scale if v_scale > 0 else 1.0, w_scale if w_scale > 0 else 1.0, v_lim, w_lim


def run_costs(scenario, time, signals, diverged_at, objective=Objective(), *, bounds=None):
    """Every run's cost and its parts, from its recorded signals: THE cost arithmetic.

    :func:`wmrctl.analysis.tuning.evaluate_cases` applies it to a batch; ``wmrctl bench``
    applies it to the MuJoCo plant's runs (one at a time), so that both are scored by the same
    formulas.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Gives the reference, the ``[robot]`` limits, ``[simulation] dt`` and
        ``[metrics] steady_fraction``.
    time : numpy.ndarray, shape (K,)
        Sample times [s].
    signals : mapping of str -> numpy.ndarray, shape (K, R)
        At least ``x, y`` [m], ``v_cmd, v`` [m/s], ``w_cmd, w`` [rad/s] (NaN after a
        divergence); v2 also ``theta`` [rad] and, if the law logs them, ``own_excess_v``
        [m/s], ``own_excess_w`` [rad/s] (absent: 0). :func:`record_signals` names them.
    diverged_at : numpy.ndarray, shape (R,)
        Divergence time [s] of each run, NaN where it did not diverge.
    objective : Objective or ObjectiveV2
    bounds : numpy.ndarray, shape (R,), optional
        Divergence bound [m] of each diverged run (:func:`wmrctl.engines.direct.divergence_bound`
        of the run's scenario); default: the bound of ``scenario`` for every run.

    Returns
    -------
    pandas.DataFrame
        One row per run (index ``run``): :data:`COST_COLUMNS` for an :class:`Objective`
        (see :func:`wmrctl.analysis.tuning.evaluate_cases`), :data:`COST_COLUMNS_V2` for an
        :class:`ObjectiveV2` (the parts of a diverged run are 0, as v1's).

    Raises
    ------
    TypeError
        For an objective of another type.
    """
    v2 = type(check_objective(objective)) is ObjectiveV2
    ref, v_scale, w_scale, v_lim, w_lim = _scales(scenario)
    t = np.asarray(time, dtype=float)
    sig = signals
    tt = t[:, None]
    T = float(t[-1] - t[0])
    diverged_at = np.atleast_1d(np.asarray(diverged_at, dtype=float))
    n = diverged_at.size
    with np.errstate(invalid="ignore"):
        err = np.hypot(ref.x[:, None] - sig["x"], ref.y[:, None] - sig["y"])
        itae = trapezoid(tt * err, t)
        iae = trapezoid(err, t)
        effort = trapezoid(
            ((sig["v"] - ref.v[:, None]) / v_scale) ** 2
            + ((sig["w"] - ref.w[:, None]) / w_scale) ** 2,
            t,
        )
        over_v = np.maximum(0.0, np.abs(sig["v_cmd"]) - v_lim)
        over_w = np.maximum(0.0, np.abs(sig["w_cmd"]) - w_lim)
        excess = trapezoid((over_v / v_scale) ** 2 + (over_w / w_scale) ** 2, t)
        saturated = np.mean((over_v > 0) | (over_w > 0), axis=0)
        steady = t >= t[-1] - scenario.metrics.steady_fraction * T
        rmse_ss = np.sqrt(np.mean(err[steady] ** 2, axis=0))
        maxabs = np.max(err, axis=0)
    parts = {"itae": itae, "effort": effort, "excess": excess}
    extra = (
        _v2_parts(scenario, t, sig, objective, ref, v_scale, w_scale, v_lim, w_lim) if v2 else {}
    )
    diverged = np.isfinite(diverged_at)
    ref_xy = {"x_ref": ref.x, "y_ref": ref.y}
    if bounds is None:
        bounds = np.full(n, divergence_bound(scenario, ref_xy) if diverged.any() else 0.0)
    bounds = np.asarray(bounds, dtype=float)
    lost = np.where(diverged, 2.0 - (diverged_at - t[0]) / max(T, 1e-12), 0.0)
    penalty = np.where(diverged, bounds * T**2 / 2.0 * lost, 0.0)
    # A diverged run (or, defensively, any non-finite part) costs the penalty alone.
    bad = diverged | ~np.isfinite(itae + effort + excess + sum(extra.values(), 0.0))
    if (bad & ~diverged).any():
        bound_all = divergence_bound(scenario, ref_xy)
        penalty = np.where(bad & ~diverged, bound_all * T**2, penalty)
    parts = {k: np.where(bad, 0.0, v) for k, v in parts.items()}
    extra = {k: np.where(bad, 0.0, v) for k, v in extra.items()}
    cost = (
        parts["itae"]
        + objective.effort_weight * parts["effort"]
        + objective.limit_weight * parts["excess"]
        + penalty
    )
    if v2:
        cost = (
            cost
            + objective.heading_weight * extra["heading"]
            + objective.limit_weight * extra["own_excess"]
            + objective.limit_time_weight * extra["limit_time"]
            + objective.rate_weight * extra["rate"]
        )
    return pd.DataFrame(
        {
            "cost": cost,
            **parts,
            "penalty": penalty,
            "iae_pos": np.where(bad, np.nan, iae),
            "maxabs_pos": np.where(bad, np.nan, maxabs),
            "rmse_ss_pos": np.where(bad, np.nan, rmse_ss),
            "saturated": np.where(bad, np.nan, saturated),
            **extra,
        },
        index=pd.RangeIndex(n, name="run"),
    )


def _v2_parts(scenario, t, sig, objective, ref, v_scale, w_scale, v_lim, w_lim) -> dict:
    """ITAE_θ, S_own, L and R of every run (module docstring), each of shape (R,)."""
    tt = t[:, None]
    shape = np.shape(sig["v"])
    zero = np.zeros(shape)
    own_v = np.broadcast_to(np.asarray(sig.get("own_excess_v", zero), dtype=float), shape)
    own_w = np.broadcast_to(np.asarray(sig.get("own_excess_w", zero), dtype=float), shape)
    keep = 1.0 - objective.limit_tolerance
    dt = scenario.simulation.dt
    with np.errstate(invalid="ignore"):
        e_theta = np.abs(wrap_angle(ref.theta[:, None] - sig["theta"]))
        heading = trapezoid(tt * e_theta, t)
        own = trapezoid((own_v / v_scale) ** 2 + (own_w / w_scale) ** 2, t)
        at_v = (np.abs(sig["v"]) >= keep * v_lim) | (own_v > 0)
        at_w = (np.abs(sig["w"]) >= keep * w_lim) | (own_w > 0)
        limit_time = np.mean(at_v | at_w, axis=0)
        # The sent command is held over each sample: its rate is the jump over the interval.
        h = np.diff(t)[:, None]
        rate_v = np.diff(sig["v"], axis=0) / h / (v_scale / dt)
        rate_w = np.diff(sig["w"], axis=0) / h / (w_scale / dt)
        rate = np.sum((rate_v**2 + rate_w**2) * h, axis=0)
    # A NaN sample (a divergence) leaves L finite: make it NaN too, so the run is "bad".
    finite = np.all(np.isfinite(sig["v"]) & np.isfinite(sig["w"]), axis=0)
    limit_time = np.where(finite, limit_time, np.nan)
    return {"heading": heading, "own_excess": own, "limit_time": limit_time, "rate": rate}
