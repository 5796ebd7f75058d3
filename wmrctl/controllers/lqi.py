"""LQI: the LQR baseline with integral states of e_x and e_y, registered as "lqi".

The linear analogue of integral action (K. J. Åström, R. M. Murray, *Feedback Systems*,
Princeton University Press, 2008, §6.4 "Integral action": augment the state with the integral
of the error to be rejected and design the state feedback on the augmented model; K. Ogata,
*Discrete-Time Control Systems*, 2nd ed., 1995, ch. 8 for the discrete LQR). The error model,
its ZOH discretisation, the design speed floor ``v_min`` and the gain schedule are the ``lqr``
baseline's (:mod:`wmrctl.controllers.lqr`: :func:`~wmrctl.controllers.lqr.zoh`,
:class:`~wmrctl.controllers.lqr.LqrSetup`, :func:`~wmrctl.controllers.lqr.batch_gains`); only
the model is augmented, here.

Augmented model
---------------
With the integrals ``σ_x = ∫e_x dt``, ``σ_y = ∫e_y dt`` [m·s], summed by forward Euler over
the sample as every integrator of wmrctl (``σ_{k+1} = σ_k + dt C e_k``, ``C = [I₂ 0]``)::

    [e; σ]_{k+1} = A_a [e; σ]_k + B_a δu_k,   A_a = [[A_d, 0], [dt C, I₂]],   B_a = [[B_d], [0]],

and ``δu_k = −K_a [e; σ]_k``, ``K_a = dlqr(A_a, B_a, diag(q, q_i), diag(r))`` at each sample's
(v_r, w_r) (``v = v_r cos e_θ + δv``, ``w = w_r + δw``, as ``lqr``). The pair is stabilisable
wherever ``lqr``'s is (at the design speed v_d ≠ 0): ``[[A, B], [C, 0]]`` has full rank 5, so
the two integrators add no uncontrollable mode at z = 1. No integral of e_θ: along a reference
of constant (v_r, w_r) the linearised errors obey ``v_r e_θ = ė_y + w_r e_x``, so a third
integrator would be a combination of the other two and the error model's own states (a mode
at z = 1 that no input moves; see :mod:`wmrctl.controllers.integral_backstepping`).

Why integral action
-------------------
A constant model error Δ (the robot realises (1 + Δ) times the command) or a constant drift
leaves ``lqr`` a standing error: its feedback must supply the missing speed from a constant e.
Here the integrals supply it and the error decays to zero (internal-model principle), the job
∫e_x does in the paper's controller and the two integrals do in ``integral_backstepping``.

Anti-windup
-----------
As the other integrating controllers (the paper's ∫e_x, ``integral_backstepping``): a **clamp**
of each integral state, ``|σ_x| ≤ sigma_max_x``, ``|σ_y| ≤ sigma_max_y`` [m·s], so the law is
exactly the linear LQI inside the bound and the comparison differs in the law, not in the
windup handling. The default 1 m·s is several times what rejecting |Δ| ≤ 0.2 needs on the
built-in lemniscate with the default weights (|σ_x| peaks near 0.3 m·s there).

Weights
-------
Per sample, as ``lqr``'s; defaults ``q = (1, 10, 1)``, ``r = (1, 1)`` (``lqr``'s) and
``q_i = (0.1, 1)`` 1/(m·s)² — per metre-second a tenth of the weight of e_x, e_y per metre: the
integral poles come out a few times slower than the proportional ones (at v_r = 0.5 m/s on a
line the two integral poles are near −0.33 rad/s, the others near −1), as an integrator should
be.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario.schema import Pair, Section, Triple, between, gt, key, le
from . import lqr
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

#: The integral states [m·s], in the controller's state (named).
STATES = ("sigma_x", "sigma_y")
#: The weights of the augmented design, Q's then R's (gain names).
WEIGHTS = ("q_x", "q_y", "q_theta", "qi_x", "qi_y", "r_v", "r_w")

_WEIGHT_RANGE = between(1e-6, 1e6)


def augmented_zoh(v_ref, w_ref, dt):
    """``(A_a, B_a)``: :func:`wmrctl.controllers.lqr.zoh` augmented with σ_x, σ_y (module
    docstring); broadcasts over ``v_ref``, ``w_ref``.

    Returns
    -------
    Aa : numpy.ndarray, shape (..., 5, 5)
    Ba : numpy.ndarray, shape (..., 5, 2)
    """
    Ad, Bd = lqr.zoh(v_ref, w_ref, dt)
    shape = Ad.shape[:-2]
    Aa = np.zeros(shape + (5, 5))
    Aa[..., :3, :3] = Ad
    Aa[..., 3, 0] = dt
    Aa[..., 4, 1] = dt
    Aa[..., 3, 3] = 1.0
    Aa[..., 4, 4] = 1.0
    Ba = np.zeros(shape + (5, 2))
    Ba[..., :3, :] = Bd
    return Aa, Ba


#: The design model of ``lqi`` for the ``lqr`` schedule (:class:`~wmrctl.controllers.lqr.LqrSetup`).
# "doubling": no anchors (the schedule of a far-off weight set costs 2-3x less than anchored).
LQI_MODEL = lqr.DesignModel("lqi", WEIGHTS, augmented_zoh, schedule="doubling")


@dataclass(frozen=True)
class LqiConfig(Section):
    """LQR with integral states: du = -K_a(v_r, w_r) [e; sigma], K_a = dlqr(A_a, B_a, Q, R)."""

    q: Triple = key(
        (1.0, 10.0, 1.0),
        "1/m^2, 1/m^2, 1/rad^2",
        "state weights on [e_x, e_y, e_theta] (per sample), as lqr's q",
        _WEIGHT_RANGE,
        components=("x", "y", "theta"),
    )
    qi: Pair = key(
        (0.1, 1.0),
        "1/(m*s)^2, 1/(m*s)^2",
        "weights on the integral states [sigma_x, sigma_y] = [int e_x dt, int e_y dt]",
        _WEIGHT_RANGE,
        components=("x", "y"),
    )
    r: Pair = key(
        (1.0, 1.0),
        "s^2/m^2, s^2/rad^2",
        "input weights R = diag(r) on [dv, dw] (per sample), as lqr's r",
        _WEIGHT_RANGE,
        components=("v", "w"),
    )
    sigma_max: Pair = key(
        (1.0, 1.0),
        "m*s, m*s",
        "anti-windup clamp of the integral states |sigma_x|, |sigma_y|",
        gt(0),
        components=("x", "y"),
    )
    v_min: float = key(
        0.05,
        "m/s",
        "design speed floor: the gain is designed at max(|v_r|, v_min) (controllable at a stop)",
        gt(0),
        le(100),
        per_run=False,
    )


def setup(config, context):
    """``lqr``'s schedule on the augmented model (:class:`~wmrctl.controllers.lqr.LqrSetup`)."""
    return lqr.LqrSetup(config, context, LQI_MODEL)


def lqi(e, sigma, v_ref, w_ref, K):
    """``v = v_r cos e_θ + δv``, ``w = w_r + δw``, ``δu = −K_a [e; σ]``; K (2, 5) or (R, 2, 5).

    Returns
    -------
    v, w, dv, dw : numpy.ndarray
        Command [m/s], [rad/s] and its feedback part.
    """
    x = np.concatenate([np.asarray(e, dtype=float), np.asarray(sigma, dtype=float)], axis=-1)
    du = -np.einsum("...ij,...j->...i", K, x)
    dv, dw = du[..., 0], du[..., 1]
    return v_ref * np.cos(x[..., 2]) + dv, w_ref + dw, dv, dw


def law(step):
    """Feed-forward plus ``δu = −K_a(v_r, w_r) [e; σ]`` (:func:`lqi`), σ from the state; logs
    ``dv``, ``dw`` and the integral states it used, ``int_e_x``, ``int_e_y`` [m·s]."""
    r = step.reference
    K = step.setup.gain(step.t, float(r.v), float(r.w), lqr.weights_of(step.gains, WEIGHTS))
    sigma = step.state.span("sigma_x", "sigma_y")
    v, w, dv, dw = lqi(step.error, sigma, r.v, r.w, K)
    return Command(v, w, {"dv": dv, "dw": dw, "int_e_x": sigma[..., 0], "int_e_y": sigma[..., 1]})


def update(step, sent):
    """``σ ← clip(σ + dt (e_x, e_y), ±sigma_max)``: forward Euler, clamped (anti-windup)."""
    g = step.gains
    return {
        "sigma_x": np.clip(step.state["sigma_x"] + step.dt * step.e_x,
                           -g["sigma_max_x"], g["sigma_max_x"]),
        "sigma_y": np.clip(step.state["sigma_y"] + step.dt * step.e_y,
                           -g["sigma_max_y"], g["sigma_max_y"]),
    }  # fmt: skip


def linearization(g, s, v_ref, w_ref):
    """About zero error and zero integrals (inside the clamp): ``δu = −K_e δe − K_σ σ``,
    ``σ ← σ + dt C δe`` (continuous time ``dσ/dt = C δe``); K_a by
    :func:`~wmrctl.controllers.lqr.batch_gains` on the augmented model (one weight set)."""
    weights = lqr.weights_of(g, WEIGHTS)
    if weights.ndim != 1:
        raise ValueError("lqi linearization: one weight set (scalar gains) at a time")
    v_ref, w_ref = np.broadcast_arrays(np.asarray(v_ref, float), np.asarray(w_ref, float))
    K = lqr.batch_gains(v_ref.ravel(), w_ref.ravel(), weights, s.dt, s.v_min, LQI_MODEL)
    K = K.reshape(v_ref.shape + (2, 5))
    shape = v_ref.shape
    G_c = np.zeros(shape + (2, 3))
    G_c[..., 0, 0] = 1.0
    G_c[..., 1, 1] = 1.0
    F = np.broadcast_to(np.eye(2), shape + (2, 2)).copy()
    return Linearization(-K[..., :3], -K[..., 3:], F, s.dt * G_c, STATES,
                         np.zeros(shape + (2, 2)), G_c)  # fmt: skip


_WEIGHT_DOC = (
    "; only the ratio of Q to R sets K (scaling both leaves it unchanged), so r_v stays fixed "
    "and the others span 1e-2..1e4 on a log scale (six decades of relative weight), as lqr's"
)

CONTROLLER = Controller(
    name="lqi",
    config=LqiConfig,
    law=law,
    update=update,
    setup=setup,
    states=STATES,
    signals=("dv", "dw", "int_e_x", "int_e_y"),
    prefix="lqi",
    version="1",
    presentation=Presentation(
        label="LQI (LQR with integral action)",
        style={"color": "tab:cyan", "linestyle": (0, (5, 2, 1, 2)), "linewidth": 1.5},
        citation=(
            "discrete LQR (control.dlqr) on the ZOH error model of eq. (5) augmented with the "
            "integrals of e_x and e_y, gain-scheduled per sample; Astrom and Murray, Feedback "
            "Systems, Princeton UP 2008, sec. 6.4 (integral action); Klancar et al., Wheeled "
            "Mobile Robotics, 2017, sec. 3.3"
        ),
    ),
    tunables=(
        Tunable("q_x", "q", 1e-2, 1e4, True, "Q weight on e_x" + _WEIGHT_DOC, index=0),
        Tunable("q_y", "q", 1e-2, 1e4, True, "Q weight on e_y" + _WEIGHT_DOC, index=1),
        Tunable("q_theta", "q", 1e-2, 1e4, True, "Q weight on e_theta" + _WEIGHT_DOC, index=2),
        Tunable("qi_x", "qi", 1e-4, 1e4, True,
                "Q weight on sigma_x = int e_x dt" + _WEIGHT_DOC + "; down to 1e-4, where the "
                "integral pole is slower than a lap of the paper's lemniscate", index=0),
        Tunable("qi_y", "qi", 1e-4, 1e4, True,
                "Q weight on sigma_y = int e_y dt" + _WEIGHT_DOC + "; down to 1e-4, as qi_x",
                index=1),
        Tunable("r_w", "r", 1e-2, 1e4, True, "R weight on dw" + _WEIGHT_DOC, index=1),
    ),
    analysis=AnalysisHooks(linearization=linearization),
)  # fmt: skip
