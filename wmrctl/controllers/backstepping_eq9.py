"""Ablation "backstepping_eq9": Kanayama's backstepping with the paper's eq. (9) feed-forward.

Kanayama's law (:mod:`wmrctl.controllers.backstepping`) is a feed-forward
``(v_r·cos e_θ, w_r)`` plus a feedback; here the feed-forward is the proposed controller's
eq. (9) instead::

    v = v_ff + k_x·e_x,                 v_ff = v_r·cos e_θ + γ1·v_e(k−1)
    w = w_ff + v_r·(k_y·e_y + k_θ·sin e_θ),   w_ff = w_r + γ2·w_e(k−1)

with the delayed velocity error v_e, w_e of eq. (9) computed by the same code as ``fuzzy``'s
(:func:`wmrctl.controllers.fuzzy.eq9`: ``velocity_error`` "measured" — the previous command
minus the velocity realised between the last two measured poses — or "literal", and the same
``velocity_filter``), so the physics is in one place. Beside ``backstepping`` and ``fuzzy`` it
separates what eq. (9) brings from what the fuzzy feedback brings. The v_r multiplying k_y and
k_θ stays the reference's: it schedules the feedback's gains, it is not feed-forward.

With γ = 0, or on a plant that realises the held command exactly (Δ = 0, no disturbance, no
pose noise: the measured velocity error vanishes up to rounding), it is Kanayama's law (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..scenario.schema import Pair, Section, ge, key
from . import backstepping, fuzzy
from .signals import Command
from .spec import AnalysisHooks, Controller, Presentation


@dataclass(frozen=True)
class BacksteppingEq9Config(Section):
    """Kanayama's feedback on the paper's eq. (9) feed-forward (an ablation)."""

    kx: float = key(1.0, "1/s", "gain on e_x", ge(0))
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r", ge(0))
    ktheta: float = key(3.0, "1/m", "gain on sin e_theta, times v_r", ge(0))
    gamma: Pair = key(
        (0.5, 0.5), "", "feed-forward weights [gamma_v, gamma_w] of eq. (9)", ge(0),
        components=("v", "w"),
    )  # fmt: skip
    velocity_error: str = key(
        "measured",
        "",
        "velocity error of eq. (9): commanded - achieved, or as printed",
        choices=fuzzy.VELOCITY_ERROR_MODES,
    )
    velocity_filter: float = key(
        0.0,
        "s",
        "time constant of the first-order filter on the velocity error of eq. (9) (0: none)",
        ge(0),
    )


@dataclass(frozen=True)
class Eq9Setup:
    """What :func:`wmrctl.controllers.fuzzy.eq9` reads of a run: the mode and dt [s]."""

    mode: str
    dt: float


def setup(config, context):
    """The eq. (9) mode and the sample time."""
    return Eq9Setup(config.velocity_error, context.dt)


def initial_state(q0, config):
    """No motion and no command before the first sample: v_e(−1) = 0."""
    return fuzzy.feedforward_initial_state(q0)


def law(step):
    """Eq. (9)'s feed-forward plus Kanayama's feedback.

    The feedback is :func:`wmrctl.controllers.backstepping.kanayama_feedback`.
    """
    g = step.gains
    v_ff, w_ff, v_e, w_e = fuzzy.eq9(step)
    v_fb, w_fb = backstepping.kanayama_feedback(
        step.error, step.reference.v, g["kx"], g["ky"], g["ktheta"]
    )
    logged = {"v_ff": v_ff, "w_ff": w_ff, "v_e": v_e, "w_e": w_e}
    return Command(v_ff + v_fb, w_ff + w_fb, logged)


def update(step, sent):
    """The feed-forward's memory (:func:`wmrctl.controllers.fuzzy.eq9_update`)."""
    return fuzzy.eq9_update(step, sent)


def tracking_state(r_prev, r, config):
    """Perfect tracking: the previous reference pose and velocity, no velocity error."""
    return fuzzy.feedforward_tracking_state(r_prev)


def _gamma_tunables():
    return tuple(t for t in fuzzy.CONTROLLER.tunables if t.key == "gamma")


CONTROLLER = Controller(
    name="backstepping_eq9",
    config=BacksteppingEq9Config,
    law=law,
    update=update,
    setup=setup,
    states=fuzzy.FEEDFORWARD_STATES,
    initial_state=initial_state,
    signals=("v_ff", "w_ff"),
    diagnostics=("v_e", "w_e"),
    prefix="bseq9",
    presentation=Presentation(
        label="backstepping + eq. (9) (ablation)",
        style={"color": "tab:pink", "linewidth": 1.2, "linestyle": "--"},
        citation=(
            "wmrctl's ablation: Kanayama, Kimura, Miyazaki, Noguchi, ICRA 1990, with the "
            "proposed controller's eq. (9) feed-forward"
        ),
    ),
    # Backstepping's tunables and the proposed controller's gamma, with their bounds and reasons.
    tunables=(*backstepping.CONTROLLER.tunables, *_gamma_tunables()),
    analysis=AnalysisHooks(
        # On the nominal plant the measured velocity error vanishes along every trajectory, so
        # the linearisation is Kanayama's (the memory does not enter it).
        linearization=backstepping.linearization,
        tracking_state=tracking_state,
        pose_states=(("x_prev", -1),),
        notes=backstepping.linearization_notes,
    ),
)
