"""Local stability of the sampled closed loop: is dt small enough for the gains?

Below the engines (the ``unstable`` run status of :mod:`wmrctl.engines.checks` is this
check) and above the closed loop it linearises; the analyses' search for the sample time at
which the loop becomes unstable is :mod:`wmrctl.analysis.stability`.

A continuous-time tracking law that is stable for any positive gains can be unstable once it is
sampled: the command computed at t_k is held for dt, and a gain that corrects an error in one
sample overshoots when k·dt grows past ~2 (e.g. e_x of the backstepping law, ė_x = −k_x e_x,
becomes e_{k+1} = (1 − k_x dt) e_k). The nonlinear loop may then still stay bounded (the FLC
outputs saturate at k_v, k_w) and give metrics that look like results. This module measures it.

Method: the one linearisation of the sampled loop
--------------------------------------------------
:func:`sampled_error_map` is *the* linearisation of the sampled loop in error coordinates: the
``unstable`` run status (:mod:`wmrctl.engines.checks`) and the ``wmrctl linearize`` studies
(:mod:`wmrctl.analysis.studies`: ρ along the reference at the scenario's dt, the check of the
frozen-time ZOH model) both call it. It linearises the *python-control closed loop itself*
(:func:`wmrctl.systems.diagram.closed_loop`, with its ZOH, RK4 substeps and the controller's own
blocks) with ``control.linearize``; no equation is written twice.

**Operating point**: perfect tracking of the reference by the *nominal* loop, Δ = 0 and d = 0
(:func:`nominal`). It is the only point at which perfect tracking is an actual solution of the
loop, so the Jacobian is the variational equation along a true trajectory; with Δ ≠ 0 or d ≠ 0
the robot cannot sit on the reference and "zero error" is not a state the loop passes through.
What Δ and d do is a robustness question, for Monte Carlo and the sweeps. At sample t_k the
robot is on the reference pose q_ref(t_k) and the controller's state is
``spec.analysis.tracking_state(r(t_{k−1}), r(t_k), config)``, its state when it has tracked
perfectly so far (default, when a controller gives none: ``spec.initial_state(q_ref(t_k),
config)``, which is right for a stateless law and for integrators that start at zero).

The loop's state is in world coordinates, in which even a perfect tracker moves; the Jacobian
``A_k`` is therefore expressed in error coordinates, where the perturbation of the robot pose is
the posture error of eq. (4) linearised at zero error, δe = −[R(θ_ref) 0; 0 1] δq. Controller
state triples that are poses (``spec.analysis.pose_states``: e.g. the paper controller's stored
previous pose, which tracks the reference one sample earlier) are mapped the same way with θ_ref
of the sample they track: ``M_k = T_{k+1} A_k T_k⁻¹``. The loop is invariant to translations and
rotations of the world, so for a reference with constant v_r, w_r (line, circle) ``M_k`` is the
same at every sample and its spectral radius ρ decides local stability exactly: ρ < 1 stable,
ρ > 1 errors grow by ρ per sample. For a reference whose v_r, w_r vary (lemniscate, waypoints)
ρ(M_k) is the *frozen-time* test at each checked sample: a loop with ρ > 1 there amplifies
errors while the reference moves like that, and a loop with ρ < 1 everywhere is stable as long
as v_r and w_r change slowly compared with the loop's convergence (not a proof for fast-varying
references).

Only the kinematic plant is analysed; for ``[plant] model = "mujoco"`` (a rigid-body simulation
with its own state) :func:`sampled_stability` returns None.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers.guarded import call_initial_state, guard
from ..core.exceptions import DivergedError
from ..core.trajectory import make_reference
from ..registry import get_controller
from ..scenario import with_overrides
from .compat import jacobians, state_jacobian
from .diagram import closed_loop

#: ρ above 1 + this counts as unstable. Finite-difference Jacobians are accurate to ~1e-6; a loop
#: with ρ = 1.001 needs 1000 samples to grow by e, which no run can tell from a marginal loop.
RHO_TOLERANCE = 1e-3

#: What the check linearises, for messages.
OPERATING_POINT = "nominal loop (Δ = 0, d = 0) on the reference"


def nominal(scenario):
    """``scenario`` without model uncertainty, disturbance and pose measurement noise: the loop
    of the operating point (the noise, like d(t), is an input of the loop, not part of it)."""
    if (
        scenario.plant.uncertainty == 0.0
        and scenario.disturbance.kind == "none"
        and scenario.sensor.kind == "none"
    ):
        return scenario
    return with_overrides(
        scenario,
        {"plant.uncertainty": 0.0, "disturbance": {"kind": "none"}, "sensor": {"kind": "none"}},
    )


def to_error_frame(theta):
    """The matrix E(θ_ref) (3, 3) of δe = E(θ_ref)·δq: eq. (4) linearised at zero error."""
    c, s = np.cos(theta), np.sin(theta)
    return -np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def pose_state_slots(spec):
    """``[(index of the first state, sample offset), ...]`` of ``spec.analysis.pose_states``."""
    slots = []
    for name, offset in spec.analysis.pose_states:
        if name not in spec.states:
            raise ValueError(f"controller {spec.name!r}: pose state {name!r} is not a state")
        j = spec.states.index(name)
        if j + 3 > len(spec.states):
            raise ValueError(f"controller {spec.name!r}: pose state {name!r} needs 3 states")
        slots.append((j, int(offset)))
    return slots


def tracking_state(spec, config, r_prev, r):
    """Controller state (n,) at perfect tracking of sample ``r`` (the operating point).

    ``spec.analysis.tracking_state(r_prev, r, config)``; when the controller gives none, its initial
    state at the reference pose (module docstring).
    """
    r_prev, r = np.asarray(r_prev, dtype=float), np.asarray(r, dtype=float)
    # Through the guarded calls, as the engines call them: a plug-in failing here is one line.
    if spec.analysis.tracking_state is not None:
        z = guard(spec, "tracking_state", spec.analysis.tracking_state, r_prev, r, config)
    else:
        z = call_initial_state(spec, r[0:3], config)
    z = np.asarray(z, dtype=float).reshape(-1)
    if z.size != len(spec.states):
        raise ValueError(
            f"controller {spec.name!r}: tracking state has {z.size} values for "
            f"{len(spec.states)} states"
        )
    return z


def _loop_slots(loop):
    """``{block name: (offset of its states in the loop's state vector, block)}``."""
    out, j = {}, 0
    for b in loop.syslist:
        out[b.name] = (j, b)
        j += b.nstates
    return out


def _controller_indices(loop, spec):
    """Loop state index of each controller state, in ``spec.states`` order."""
    index = {}
    for name, (j, b) in _loop_slots(loop).items():
        if name in ("plant", "reference", "disturbance", "error", "limiter", "actuator"):
            continue
        for i, label in enumerate(b.state_labels):
            index[label] = j + i
    return [index[s] for s in spec.states]


@dataclass(frozen=True)
class SampledStability:
    """Frozen-time spectral radius of the linearised one-sample error map.

    Attributes
    ----------
    times : numpy.ndarray
        Sample times t_k [s] at which the loop was linearised.
    rho : numpy.ndarray
        Spectral radius of ``M_k`` at each (dimensionless; < 1 means locally stable; inf where
        one sample from perfect tracking already overflows).
    dt : float
        Sample time [s].
    """

    times: np.ndarray
    rho: np.ndarray
    dt: float

    @property
    def worst(self) -> tuple[float, float]:
        """``(t_k, ρ)`` of the checked sample with the largest spectral radius."""
        k = int(np.argmax(self.rho))
        return float(self.times[k]), float(self.rho[k])

    @property
    def stable(self) -> bool:
        """True when ρ <= 1 + :data:`RHO_TOLERANCE` at every checked sample."""
        return bool(np.all(self.rho <= 1.0 + RHO_TOLERANCE))

    def describe(self) -> str:
        """One line: the worst ρ and where, and what it means."""
        t, rho = self.worst
        verdict = "locally stable" if self.stable else "locally UNSTABLE"
        return (
            f"sampled loop {verdict} at dt = {self.dt:g} s: spectral radius of the "
            f"one-sample error map of the {OPERATING_POINT}, linearised, {rho:.4g} at "
            f"t = {t:.4g} s (max over {self.rho.size} samples)"
        )


def sampled_error_map(scenario, controller, k=None, params=None, loop=None, reference=None,
                      t=None, columns=False):  # fmt: skip
    """The linearised one-sample map of the nominal loop's error state at sample ``k``.

    The one linearisation of the sampled loop (module docstring): ``control.linearize`` of the
    python-control closed loop of the *nominal* scenario about perfect tracking at t_k = k·dt,
    in error coordinates.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Kinematic plant only. Its Δ and disturbance are ignored (the operating point is the
        nominal loop's).
    controller : str or wmrctl.controllers.Controller
        Any registered controller.
    k : int
        Sample index, 1 <= k < N (the map needs the reference at k − 1 and k + 1).
    params : dict, optional
        Block-parameter overrides (gains), as for :func:`wmrctl.simulate`; ``plant_uncertainty``
        is held at 0.
    loop, reference : optional
        A prebuilt ``closed_loop(nominal(scenario), controller)`` and the scenario's reference
        (for repeated calls).
    t : float, optional
        Instead of ``k``: the sample instant [s], on the grid or not (the loop is time-varying
        only through its reference, which is defined at any time); for studies that hold the
        points along the reference fixed while dt changes.
    columns : bool
        Evaluate the finite differences in one column solve
        (:func:`wmrctl.systems.compat.state_jacobian`, an order of magnitude faster) instead
        of one ``control.linearize`` evaluation per state (bit for bit python-control's). The
        same map to rounding (~1e-10 in an entry); the run checks use it, the studies, whose
        tables are compared digit by digit, do not.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``M_k = T_{k+1} A_k T_k⁻¹``, in the state order of the closed loop's ``state_labels``
        with the poses replaced by their posture errors.
    """
    spec = get_controller(controller)
    scenario = nominal(scenario)
    dt = scenario.simulation.dt
    loop = closed_loop(scenario, spec) if loop is None else loop
    if reference is None:
        reference = make_reference(scenario.reference, scenario.simulation.duration)
    slots = pose_state_slots(spec)
    offsets = sorted({-1, 0, 1} | {o + s for _, o in slots for s in (0, 1)})
    if (k is None) == (t is None):
        raise TypeError("sampled_error_map: give exactly one of k and t")
    t = float(k * dt) if t is None else float(t)
    ref = dict(zip(offsets, reference(t + dt * np.array(offsets)).stacked(), strict=True))
    slots_of = _loop_slots(loop)
    plant = slots_of["plant"][0]
    ctrl = _controller_indices(loop, spec)
    x = np.zeros(loop.nstates)
    x[plant : plant + 3] = ref[0][0:3]
    if "actuator" in slots_of:
        # Perfect tracking: the plant receives the reference's command (wmrctl.core.actuator).
        act = slots_of["actuator"][0]
        x[act : act + 2] = ref[0][3:5]
    x[ctrl] = tracking_state(spec, scenario.controller_config(spec), ref[-1], ref[0])
    T = [np.eye(loop.nstates), np.eye(loop.nstates)]
    for step in (0, 1):
        T[step][plant : plant + 3, plant : plant + 3] = to_error_frame(ref[step][2])
        for j, offset in slots:
            idx = ctrl[j : j + 3]
            T[step][np.ix_(idx, idx)] = to_error_frame(ref[offset + step][2])
    overrides = dict(params or {})
    overrides["plant_uncertainty"] = 0.0
    try:
        # control.linearize's A bit for bit, without its StateSpace and output differences.
        if columns:
            A = state_jacobian(loop, x, t=t, params=overrides)
        else:
            A = jacobians(loop, x, [], t=t, params=overrides, outputs=False)[0]
    except DivergedError:
        # One sample from perfect tracking already overflows (absurd gains).
        return np.full((loop.nstates, loop.nstates), np.inf)
    return T[1] @ A @ np.linalg.inv(T[0])


#: The name this map had before it was the only one.
error_map = sampled_error_map


def spectral_radius(m) -> float:
    """Largest |eigenvalue| of ``m``; inf if ``m`` is not finite (the linearisation overflowed)."""
    m = np.asarray(m, dtype=float)
    if not np.isfinite(m).all():
        return float("inf")
    if m.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def check_samples(scenario, n_points=16):
    """Sample indices to check: evenly spread, plus where v_r and |w_r| are extreme."""
    n = scenario.n_samples
    if n < 2:
        return np.zeros(0, dtype=int)
    times = scenario.times
    ref = make_reference(scenario.reference, scenario.simulation.duration)(times[1:-1])
    v, w = np.abs(ref.v), np.abs(ref.w)
    v, w = np.broadcast_to(v, times[1:-1].shape), np.broadcast_to(w, times[1:-1].shape)
    extremes = [np.argmax(v), np.argmin(v), np.argmax(w), np.argmax(v * w), np.argmax(v * v * w)]
    spread = np.linspace(0, n - 2, min(n_points, n - 1)).round().astype(int)
    return np.unique(np.concatenate([spread, extremes])) + 1


def sampled_stability(scenario, controller, params=None, samples=None, n_points=16,
                      columns=False):  # fmt: skip
    """Frozen-time local stability of the nominal sampled loop along the scenario's reference.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str or wmrctl.controllers.Controller
        Any registered controller.
    params : dict, optional
        Block-parameter overrides (gains), as for :func:`wmrctl.simulate`.
    samples : array_like of int, optional
        Sample indices to check; default :func:`check_samples` (``n_points`` spread over the run
        plus the samples of extreme v_r, |w_r|).
    columns : bool
        As for :func:`sampled_error_map` (the run checks pass True).

    Returns
    -------
    SampledStability or None
        None for a plant other than the kinematic unicycle, or a run of fewer than two samples.
    """
    spec = get_controller(controller)
    if scenario.plant.model != "kinematic":
        return None
    samples = check_samples(scenario, n_points) if samples is None else np.asarray(samples, int)
    if samples.size == 0:
        return None
    scenario = nominal(scenario)
    loop = closed_loop(scenario, spec)
    reference = make_reference(scenario.reference, scenario.simulation.duration)
    rho = np.array(
        [
            spectral_radius(
                sampled_error_map(scenario, spec, k, params, loop, reference, columns=columns)
            )
            for k in samples
        ]
    )
    dt = scenario.simulation.dt
    return SampledStability(samples * dt, rho, dt)


def at_sample_time(scenario, dt):
    """``scenario`` at sample time ``dt``, its duration rounded up to whole samples."""
    n = max(2, int(np.ceil(scenario.simulation.duration / dt - 1e-9)))
    return with_overrides(scenario, {"simulation.dt": float(dt), "simulation.duration": n * dt})


def max_rho(scenario, controller, dt, times, params=None):
    """Largest ρ of :func:`sampled_error_map` at the instants ``times``, the loop sampled at dt."""
    spec = get_controller(controller)
    sc = at_sample_time(nominal(scenario), dt)
    loop = closed_loop(sc, spec)
    reference = make_reference(sc.reference, sc.simulation.duration)
    return max(
        spectral_radius(sampled_error_map(sc, spec, None, params, loop, reference, t=float(t)))
        for t in np.atleast_1d(times)
    )
