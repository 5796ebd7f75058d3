"""The paper's controller, registered as "fuzzy": feed-forward (eq. 9) + fuzzy feedback (10-13).

Every function is plain NumPy over arrays with optional leading run axes; the python-control
blocks of the paper's Fig. 3 split (:mod:`wmrctl.systems.blocks`: feed-forward, fuzzy feedback,
summing junction), the direct loop, the batch engine and the step API all call these, so the
mathematics lives here once.

Paper-reading choices made here
-------------------------------
* **Table sign.** Tables I and II map (PL, PL) to NL, yet a positive e_x (reference ahead, eq. 4)
  needs *more* forward speed and a positive e_y or e_theta needs a positive turn rate. Both tables
  are odd-symmetric, ``FLC(−a, −b) = −FLC(a, b)``, so "the tables are written for the error
  robot − reference" and "the output gains are negative" are the same statement. We keep the
  tables exactly as printed, keep k_v, k_w > 0 and apply ``TABLE_SIGN = −1`` to the FLC outputs:
  ``v_fb = −k_v·FLC1(e_x/s_ex, ∫e_x/s_iex)``, ``w_fb = −k_w·FLC2(e_y/s_ey, e_theta/s_etheta)``.
  Linearised about zero error this gives e_x a PI law and the (e_y, e_theta) pair a stable
  second-order loop (see the README).
* **Delayed velocity error** (eq. 9). ``"measured"`` (default): v_e(k−1) is the velocity commanded
  at k−1 minus the velocity the robot realised over that sample, estimated from the poses q_{k−1},
  q_k (arc length / dt, heading change / dt). This is not wheel odometry, which integrates the
  encoders with the nominal wheel radius and would see neither Δ nor d(t): a real robot needs the
  external pose measurement the feedback already uses (see ``docs/paper-notes.md``).
  ``"literal"``: the printed v_e(k−1) = v_k(k−1) − v_fb(k−1), which by eq. (8) equals v_ff(k−1).
* **Integral anti-windup.** The FLC input ∫e_x is clipped to the universe anyway, so the integral
  state is clamped at ``integral_limit·s_iex``: integrating beyond what the FLC can see only
  delays recovery.

Additions of wmrctl (not in the paper)
--------------------------------------
* **Velocity-estimate filter** (``velocity_filter`` = τ [s], default 0: the unfiltered reading).
  Differencing two measured poses turns pose noise of RMS σ into a velocity estimate of RMS
  √2·σ/dt (1.4 m/s at 1 cm, dt = 0.01 s), which eq. (9) feeds back with gain γ. A practitioner
  low-passes it: the delayed velocity error is passed through the first-order lag
  ``τ·dv̄/dt = v_e − v̄``, discretised exactly for an input held over the sample (ZOH):
  ``v̄_k = v̄_{k−1} + α·(v_e(k−1) − v̄_{k−1})``, ``α = 1 − exp(−dt/τ)`` (:func:`lowpass_alpha`),
  and the same for w. The filter is linear, so filtering v_e = v_cmd − v̂ equals filtering the
  pose-difference estimate v̂ and the command it is compared with alike: both carry the same
  lag, and on a perfect plant the filtered error still vanishes (the linearisation is
  unchanged). With τ = 0 (α = 1) the raw value is used as is, bit for bit. For white pose noise
  the estimate's RMS is multiplied by ``α/√(2 − α)`` (:func:`filtered_noise_ratio`: the
  difference n_k − n_{k−1} is not white, which is why it is not the white-noise factor
  √(α/(2 − α))); at dt = 0.01 s, τ = 0.1 s gives 0.069 (1.4 m/s → 0.098 m/s). The price is a
  lag of τ in what the feed-forward sees of a model error. It applies in both modes.
* **Own saturation** (diagnostics ``own_excess_v`` [m/s], ``own_excess_w`` [rad/s], recorded
  only when asked: :data:`wmrctl.controllers.step.OWN_EXCESS_SIGNALS`). Each FLC's output lies
  in [−1, 1] (a convex combination of the singletons), so ``|v_fb| <= k_v`` and
  ``|w_fb| <= k_w`` whatever the error: the law saturates inside, where the robot's limiter
  never sees it. Its unsaturated small-signal extension is its linearisation at the origin
  with the inputs not clipped, ``k_v·|a_1·x_1 + a_2·x_2|`` with ``x_1 = e_x/s_ex``,
  ``x_2 = ∫e_x/s_iex`` and ``(a_1, a_2)`` the FLC's slopes at the origin
  (:meth:`wmrctl.core.fuzzy.FLC.slopes`, −0.717 each at σ = 0.15); its excess over the bound is
  ``own_excess_v = k_v·max(0, |a_1·x_1 + a_2·x_2| − 1)`` (:func:`own_excess`), and
  ``own_excess_w`` the same with k_w, e_y/s_ey and e_θ/s_eθ. This is exactly what a linear law
  of the same small-signal gains followed by a limiter at ±k_v would be charged as the
  limiter's excess, so an objective that charges both charges every controller alike. It is 0
  for small errors (along one input axis inside the whole universe, since |a| < 1), grows
  linearly, with slope k_v·|a_1|/s_ex per metre of e_x, once the extension passes the bound,
  and is not charged where the two inputs cancel (where the FLC's output is small too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import layout
from ..core.fuzzy import FLC, MIN_SIGMA, TABLE_I, TABLE_II
from ..core.posture import wrap_angle
from ..scenario.schema import Pair, Quad, Section, ge, gt, key
from .signals import Command
from .spec import AnalysisHooks, Controller, Linearization, Presentation, Tunable

# The FLC tables are kept as printed; this sign makes the loop stabilising (module docstring).
TABLE_SIGN = -1.0

VELOCITY_ERROR_MODES = ("measured", "literal")

# Feed-forward discrete state: the previous pose, the previous (saturated) command, the
# previous feed-forward output and the filtered velocity error. Measured mode uses the first
# five, literal mode the next two; the last two are read with a velocity filter only.
FEEDFORWARD_STATES = (
    "x_prev",
    "y_prev",
    "theta_prev",
    "v_prev",
    "w_prev",
    "v_ff_prev",
    "w_ff_prev",
    "v_e_filt",
    "w_e_filt",
)

#: Diagnostics of the paper's controller (recorded only when asked): its own saturation
#: (module docstring) and the delayed velocity error of eq. (9) as the feed-forward used it.
DIAGNOSTICS = ("own_excess_v", "own_excess_w", "v_e", "w_e")


def feedforward_initial_state(q0):
    """Feed-forward state before the first sample: no motion and no command yet, so v_e = 0."""
    q0 = np.asarray(q0, dtype=float)
    state = layout.empty(q0.shape[:-1], len(FEEDFORWARD_STATES))
    state[..., 0:3] = q0
    state[..., 3:] = 0.0
    return state


def pose_velocity(q_prev, q, dt):
    """Velocities realised over one sample, estimated from two consecutive poses.

    The robot moves on a circular arc when its command is held; the chord between the poses has
    length ``2·(v/w)·sin(w·dt/2)``, so dividing the chord by ``dt·sinc(Δθ/2)`` gives the arc
    length per second exactly for a held command (and stays exact as Δθ → 0).

    Parameters
    ----------
    q_prev, q : array_like, shape (..., 3)
        Poses at t_{k−1} and t_k.
    dt : float
        Sample time [s].

    Returns
    -------
    v_hat, w_hat : numpy.ndarray
        Realised linear [m/s] and angular [rad/s] velocity over the sample.
    """
    dx = q[..., 0] - q_prev[..., 0]
    dy = q[..., 1] - q_prev[..., 1]
    dtheta = wrap_angle(q[..., 2] - q_prev[..., 2])
    mid = q_prev[..., 2] + 0.5 * dtheta
    chord = dx * np.cos(mid) + dy * np.sin(mid)
    # sin(a)/a with a = Δθ/2, 1 at a = 0 (np.sinc would take sin(π·x)/(π·x) at twice the cost).
    half = 0.5 * dtheta
    still = half == 0.0
    safe = np.where(still, 1.0, half)
    ratio = np.where(still, 1.0, np.sin(safe) / safe)
    return chord / (dt * ratio), dtheta / dt


def lowpass_alpha(tau, dt):
    """Weight ``α = 1 − exp(−dt/τ)`` of the velocity-estimate filter (module docstring).

    The exact discretisation of ``τ·dy/dt = u − y`` for an input held over the sample: over one
    sample y moves the fraction α of the way to u. ``τ = 0`` gives α = 1 exactly (no filter).

    Parameters
    ----------
    tau : float or array_like
        Time constant τ [s], >= 0 (one per run).
    dt : float
        Sample time [s].

    Returns
    -------
    numpy.ndarray
        α in (0, 1].
    """
    tau = np.asarray(tau, dtype=float)
    on = tau > 0.0
    return np.where(on, -np.expm1(-dt / np.where(on, tau, 1.0)), 1.0)


def lowpass(y_prev, u, alpha):
    """One sample of the filter: ``y_prev + α·(u − y_prev)``, and ``u`` itself where α = 1."""
    if np.all(alpha == 1.0):
        return u  # no filter: the raw value bit for bit (y + (u − y) may round differently)
    return np.where(alpha == 1.0, u, y_prev + alpha * (u - y_prev))


def filtered_noise_ratio(alpha):
    """RMS of the filtered pose-difference velocity over the unfiltered one, for white pose noise.

    The estimate ``(n_k − n_{k−1})/dt`` of white noise n (RMS σ) has RMS √2·σ/dt; after the
    filter, ``y_k = α·Σ_j (1 − α)^j·u_{k−j}``, its variance is ``α²/(2 − α)`` times that
    (the sum telescopes: ``(α/dt)·(n_k − α·Σ_{j≥1} (1 − α)^{j−1}·n_{k−j})``), so the RMS ratio
    is ``α/√(2 − α)``.

    Parameters
    ----------
    alpha : float or array_like
        Filter weight (:func:`lowpass_alpha`).

    Returns
    -------
    float or numpy.ndarray
    """
    alpha = np.asarray(alpha, dtype=float)
    return alpha / np.sqrt(2.0 - alpha)


def velocity_error(ff_state, q, dt, mode="measured", alpha=1.0):
    """Delayed velocity error ``(v_e(k−1), w_e(k−1))`` of eq. (9); see the module docstring.

    ``alpha`` < 1 low-passes it (:func:`lowpass`, the filter's previous output in the state's
    ``v_e_filt``, ``w_e_filt``); the default 1 reads it unfiltered.
    """
    ff_state = np.asarray(ff_state, dtype=float)
    if mode == "measured":
        v_hat, w_hat = pose_velocity(ff_state[..., 0:3], np.asarray(q, dtype=float), dt)
        v_e, w_e = ff_state[..., 3] - v_hat, ff_state[..., 4] - w_hat
    elif mode == "literal":
        v_e, w_e = ff_state[..., 5], ff_state[..., 6]
    else:
        raise ValueError(f"velocity_error mode must be one of {VELOCITY_ERROR_MODES}, got {mode!r}")
    if np.all(alpha == 1.0):
        return v_e, w_e
    return lowpass(ff_state[..., 7], v_e, alpha), lowpass(ff_state[..., 8], w_e, alpha)


def feedforward_terms(
    ff_state, q, e_theta, v_ref, w_ref, gamma_v, gamma_w, dt, mode="measured", alpha=1.0
):
    """Eq. (9) and the delayed velocity error it used.

    Returns
    -------
    v_ff, w_ff, v_e, w_e : numpy.ndarray
        The feed-forward [m/s], [rad/s] (:func:`feedforward`) and the (filtered) velocity error
        (:func:`velocity_error`), which the state update remembers for the filter.
    """
    v_e, w_e = velocity_error(ff_state, q, dt, mode, alpha)
    return v_ref * np.cos(e_theta) + gamma_v * v_e, w_ref + gamma_w * w_e, v_e, w_e


def feedforward(
    ff_state, q, e_theta, v_ref, w_ref, gamma_v, gamma_w, dt, mode="measured", alpha=1.0
):
    """Feed-forward velocities of eq. (9).

    ``v_ff = v_ref·cos(e_theta) + γ1·v_e(k−1)``, ``w_ff = w_ref + γ2·w_e(k−1)``, the velocity
    error filtered with weight ``alpha`` (:func:`lowpass_alpha`; 1: unfiltered).

    Returns
    -------
    v_ff, w_ff : numpy.ndarray
    """
    terms = feedforward_terms(ff_state, q, e_theta, v_ref, w_ref, gamma_v, gamma_w, dt, mode, alpha)
    return terms[0:2]


def feedforward_update(q, u, u_ff, u_e=None):
    """Next feed-forward state: remember this sample's pose, command, feed-forward output and
    (filtered) velocity error ``u_e`` (default zeros: the filter's state is read only with one).
    """
    q, u, u_ff = (np.asarray(a, dtype=float) for a in (q, u, u_ff))
    u_e = np.zeros(2) if u_e is None else np.asarray(u_e, dtype=float)
    shape = np.broadcast_shapes(q.shape[:-1], u.shape[:-1], u_ff.shape[:-1], u_e.shape[:-1])
    state = layout.empty(shape, len(FEEDFORWARD_STATES))
    state[..., 0:3] = q
    state[..., 3:5] = u
    state[..., 5:7] = u_ff
    state[..., 7:9] = u_e
    return state


def fuzzy_feedback(e, int_ex, flc_v, flc_w, kv, kw, input_scale):
    """Fuzzy feedback velocities of eqs. (10) and (11), sign resolved (module docstring).

    Parameters
    ----------
    e : array_like, shape (..., 3)
        Posture error ``[e_x, e_y, e_theta]``.
    int_ex : array_like
        ∫e_x dt [m·s] (eq. 10, "dx" read as dt).
    flc_v, flc_w : wmrctl.core.fuzzy.FLC
        FLC 1 (Table I) and FLC 2 (Table II), evaluated on normalised inputs.
    kv, kw : float or array_like
        Output gains [m/s], [rad/s].
    input_scale : array_like, shape (..., 4)
        Physical size of the normalised universe's edge for e_x [m], ∫e_x [m·s], e_y [m],
        e_theta [rad].

    Returns
    -------
    v_fb, w_fb : numpy.ndarray
    """
    e = np.asarray(e, dtype=float)
    s = np.asarray(input_scale, dtype=float)
    v_fb = TABLE_SIGN * kv * flc_v.evaluate(e[..., 0] / s[..., 0], int_ex / s[..., 1])
    w_fb = TABLE_SIGN * kw * flc_w.evaluate(e[..., 1] / s[..., 2], e[..., 2] / s[..., 3])
    return v_fb, w_fb


def own_excess(x1, x2, slopes, k):
    """How far the FLC's unsaturated small-signal extension goes beyond its own bound ``k``.

    ``k·max(0, |a_1·x_1 + a_2·x_2| − 1)`` (module docstring): 0 while the linearisation at the
    origin stays within ±k, then growing linearly with the inputs.

    Parameters
    ----------
    x1, x2 : array_like
        The FLC's normalised inputs, not clipped (e.g. ``e_x/s_ex`` and ``∫e_x/s_iex``).
    slopes : (float, float)
        ``(a_1, a_2)``, the FLC's slopes at the origin (:meth:`wmrctl.core.fuzzy.FLC.slopes`).
    k : float or array_like
        Its output gain (``k_v`` [m/s] or ``k_w`` [rad/s]), the bound of its output.

    Returns
    -------
    numpy.ndarray
        The excess, >= 0, in the unit of ``k``.
    """
    a1, a2 = slopes
    reach = np.abs(a1 * np.asarray(x1, dtype=float) + a2 * np.asarray(x2, dtype=float))
    return np.abs(k) * np.maximum(reach - 1.0, 0.0)


def integral_update(int_ex, e_x, dt, limit):
    """Forward-Euler update of ∫e_x dt, clamped to ±limit [m·s] (anti-windup)."""
    return np.clip(int_ex + dt * e_x, -limit, limit)


# ----------------------------------------------------------------------------------------------
# The controller as a plug-in


@dataclass(frozen=True)
class FuzzyConfig(Section):
    """Feed-forward (eq. 9) plus the two fuzzy feedback controllers (Tables I and II)."""

    # Signs: a negative output gain turns the feedback into positive feedback, a negative
    # feed-forward weight the recursion of eq. (9) away from v_r; neither is a controller.
    gamma: Pair = key(
        (0.5, 0.5), "", "feed-forward weights [gamma_v, gamma_w] of eq. (9)", ge(0),
        components=("v", "w"),
    )  # fmt: skip
    kv: float = key(1.0, "m/s", "output gain of FLC 1, v_fb", ge(0))
    kw: float = key(3.0, "rad/s", "output gain of FLC 2, w_fb", ge(0))
    velocity_error: str = key(
        "measured",
        "",
        "velocity error of eq. (9): commanded - achieved, or as printed",
        choices=VELOCITY_ERROR_MODES,
    )
    input_scale: Quad = key(
        (0.5, 1.0, 0.5, 1.0),
        "m, m*s, m, rad",
        "scales of [e_x, int e_x, e_y, e_theta] mapped to [-1, 1]",
        gt(0),
        components=("ex", "iex", "ey", "etheta"),
    )
    # The bound's reason (narrower Gaussians underflow: eq. (12) is 0/0) is in core/fuzzy.py; the
    # generated TOML comment shows the bound itself.
    sigma: float = key(
        0.15, "", "width of the input Gaussians, normalised units", ge(MIN_SIGMA), per_run=False
    )
    integral_limit: float = key(
        1.0, "", "anti-windup bound on int e_x, in units of its scale", gt(0)
    )
    velocity_filter: float = key(
        0.0,
        "s",
        "time constant of the first-order filter on the velocity error of eq. (9) (0: none)",
        ge(0),
    )


#: State of the paper's controller: the feed-forward's memory, then ∫e_x dt.
STATES = (*FEEDFORWARD_STATES, "int_e_x")
SIGNALS = ("v_ff", "w_ff", "v_fb", "w_fb")


@dataclass(frozen=True)
class FuzzySetup:
    """What a run of the paper's controller fixes: the two FLCs, the eq. (9) mode and dt, and
    the FLCs' slopes at the origin (for :func:`own_excess`)."""

    flc_v: FLC
    flc_w: FLC
    mode: str
    dt: float
    slopes_v: tuple = (0.0, 0.0)
    slopes_w: tuple = (0.0, 0.0)


def make_flcs(config):
    """FLC 1 (Table I, ṽ_fb) and FLC 2 (Table II, w̃_fb) of a ``[fuzzy]`` section."""
    return FLC(TABLE_I, sigma=config.sigma), FLC(TABLE_II, sigma=config.sigma)


def setup(config, context, mode=None):
    """The two fuzzy systems (:func:`make_flcs`), the velocity-error mode and ``dt``.

    ``mode`` overrides ``config.velocity_error`` (for a section without that key).
    """
    flc_v, flc_w = make_flcs(config)
    mode = config.velocity_error if mode is None else mode
    return FuzzySetup(flc_v, flc_w, mode, context.dt, flc_v.slopes(), flc_w.slopes())


def own_excesses(e, int_ex, s, kv, kw, scale):
    """``(own_excess_v, own_excess_w)`` of :func:`own_excess` for both FLCs of setup ``s``."""
    e = np.asarray(e, dtype=float)
    ov = own_excess(e[..., 0] / scale[..., 0], int_ex / scale[..., 1], s.slopes_v, kv)
    ow = own_excess(e[..., 1] / scale[..., 2], e[..., 2] / scale[..., 3], s.slopes_w, kw)
    return ov, ow


def input_scale(g):
    """The four FLC input scales of the gains ``g``, stacked on a last axis (run axes first)."""
    return np.stack(
        np.broadcast_arrays(
            g["input_scale_ex"], g["input_scale_iex"], g["input_scale_ey"], g["input_scale_etheta"]
        ),
        axis=-1,
    )


N_FF = len(FEEDFORWARD_STATES)


def initial_state(q0, config):
    """No motion and no command before the first sample (v_e = 0), and ∫e_x = 0."""
    q0 = np.asarray(q0, dtype=float)
    z = layout.empty(q0.shape[:-1], len(STATES))
    z[..., :N_FF] = feedforward_initial_state(q0)
    z[..., N_FF] = 0.0
    return z


def eq9(step):
    """Eq. (9) at one sample of a controller with the ``[fuzzy]`` eq. (9) keys: the
    feed-forward and the velocity error it used (:func:`feedforward_terms`).

    The feed-forward's memory is the state's span ``x_prev`` .. ``w_e_filt``; the gains are
    ``gamma_v``, ``gamma_w`` and ``velocity_filter``, the mode and dt the setup's.
    """
    g, s, r = step.gains, step.setup, step.reference
    memory = step.state.span(FEEDFORWARD_STATES[0], FEEDFORWARD_STATES[-1])
    alpha = lowpass_alpha(g["velocity_filter"], s.dt)
    return feedforward_terms(
        memory, step.pose, step.e_theta, r.v, r.w, g["gamma_v"], g["gamma_w"], s.dt, s.mode, alpha
    )


def eq9_update(step, sent):
    """The feed-forward's next memory (:func:`feedforward_update`): this sample's pose, the
    command sent, and ``sent.logged``'s ``v_ff, w_ff`` and ``v_e, w_e``."""
    logged = sent.logged

    def pair(a, b):
        out = layout.empty(np.broadcast_shapes(np.shape(a), np.shape(b)), 2)
        out[..., 0], out[..., 1] = a, b
        return out

    return feedforward_update(
        step.pose,
        pair(sent.v, sent.w),
        pair(logged["v_ff"], logged["w_ff"]),
        pair(logged["v_e"], logged["w_e"]),
    )


def law(step):
    """Eq. (8): ``u = u_ff (eq. 9) + u_fb (eqs. 10-11)``."""
    g, s, e = step.gains, step.setup, step.error
    v_ff, w_ff, v_e, w_e = eq9(step)
    int_ex, scale = step.state["int_e_x"], input_scale(g)
    v_fb, w_fb = fuzzy_feedback(e, int_ex, s.flc_v, s.flc_w, g["kv"], g["kw"], scale)
    own_v, own_w = own_excesses(e, int_ex, s, g["kv"], g["kw"], scale)
    logged = {"v_ff": v_ff, "w_ff": w_ff, "v_fb": v_fb, "w_fb": w_fb}
    logged.update(own_excess_v=own_v, own_excess_w=own_w, v_e=v_e, w_e=w_e)
    return Command(v_ff + v_fb, w_ff + w_fb, logged)


def update(step, sent):
    """Remember this sample's pose, command, feed-forward output and velocity error; integrate
    e_x."""
    g, s = step.gains, step.setup
    ff = eq9_update(step, sent)
    limit = g["integral_limit"] * g["input_scale_iex"]
    integral = integral_update(step.state["int_e_x"], step.e_x, s.dt, limit)
    out = layout.empty(np.broadcast_shapes(ff.shape[:-1], np.shape(integral)), len(STATES))
    out[..., :N_FF] = ff
    out[..., N_FF] = integral
    return out


def feedforward_tracking_state(r_prev):
    """The feed-forward's memory at perfect tracking: the previous reference pose and velocity
    (as command and as feed-forward output), no velocity error."""
    z = np.zeros(N_FF)
    z[0:3] = r_prev[0:3]
    z[3:7] = np.tile(r_prev[3:5], 2)
    return z


def tracking_state(r_prev, r, config):
    """Perfect tracking: the memory holds the previous reference pose and velocity, ∫e_x = 0."""
    z = np.zeros(len(STATES))
    z[:N_FF] = feedforward_tracking_state(r_prev)
    return z


def linearization(g, s, v_ref, w_ref):
    """Linearised about zero error: a PI law on e_x and a PD-like law on (e_y, e_θ).

    The FLC slopes at the origin (central differences of :meth:`wmrctl.core.fuzzy.FLC.evaluate`)
    times ``TABLE_SIGN·k/scale``; the feed-forward contributes ``v_r cos e_θ`` only, because for
    the nominal plant the robot realises exactly the held command and the measured delayed
    velocity error of eq. (9) vanishes. ζ = ∫e_x dt: ``ζ_{k+1} = ζ_k + dt·e_x`` (forward Euler,
    as the controller integrates), ``dζ/dt = e_x`` in continuous time.
    """
    v_ref = np.asarray(v_ref, dtype=float)
    shape = np.broadcast_shapes(v_ref.shape, np.shape(w_ref))
    (a1, a2), (b1, b2) = s.flc_v.slopes(), s.flc_w.slopes()
    D = np.zeros(shape + (2, 3))
    H = np.zeros(shape + (2, 1))
    D[..., 0, 0] = TABLE_SIGN * g["kv"] * a1 / g["input_scale_ex"]
    H[..., 0, 0] = TABLE_SIGN * g["kv"] * a2 / g["input_scale_iex"]
    D[..., 1, 1] = TABLE_SIGN * g["kw"] * b1 / g["input_scale_ey"]
    D[..., 1, 2] = TABLE_SIGN * g["kw"] * b2 / g["input_scale_etheta"]
    F = np.ones(shape + (1, 1))
    G = np.zeros(shape + (1, 3))
    G[..., 0, 0] = s.dt
    G_c = np.zeros(shape + (1, 3))
    G_c[..., 0, 0] = 1.0
    return Linearization(D, H, F, G, ("int_e_x",), np.zeros(shape + (1, 1)), G_c)


def flc_slope_ratio(flc, n=401):
    """Range of the local slope ∂f/∂x1 over the universe, relative to its value at the origin.

    Returns
    -------
    (float, float)
        Smallest and largest ``(∂f/∂x1)(x1, x2) / (∂f/∂x1)(0, 0)`` on an n×n grid of [-1, 1]².
    """
    x1, _, f = flc.surface(n)
    slope = np.gradient(f, x1[:, 0], axis=0)
    ratio = slope / flc.slopes()[0]
    return float(ratio.min()), float(ratio.max())


def linearization_notes(g, s, v_ref, w_ref):
    """The FLC gains at the origin and how far the surface's slope strays from them."""
    lin = linearization(g, s, 0.0, 0.0)
    gains = {
        "v_fb per e_x [1/s]": float(lin.D[0, 0]),
        "v_fb per ∫e_x [1/s²]": float(lin.H[0, 0]),
        "w_fb per e_y [rad/(m·s)]": float(lin.D[1, 1]),
        "w_fb per e_θ [1/s]": float(lin.D[1, 2]),
    }
    lo, hi = flc_slope_ratio(s.flc_v)
    closed = (
        "The fuzzy feedback linearised through the FLC slopes at the origin: "
        + ", ".join(f"{k} = {v:.4g}" for k, v in gains.items())
        + "; the feed-forward adds v_r cos e_θ (its delayed velocity error vanishes for the "
        "nominal plant). The slopes hold at the origin only: over the universe the FLC's local "
        f"slope ∂f/∂x1 ranges from {lo:.3g} to {hi:.3g} times its value at the origin (Gaussian "
        "sets 1/3 apart make the surface a smoothed staircase)."
    )
    disagreement = ""
    if hi > 1:
        disagreement = (
            "The prediction is about zero error; at such a dt the sampled orbit of the proposed "
            "controller keeps errors that move the FLCs off their origin, where the surface is up "
            f"to {hi:.3g}× steeper, so the local gain is higher and stability is lost at a "
            "smaller dt than predicted."
        )
    return {
        "closed_loop": closed,
        "disagreement": disagreement,
        "values": {"gains": gains, "slope_ratio": (lo, hi)},
    }


def fig3_blocks(spec, params, s, dt):
    """The paper's split of Fig. 3: feed-forward (eq. 9), fuzzy feedback (10-11), sum (eq. 8)."""
    import control as ct

    from ..core.cache import LastValue
    from ..core.columns import rows

    own = spec.param_names

    def ff_terms(t, x, u, p):
        g = spec.gains(p)
        alpha = lowpass_alpha(g["velocity_filter"], s.dt)
        terms = feedforward_terms(
            x, u[..., 3:6], u[..., 2], u[..., 0], u[..., 1], g["gamma_v"], g["gamma_w"], s.dt,
            s.mode, alpha,
        )  # fmt: skip
        return rows(terms)

    ff_terms = LastValue(ff_terms, own, n_used=6)

    def ff_out(t, x, u, p):
        return ff_terms(t, x, u, p)[..., 0:2]

    def ff_update(t, x, u, p):
        terms = ff_terms(t, x, u, p)
        return feedforward_update(u[..., 3:6], u[..., 6:8], terms[..., 0:2], terms[..., 2:4])

    def fb_out(t, x, u, p):
        g = spec.gains(p)
        v_fb, w_fb = fuzzy_feedback(
            u, x[..., 0], s.flc_v, s.flc_w, g["kv"], g["kw"], input_scale(g)
        )
        return rows([v_fb, w_fb])

    def fb_update(t, x, u, p):
        g = spec.gains(p)
        limit = g["integral_limit"] * g["input_scale_iex"]
        return np.asarray(integral_update(x[..., 0], u[..., 0], s.dt, limit))[..., None]

    def sum_out(t, x, u, p):
        return rows([u[..., 0] + u[..., 1], u[..., 2] + u[..., 3]])

    return [
        ct.nlsys(
            ff_update,
            ff_out,
            inputs=["v_ref", "w_ref", "e_theta", "x", "y", "theta", "v", "w"],
            outputs=["v_ff", "w_ff"],
            states=list(FEEDFORWARD_STATES),
            params=params,
            dt=dt,
            name="feedforward",
        ),
        ct.nlsys(
            fb_update,
            LastValue(fb_out, own),
            inputs=["e_x", "e_y", "e_theta"],
            outputs=["v_fb", "w_fb"],
            states=["int_e_x"],
            params=params,
            dt=dt,
            name="fuzzy",
        ),
        ct.nlsys(
            None,
            LastValue(sum_out),
            inputs=["v_ff", "v_fb", "w_ff", "w_fb"],
            outputs=["v_cmd", "w_cmd"],
            dt=dt,
            name="sum",
        ),
    ]


CONTROLLER = Controller(
    name="fuzzy",
    config=FuzzyConfig,
    law=law,
    update=update,
    setup=setup,
    states=STATES,
    initial_state=initial_state,
    signals=SIGNALS,
    diagnostics=DIAGNOSTICS,
    version="1",
    presentation=Presentation(
        label="proposed (feed-forward + fuzzy)",
        style={"color": "tab:blue", "linewidth": 1.5},
        citation=(
            "Feedforward and Feedback Kinematics Controller for Wheeled Mobile Robot Trajectory "
            "Tracking (the paper wmrctl reproduces): eqs. (8)-(13), Tables I-II"
        ),
    ),
    tunables=(
        Tunable("kv", "kv", 0.05, 5.0, True,
                "k_v: output gain of FLC 1 (largest v_fb); 5 m/s is 5x the tuning v_max"),
        Tunable("kw", "kw", 0.1, 20.0, True,
                "k_w: output gain of FLC 2 (largest w_fb); 20 rad/s is 5x the tuning w_max"),
        Tunable("gamma_v", "gamma", 0.0, 1.5, False,
                "gamma_1 of eq. (9): with a model error Delta the feed-forward recursion "
                "u_k = v_r - gamma Delta u_(k-1) settles at v_r / (1 + gamma Delta), so 1 "
                "cancels Delta in steady state; it is stable for |gamma Delta| < 1", index=0),
        Tunable("gamma_w", "gamma", 0.0, 1.5, False,
                "gamma_2 of eq. (9), as gamma_1 for the turn rate", index=1),
        Tunable("scale_ex", "input_scale", 0.02, 2.0, True,
                "e_x at the edge of FLC 1's universe; >= 2 cm, about what lab localisation "
                "resolves (the simulation has no measurement noise, so a smaller universe would "
                "be rewarded for acting on errors no sensor sees)", index=0),
        Tunable("scale_iex", "input_scale", 0.05, 10.0, True,
                "integral of e_x at the edge of FLC 1's universe (>= 2 cm for 2.5 s)", index=1),
        Tunable("scale_ey", "input_scale", 0.02, 2.0, True,
                "e_y at the edge of FLC 2's universe; >= 2 cm, as scale_ex", index=2),
        Tunable("scale_etheta", "input_scale", 0.05, math.pi, True,
                "e_theta at the edge of FLC 2's universe (pi: the whole circle)", index=3),
    ),
    blocks=fig3_blocks,
    analysis=AnalysisHooks(
        linearization=linearization,
        tracking_state=tracking_state,
        pose_states=(("x_prev", -1),),
        notes=linearization_notes,
    ),
)  # fmt: skip

#: The velocity filter's time constant as a tunable, for a search that adds it (it is not in
#: ``CONTROLLER.tunables``: a new dimension would change v1's tuning, which stays byte-identical).
#: 0 is the unfiltered reading; 0.5 s (50 samples at dt = 0.01 s) is a design limit, not a
#: stability one: a slower filter lags a change of the model error for longer than the feedback
#: takes to correct it (1/k_x = 1 s at Kanayama's default gain), so it no longer helps.
VELOCITY_FILTER_TUNABLE = Tunable(
    "velocity_filter",
    "velocity_filter",
    0.0,
    0.5,
    False,
    "tau of the first-order filter on eq. (9)'s velocity error [s]; 0: unfiltered; 0.5 s: a "
    "slower filter lags a model-error change for longer than the feedback takes to correct it",
)
