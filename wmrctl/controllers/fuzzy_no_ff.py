"""Ablation "fuzzy_no_ff": the proposed controller without eq. (9)'s correction (γ1 = γ2 = 0).

``v = v_r·cos e_θ + v_fb``, ``w = w_r + w_fb``: the paper's fuzzy feedback (eqs. 10-13,
Tables I-II, :mod:`wmrctl.controllers.fuzzy`) on the plain reference feed-forward, i.e. eq. (9)
with its delayed velocity error weighted by zero. Beside ``fuzzy`` it says how much of the
proposed controller's result its eq. (9) feed-forward makes: the FLC feedback alone. γ is fixed
at 0 (no key, not tunable); every other key is ``[fuzzy]``'s, with the same defaults and bounds,
and the law calls the same functions, so with γ = 0 ``fuzzy`` and ``fuzzy_no_ff`` give the same
numbers bit for bit (tested). Its state is ∫e_x only: without a velocity error the feed-forward
needs no memory. It reports the same own-saturation diagnostics (``own_excess_v``,
``own_excess_w``, :func:`wmrctl.controllers.fuzzy.own_excess`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.fuzzy import MIN_SIGMA
from ..scenario.schema import Quad, Section, ge, gt, key
from . import fuzzy
from .signals import Command
from .spec import AnalysisHooks, Controller, Presentation
from .step import OWN_EXCESS_SIGNALS


@dataclass(frozen=True)
class FuzzyNoFFConfig(Section):
    """The fuzzy feedback without eq. (9): v = v_r cos e_th + v_fb, w = w_r + w_fb (an ablation)."""

    kv: float = key(1.0, "m/s", "output gain of FLC 1, v_fb", ge(0))
    kw: float = key(3.0, "rad/s", "output gain of FLC 2, w_fb", ge(0))
    input_scale: Quad = key(
        (0.5, 1.0, 0.5, 1.0),
        "m, m*s, m, rad",
        "scales of [e_x, int e_x, e_y, e_theta] mapped to [-1, 1]",
        gt(0),
        components=("ex", "iex", "ey", "etheta"),
    )
    sigma: float = key(
        0.15, "", "width of the input Gaussians, normalised units", ge(MIN_SIGMA), per_run=False
    )
    integral_limit: float = key(
        1.0, "", "anti-windup bound on int e_x, in units of its scale", gt(0)
    )


STATES = ("int_e_x",)


def setup(config, context):
    """The two FLCs of :func:`wmrctl.controllers.fuzzy.make_flcs` (no eq. (9) mode: "none")."""
    flc_v, flc_w = fuzzy.make_flcs(config)
    return fuzzy.FuzzySetup(flc_v, flc_w, "none", context.dt, flc_v.slopes(), flc_w.slopes())


def law(step):
    """``u = (v_r cos e_θ, w_r) + u_fb``: eq. (8) with eq. (9) at γ = 0."""
    g, s, r, e = step.gains, step.setup, step.reference, step.error
    int_ex, scale = step.state["int_e_x"], fuzzy.input_scale(g)
    v_ff, w_ff = r.v * np.cos(step.e_theta), r.w
    v_fb, w_fb = fuzzy.fuzzy_feedback(e, int_ex, s.flc_v, s.flc_w, g["kv"], g["kw"], scale)
    own_v, own_w = fuzzy.own_excesses(e, int_ex, s, g["kv"], g["kw"], scale)
    logged = {"v_ff": v_ff, "w_ff": w_ff, "v_fb": v_fb, "w_fb": w_fb}
    logged.update(own_excess_v=own_v, own_excess_w=own_w)
    return Command(v_ff + v_fb, w_ff + w_fb, logged)


def update(step, sent):
    """Integrate e_x (forward Euler, clamped: :func:`wmrctl.controllers.fuzzy.integral_update`)."""
    g, s = step.gains, step.setup
    limit = g["integral_limit"] * g["input_scale_iex"]
    return {"int_e_x": fuzzy.integral_update(step.state["int_e_x"], step.e_x, s.dt, limit)}


CONTROLLER = Controller(
    name="fuzzy_no_ff",
    config=FuzzyNoFFConfig,
    law=law,
    update=update,
    setup=setup,
    states=STATES,
    signals=fuzzy.SIGNALS,
    diagnostics=OWN_EXCESS_SIGNALS,
    prefix="fznoff",
    presentation=Presentation(
        label="fuzzy, no eq. (9) (ablation)",
        style={"color": "tab:cyan", "linewidth": 1.2, "linestyle": "--"},
        citation=(
            "wmrctl's ablation of the proposed controller: eqs. (8), (10)-(13) with eq. (9) at "
            "gamma_1 = gamma_2 = 0"
        ),
    ),
    # The proposed controller's tunables without gamma, with the same bounds and reasons.
    tunables=tuple(t for t in fuzzy.CONTROLLER.tunables if t.key != "gamma"),
    analysis=AnalysisHooks(
        # fuzzy's linearisation: there the feed-forward contributes v_r cos e_θ only, as here.
        linearization=fuzzy.linearization,
        notes=fuzzy.linearization_notes,
    ),
)
