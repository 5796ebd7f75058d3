"""Kanayama + PI: Kanayama's tracking law with integral action, a design of this project.

Registered as ``integral_backstepping`` (the name of v1, kept so that v1 reproduces); shown as
"Kanayama + PI". It is *not* the controller of K. Bouzgou, B. Ibari, L. Benchikh,
Z. Ahmed-Foitih, "Integral backstepping approach for mobile robot control", TELKOMNIKA 15(3),
1173-1180, 2017, which motivated it: there a kinematic tracking law (Kanayama's:
Y. Kanayama et al., ICRA 1990) gives the velocities, and integral action combined with
backstepping in the robot's dynamic (torque) loop compensates the dynamic disturbances, so
that the robot realises the velocities it is asked for. wmrctl's plants are kinematic, with no
torque loop to put an integrator in, so this project puts PI action on the posture error
instead: the velocity error they have is the model error Δ (the
robot realises (1 + Δ) times the command), and what it leaves behind is a constant posture
error. So the integrators here act on the posture error, one per command channel::

    v = v_r cos e_θ + k_x e_x + ξ_v,                 ξ_v = k_ix ∫ e_x dt          [m/s]
    w = w_r + v_r (k_y e_y + k_θ sin e_θ + ξ_κ),     ξ_κ = k_iy ∫ v_r e_y dt      [1/m]

Which integrals, and why
------------------------
* **∫e_x in v.** Under Δ plain backstepping settles (on a line) at
  ``e_x = −Δ v_r / ((1 + Δ) k_x)``: its feedback must supply the missing speed from a standing
  along-track error. The integrator supplies it instead (``ξ_v → −Δ v_r / (1 + Δ)``) and
  e_x → 0. The paper's controller has the same ∫e_x (eq. 10).
* **∫e_y in w, over arc length.** On a curve Δ also scales the turn rate and the feedback must
  supply ``−Δ w_r / (1 + Δ)``. Linearised along a straight line, ``ė_y = v_r e_θ``,
  ``ė_θ = −δw``; in arc length σ (dσ = v_r dt) the lateral loop with ξ_κ is
  ``e_y''' + k_θ e_y'' + k_y e_y' + k_iy e_y = 0``, Hurwitz for ``k_iy < k_θ k_y`` *at every
  speed*. Integrating e_y over time instead (``k_iy v_r ∫e_y dt``) gives
  ``s³ + v_r k_θ s² + v_r² k_y s + v_r² k_iy``, unstable below ``v_r = k_iy / (k_θ k_y)``, and
  winds up while the reference stands still, when e_y cannot be corrected at all. The arc-length
  integral stops with the reference; ξ_κ is the curvature the integrator adds to the path.
* **No ∫e_θ.** Along any reference of constant (v_r, w_r) the linearised errors obey
  ``v_r e_θ = ė_y + w_r e_x``, so with ∫e_x present ``v_r ∫e_θ − e_y − w_r ∫e_x`` is constant:
  a third integrator would add an eigenvalue at exactly zero (a continuum of equilibria, never
  asymptotic stability) and no rejection that ∫e_y does not already give.

Two integrators for two commands are the fewest that reject a constant error of both
velocities (internal-model principle), the job the integral action of Bouzgou et al.'s dynamic
loop does there.

Discretisation and anti-windup
------------------------------
The integrals are forward-Euler sums of the sampled errors, ``ξ ← ξ + dt k_i (…)``, updated
after the command is computed (as the paper's ∫e_x), kept in command units so that a change of
k_i mid-run does not bump the command. Anti-windup is a **clamp** of each integral term,
``|ξ_v| ≤ v_int_max``, ``|ξ_κ| ≤ kappa_int_max``, rather than conditional integration. The
windup to fear here comes from large transient errors (the built-in scenario starts 0.7 m off
its reference and has no actuator limits), which integration conditioned on saturation would
not stop. The clamp is the same mechanism as the paper's controller uses for its ∫e_x, so the
comparison differs in the law, not in the windup handling, and it keeps the law exactly linear
inside the bound. The default bounds are what rejecting |Δ| ≤ 0.2 (the Monte Carlo range) can
need on the built-in lemniscate: |Δ| v_r / (1 − |Δ|) ≤ 0.13 m/s at its top speed 0.52 m/s
(v_int_max = 0.3 m/s), |Δ| κ / (1 − |Δ|) ≈ 1 1/m at its sharpest point, κ = 3.9 1/m
(kappa_int_max = 1 1/m). On the built-in run neither binds (ξ_v peaks at 0.12 m/s, ξ_κ at
0.33 1/m); they stop the windup of larger offsets, larger integral gains and saturated runs.

The other gains default to the backstepping baseline's (k_x = 1, k_y = 10, k_θ = 3), so this
controller is that baseline plus integral action. k_ix = 0.25 1/s² puts the along-track pair at
``s² + k_x s + k_ix = (s + 0.5)²`` (critically damped); k_iy = 5 1/m³ is a sixth of the
stability bound k_θ k_y = 30: per metre of path it moves the lateral pair from Kanayama's
−1.5 ± 2.8j to −1.2 ± 2.7j and adds one slow real pole at −0.58 (in time: −0.58 v_r 1/s).

Integral gains with a stated damping (``integral_gains = "damping"``)
---------------------------------------------------------------------
Tuned with k_ix free (``integral_gains = "direct"``, the default and v1's), the along-track loop
can ring: v1's tuned k_x = 0.653 1/s, k_ix = 17.2 1/s² give ζ_x = 0.079 (a 0.66 Hz ring). The
along-track loop linearised about zero error (``ξ_v`` inside its clamp) is, with
``δv = v − v_r cos e_θ = k_x e_x + ξ_v`` and ``dξ_v/dt = k_ix e_x``::

    ė_x = w_r e_y − δv = w_r e_y − k_x e_x − ξ_v,      ξ̇_v = k_ix e_x,

so on a line (w_r = 0, where e_x decouples from e_y and e_θ) its characteristic polynomial is::

    s² + k_x s + k_ix = s² + 2 ζ_x ω_x s + ω_x²,     ω_x = √k_ix,   ζ_x = k_x / (2 √k_ix).

With ``integral_gains = "damping"`` the gain ``zeta_x`` is searched instead of ``kix``, which is
derived, ``k_ix = (k_x / (2 ζ_x))²`` (:func:`integral_gain`; the ``kix`` key is then not used),
and ``zeta_x`` is bounded below by :data:`ZETA_MIN` = 0.5 (the pair's step response overshoots
16 % there, the usual lower limit of "well damped"). On a curve w_r couples e_x to e_y, and ζ_x
is the damping of the line's loop (of the e_x pair at small w_r). The lateral loop has no
analogous closed form: in arc length it is the cubic ``σ³ + k_θ σ² + k_y σ + k_iy``, whose
damping is not a function of k_iy alone; k_iy keeps its direct gain and the stability bound
``k_iy < k_θ k_y`` (above), in both modes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import layout
from ..scenario.schema import Section, ge, gt, key
from .backstepping import backstepping
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

#: Integral terms, in command units: ξ_v [m/s] is added to v, ξ_κ [1/m] to w / v_r.
STATES = ("xi_v", "xi_kappa")
#: ``integral_gains``: k_ix as given (v1), or derived from the along-track damping ζ_x.
INTEGRAL_GAIN_MODES = ("direct", "damping")
#: Lower bound of ``zeta_x`` (key and tunable): the stated minimum damping of the e_x loop.
ZETA_MIN = 0.5


@dataclass(frozen=True)
class IntegralBacksteppingConfig(Section):
    """Kanayama + PI: k_ix int e_x in v and v_r k_iy int v_r e_y dt in w, clamped."""

    kx: float = key(1.0, "1/s", "gain on e_x", ge(0))
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r", ge(0))
    ktheta: float = key(3.0, "1/m", "gain on sin e_theta, times v_r", ge(0))
    kix: float = key(0.25, "1/s^2", "gain on int e_x dt", ge(0))
    kiy: float = key(
        5.0, "1/m^3", "gain on int v_r e_y dt (times v_r); stable for kiy < ktheta ky", ge(0)
    )
    v_int_max: float = key(0.3, "m/s", "anti-windup clamp of the integral term in v", gt(0))
    kappa_int_max: float = key(
        1.0, "1/m", "anti-windup clamp of the integral term in w / v_r (a curvature)", gt(0)
    )
    integral_gains: str = key(
        "direct",
        "",
        "kix as given (direct), or kix = (kx / (2 zeta_x))^2 from the along-track damping "
        "(damping)",
        choices=INTEGRAL_GAIN_MODES,
    )
    zeta_x: float = key(
        1.0,
        "",
        "damping ratio of the along-track loop s^2 + kx s + kix (integral_gains = damping)",
        ge(ZETA_MIN),
    )


class IbsSetup:
    """What the law needs fixed per run: the sample time and the integral-gain mode.

    Attributes
    ----------
    dt : float
        Sample time [s].
    integral_gains : str
        ``"direct"`` or ``"damping"`` (:data:`INTEGRAL_GAIN_MODES`).
    """

    def __init__(self, dt, integral_gains="direct"):
        self.dt = float(dt)
        self.integral_gains = integral_gains


def integral_gain(g, mode):
    """The integral gain k_ix [1/s²]: the gain ``kix`` (``"direct"``) or ``(k_x / (2 ζ_x))²``
    (``"damping"``: the
    along-track loop s² + k_x s + k_ix then has damping ζ_x; module docstring)."""
    if mode == "damping":
        return (g["kx"] / (2.0 * g["zeta_x"])) ** 2
    return g["kix"]


def _dt_and_mode(s):
    # The setup (IbsSetup), or the sample time alone (a float: the direct mode).
    if isinstance(s, IbsSetup):
        return s.dt, s.integral_gains
    return s, "direct"


def law(step):
    """Kanayama's command plus the integral terms held in the state."""
    g, v_r = step.gains, step.reference.v
    v_bs, w_bs = backstepping(step.error, v_r, step.reference.w, g["kx"], g["ky"], g["ktheta"])
    xi_v, xi_kappa = step.state["xi_v"], step.state["xi_kappa"]
    w_int = v_r * xi_kappa
    return Command(v_bs + xi_v, w_bs + w_int, {"v_int": xi_v, "w_int": w_int})


def integral_update(z, e, v_ref, kix, kiy, v_int_max, kappa_int_max, dt):
    """Forward-Euler step of both integral terms, each clamped to its bound (anti-windup).

    Parameters
    ----------
    z : array_like, shape (..., 2)
        ``(ξ_v [m/s], ξ_κ [1/m])`` before the sample.
    e : array_like, shape (..., 3)
        The sample's posture error.
    v_ref : float
        Reference speed [m/s].
    kix, kiy, v_int_max, kappa_int_max : float or array_like
        Gains [1/s²], [1/m³] and clamps [m/s], [1/m].
    dt : float
        Sample time [s].

    Returns
    -------
    numpy.ndarray, shape (..., 2)
    """
    z = np.asarray(z, dtype=float)
    e = np.asarray(e, dtype=float)
    xi_v = np.clip(z[..., 0] + dt * kix * e[..., 0], -v_int_max, v_int_max)
    xi_kappa = np.clip(z[..., 1] + dt * kiy * v_ref * e[..., 1], -kappa_int_max, kappa_int_max)
    out = layout.empty(np.broadcast_shapes(xi_v.shape, xi_kappa.shape), len(STATES))
    out[..., 0], out[..., 1] = xi_v, xi_kappa
    return out


def setup(config, context):
    """The sample time and the integral-gain mode (:class:`IbsSetup`)."""
    return IbsSetup(context.dt, config.integral_gains)


def update(step, sent):
    """The integrals after the sample (:func:`integral_update`, k_ix by :func:`integral_gain`)."""
    g = step.gains
    dt, mode = _dt_and_mode(step.setup)
    return integral_update(step.state.array, step.error, step.reference.v,
                           integral_gain(g, mode), g["kiy"], g["v_int_max"], g["kappa_int_max"],
                           dt)  # fmt: skip


def linearization(g, s, v_ref, w_ref):
    """About zero error and zero integrals (inside the clamp, so the clamp plays no part).

    ``δv = k_x δe_x + ξ_v``, ``δw = v_r (k_y δe_y + k_θ δe_θ) + v_r ξ_κ``; the integrators
    ``ξ_v ← ξ_v + dt k_ix e_x``, ``ξ_κ ← ξ_κ + dt k_iy v_r e_y`` (``dξ/dt`` = the same
    without dt in continuous time). ``s`` is the setup (:class:`IbsSetup`) or the sample time
    (then k_ix is the gain ``kix``).
    """
    dt, mode = _dt_and_mode(s)
    kix = integral_gain(g, mode)
    v_ref = np.asarray(v_ref, dtype=float)
    gains = ("kx", "ky", "ktheta", "kiy")
    shape = np.broadcast_shapes(v_ref.shape, np.shape(w_ref), np.shape(kix),
                                *(np.shape(g[k]) for k in gains))  # fmt: skip
    D = np.zeros(shape + (2, 3))
    D[..., 0, 0] = g["kx"]
    D[..., 1, 1] = v_ref * g["ky"]
    D[..., 1, 2] = v_ref * g["ktheta"]
    H = np.zeros(shape + (2, 2))
    H[..., 0, 0] = 1.0
    H[..., 1, 1] = v_ref
    G_c = np.zeros(shape + (2, 3))
    G_c[..., 0, 0] = kix
    G_c[..., 1, 1] = g["kiy"] * v_ref
    F = np.broadcast_to(np.eye(2), shape + (2, 2)).copy()
    return Linearization(D, H, F, dt * G_c, STATES, np.zeros(shape + (2, 2)), G_c)


CONTROLLER = Controller(
    name="integral_backstepping",
    config=IntegralBacksteppingConfig,
    law=law,
    update=update,
    setup=setup,
    states=STATES,
    signals=("v_int", "w_int"),
    prefix="ibs",
    version="1",
    presentation=Presentation(
        label="Kanayama + PI",
        style={"color": "tab:purple", "linestyle": "--", "linewidth": 1.5},
        citation=(
            "this project's design: Kanayama, Kimura, Miyazaki, Noguchi, ICRA 1990 with PI "
            "action on the posture error (motivated by, but not, Bouzgou, Ibari, Benchikh, "
            "Ahmed-Foitih, Integral backstepping approach for mobile robot control, TELKOMNIKA "
            "15(3), 2017, whose integral action is in the torque loop)"
        ),
    ),
    tunables=(
        Tunable("kx", "kx", 0.05, 20.0, True, "k_x: along-track gain (the e_x loop's bandwidth)"),
        Tunable("ky", "ky", 0.1, 200.0, True, "k_y: cross-track gain, times v_r"),
        Tunable("ktheta", "ktheta", 0.05, 50.0, True, "k_theta: heading gain, times v_r"),
        Tunable("kix", "kix", 0.005, 20.0, True,
                "k_ix: integral gain of the along-track loop s^2 + kx s + kix; spans decades "
                "(log scale); kix = kx^2 / 4 is critical damping, so the bounds cover "
                "k_x from 0.14 to 9 at critical damping"),
        Tunable("kiy", "kiy", 0.05, 200.0, True,
                "k_iy: integral gain of the lateral loop in arc length; stable for "
                "kiy < ktheta ky (30 at the defaults), log scale over the same decades as ky"),
        Tunable("zeta_x", "zeta_x", ZETA_MIN, 2.0, False,
                "zeta_x: damping ratio of the along-track loop s^2 + kx s + kix with "
                "integral_gains = damping (kix = (kx / (2 zeta_x))^2 derived; searched only "
                "when named, in place of kix): from the stated minimum 0.5 (16 % overshoot) to "
                "2 (twice critical), a linear scale as linear's zeta", by_default=False),
    ),
    analysis=AnalysisHooks(linearization=linearization),
)  # fmt: skip
