"""Kanayama's backstepping tracking law: the paper's "standard backstepping controller".

Y. Kanayama, Y. Kimura, F. Miyazaki, T. Noguchi, "A stable tracking control method for an
autonomous mobile robot", IEEE ICRA 1990::

    v = v_r cos e_θ + k_x e_x,        w = w_r + v_r (k_y e_y + k_θ sin e_θ).

Stateless. The paper does not state its gains; the defaults (k_x = 1, k_y = 10, k_θ = 3) are
wmrctl's choice, and ``wmrctl tune`` / ``wmrctl bench`` give it a fair tuning.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario.schema import Section, ge, key
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable


@dataclass(frozen=True)
class BacksteppingConfig(Section):
    """Kanayama-type law v = v_r cos e_th + kx e_x, w = w_r + v_r (ky e_y + ktheta sin e_th)."""

    kx: float = key(1.0, "1/s", "gain on e_x", ge(0))
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r", ge(0))
    ktheta: float = key(3.0, "1/m", "gain on sin e_theta, times v_r", ge(0))


def backstepping(e, v_ref, w_ref, kx, ky, ktheta):
    """Kanayama-type backstepping tracking law.

    ``v = v_ref·cos(e_theta) + k_x·e_x``, ``w = w_ref + v_ref·(k_y·e_y + k_theta·sin(e_theta))``.

    Returns
    -------
    v, w : numpy.ndarray
    """
    e = np.asarray(e, dtype=float)
    v_fb, w_fb = kanayama_feedback(e, v_ref, kx, ky, ktheta)
    return v_ref * np.cos(e[..., 2]) + v_fb, w_ref + w_fb


def kanayama_feedback(e, v_ref, kx, ky, ktheta):
    """The feedback part of Kanayama's law: ``(k_x·e_x, v_ref·(k_y·e_y + k_theta·sin e_theta))``.

    Its feed-forward ``(v_ref·cos e_theta, w_ref)`` is added by :func:`backstepping` (or, in the
    ``backstepping_eq9`` ablation, replaced by the paper's eq. (9)); ``v_ref`` here schedules the
    gains, as in Kanayama's law.

    Returns
    -------
    v_fb, w_fb : numpy.ndarray
    """
    e = np.asarray(e, dtype=float)
    return kx * e[..., 0], v_ref * (ky * e[..., 1] + ktheta * np.sin(e[..., 2]))


def law(step):
    """Kanayama's command (:func:`backstepping`); stateless."""
    g = step.gains
    v, w = backstepping(
        step.error, step.reference.v, step.reference.w, g["kx"], g["ky"], g["ktheta"]
    )
    return Command(v, w)


def linearization(g, s, v_ref, w_ref):
    """``δu = [[k_x, 0, 0], [0, v_r k_y, v_r k_θ]] δe`` about zero error; no state."""
    v_ref = np.asarray(v_ref, dtype=float)
    shape = np.broadcast_shapes(v_ref.shape, np.shape(w_ref))
    D = np.zeros(shape + (2, 3))
    D[..., 0, 0] = g["kx"]
    D[..., 1, 1] = v_ref * g["ky"]
    D[..., 1, 2] = v_ref * g["ktheta"]
    return Linearization.static(D)


def linearization_notes(g, s, v_ref, w_ref):
    """The closed-form sampled-data boundary of the (e_y, e_θ) pair where w_r = 0."""
    v_max = float(np.max(np.abs(v_ref))) if np.size(v_ref) else 0.0
    ky, kt = float(g["ky"]), float(g["ktheta"])
    dt_pair = 2.0 * kt / (v_max * ky) if ky > 0 and v_max > 0 else float("nan")
    return {
        "closed_loop": "Backstepping linearised: δu = [[k_x, 0, 0], [0, v_r k_y, v_r k_θ]] δe.",
        "sampled": (
            "For backstepping at a point with w_r = 0 the (e_y, e_θ) pair of Φ has "
            "|z|² = 1 − v_r k_θ dt + v_r² k_y dt²/2, which reaches 1 at dt = 2 k_θ / (v_r k_y) "
            f"whatever g (while the pair is complex): {dt_pair:.4g} s at the largest v_r."
        ),
        "values": {"pair_formula": dt_pair},
    }


CONTROLLER = Controller(
    name="backstepping",
    config=BacksteppingConfig,
    law=law,
    prefix="bs",
    presentation=Presentation(
        label="backstepping",
        style={"color": "tab:red", "linewidth": 1.5},
        citation=(
            "Kanayama, Kimura, Miyazaki, Noguchi, ICRA 1990 (the paper's standard backstepping)"
        ),
    ),
    tunables=(
        Tunable("kx", "kx", 0.05, 20.0, True, "k_x: along-track gain (the e_x loop's bandwidth)"),
        Tunable("ky", "ky", 0.1, 200.0, True, "k_y: cross-track gain, times v_r"),
        Tunable("ktheta", "ktheta", 0.05, 50.0, True, "k_theta: heading gain, times v_r"),
    ),
    analysis=AnalysisHooks(linearization=linearization, notes=linearization_notes),
)
