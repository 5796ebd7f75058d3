"""Linear feedback on the posture error with a speed-scheduled gain: the textbook baseline.

G. Klančar, A. Zdešar, S. Blažič, I. Škrjanc, *Wheeled Mobile Robotics: From Fundamentals
Towards Autonomous Systems*, Butterworth-Heinemann 2017, §3.3 (trajectory tracking, linear
controller); the law goes back to C. Samson, "Time-varying feedback stabilization of car-like
wheeled mobile robots", Int. J. Robotics Research 12(1), 1993::

    v = v_r cos e_θ + k_1 e_x,
    w = w_r + k_2 v_r e_y + k_3 e_θ,
    k_1 = k_3 = 2 ζ sqrt(w_r² + g v_r²),   k_2 = g.

The design follows from the error dynamics of eq. (5) linearised about zero error along a
reference of constant (v_r, w_r): ``ė_x = w_r e_y − δv``, ``ė_y = −w_r e_x + v_r e_θ``,
``ė_θ = −δw``. With the law above the characteristic polynomial is
``(s + 2ζa)(s² + 2ζa s + a²)`` with ``a = sqrt(w_r² + g v_r²)``: one real pole and a pair of
natural frequency a and damping ζ, for every (v_r, w_r) except standstill. The gains are
scheduled per sample from the reference's v_r, w_r, so they follow the lemniscate's changing
speed and curvature. Stateless; like Kanayama's law it has no integral action, so a constant
model error Δ leaves it a steady error.

Defaults: ζ = 0.7 (the usual well-damped choice) and g = 10 1/m², so that on a straight line
the lateral loop's natural frequency v_r·sqrt(g) equals that of the backstepping baseline
(k_y = 10 1/m²): the two differ in the damping and in the scheduling of the gains, not in
stiffness. Like every wmrctl baseline it deserves ``wmrctl tune`` before a fair comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario.schema import Section, gt, key
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable


@dataclass(frozen=True)
class LinearConfig(Section):
    """Linear law v = v_r cos e_th + k1 e_x, w = w_r + g v_r e_y + k1 e_th, k1 = 2 zeta w_n."""

    zeta: float = key(0.7, "", "damping ratio of the linearised error dynamics", gt(0))
    g: float = key(
        10.0,
        "1/m^2",
        "k2 = g; the lateral natural frequency is w_n = sqrt(w_r^2 + g v_r^2)",
        gt(0),
    )


def scheduled_gain(v_ref, w_ref, zeta, g):
    """``k_1 = k_3 = 2 ζ sqrt(w_r² + g v_r²)`` [1/s] for the reference sample's (v_r, w_r)."""
    return 2.0 * zeta * np.sqrt(w_ref * w_ref + g * v_ref * v_ref)


def linear(e, v_ref, w_ref, zeta, g):
    """The linear tracking law of Klančar et al. (2017), §3.3.

    Parameters
    ----------
    e : array_like, shape (..., 3)
        Posture error ``[e_x, e_y, e_theta]`` (eq. 4).
    v_ref, w_ref : float or array_like
        Reference velocities [m/s], [rad/s].
    zeta, g : float or array_like
        Damping ratio [-] and k_2 [1/m²].

    Returns
    -------
    v, w, k1 : numpy.ndarray
        Command [m/s], [rad/s] and the scheduled gain k_1 = k_3 [1/s].
    """
    e = np.asarray(e, dtype=float)
    ex, ey, eth = e[..., 0], e[..., 1], e[..., 2]
    k1 = scheduled_gain(v_ref, w_ref, zeta, g)
    v = v_ref * np.cos(eth) + k1 * ex
    w = w_ref + g * v_ref * ey + k1 * eth
    return v, w, k1


def law(step):
    g = step.gains
    v, w, k1 = linear(step.error, step.reference.v, step.reference.w, g["zeta"], g["g"])
    return Command(v, w, {"k1": k1})


def linearization(g, s, v_ref, w_ref):
    """``δu = [[k_1, 0, 0], [0, g v_r, k_1]] δe`` about zero error (k_1 scheduled); no state.

    ∂(v_r cos e_θ)/∂e_θ = −v_r sin e_θ vanishes at e_θ = 0, and the schedule depends on the
    reference only, not on the error, so the law is exactly linear in e_x, e_y, e_θ there.
    """
    v_ref = np.asarray(v_ref, dtype=float)
    w_ref = np.asarray(w_ref, dtype=float)
    shape = np.broadcast_shapes(v_ref.shape, w_ref.shape, np.shape(g["zeta"]), np.shape(g["g"]))
    k1 = scheduled_gain(v_ref, w_ref, g["zeta"], g["g"])
    D = np.zeros(shape + (2, 3))
    D[..., 0, 0] = k1
    D[..., 1, 1] = g["g"] * v_ref
    D[..., 1, 2] = k1
    return Linearization.static(D)


CONTROLLER = Controller(
    name="linear",
    config=LinearConfig,
    law=law,
    signals=("k1",),
    prefix="lin",
    version="1",
    presentation=Presentation(
        label="linear (Klančar et al.)",
        style={"color": "tab:green", "linestyle": "-.", "linewidth": 1.5},
        citation=(
            "Klančar, Zdešar, Blažič, Škrjanc, Wheeled Mobile Robotics, Butterworth-Heinemann "
            "2017, §3.3 (linear tracking controller); Samson, Int. J. Robotics Research 12(1), "
            "1993"
        ),
    ),
    tunables=(
        Tunable("zeta", "zeta", 0.2, 2.0, False,
                "zeta: damping ratio of the designed error dynamics; under a decade of useful "
                "values (0.2 rings, 2 is twice critical), so a linear scale"),
        Tunable("g", "g", 0.5, 500.0, True,
                "g = k2 [1/m^2]: the lateral natural frequency per unit speed squared, "
                "(omega_n / v_r)^2; it spans decades, so a log scale. At v_r = 0.5 m/s the "
                "bounds give omega_n from 0.35 to 11 rad/s, well below the 100 rad/s of the "
                "paper's dt = 0.01 s"),
    ),
    analysis=AnalysisHooks(linearization=linearization),
)  # fmt: skip
