"""A direct loop over the block functions of Fig. 3, for one run or many at once.

This is the same sampled-data loop that ``control.interconnect`` builds from the blocks of
:mod:`wmrctl.systems`, written out in causal order: each sample is the one control step
(:func:`wmrctl.controllers.control_step`) followed by the sampled plant
(:func:`wmrctl.core.plant.unicycle_step`). No python-control here. Every parameter may
carry a leading run axis, so N runs (different uncertainty, gains, initial pose, disturbance)
advance together in one NumPy step: a test checks that it reproduces the python-control
simulation. A run whose state becomes non-finite is marked diverged and frozen, and does not
spoil the others.

With a ``[sensor]`` (:mod:`wmrctl.core.sensor`) the control step is given the measured pose
q + n_k while the plant moves on q; the logged pose ``x, y, theta`` and posture error
``e_x, e_y, e_theta`` (and so the metrics and the divergence test) are the true ones. Without
one (``kind = "none"``) the loop is exactly the loop without a sensor.

With an ``[actuator]`` (:mod:`wmrctl.core.actuator`; block parameters ``actuator_*``) the
plant receives the actuator's output, not the command sent: the loop carries the applied
command as a state (from the reference's ``v_r(0), w_r(0)``), steps it with the plant by
:func:`wmrctl.core.actuator.actuated_step` and logs it as ``v_applied, w_applied`` (``v, w``
stay the command sent). Without one the loop is exactly the loop without an actuator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compiled import loop as compiled_loop
from ..controllers.binding import bind
from ..controllers.guarded import call_initial_state
from ..controllers.step import control_step, loop_signals, recordable_signals
from ..core import layout
from ..core.actuator import Actuator, actuated_step
from ..core.disturbance import make_disturbance
from ..core.plant import stage_times, unicycle_step
from ..core.posture import posture_error
from ..core.sensor import make_sensor


def divergence_bound(scenario, signals) -> float:
    """Position-error bound [m] beyond which a run counts as diverged.

    Ten times the size of the problem: the reference's extent about the initial position plus
    one metre, at least 10 m. ``signals`` holds the reference samples ``x_ref``, ``y_ref``.
    """
    x0, y0 = scenario.simulation.initial_pose[:2]
    extent = np.nanmax(np.hypot(signals["x_ref"] - x0, signals["y_ref"] - y0))
    return float(max(10.0, 10.0 * (1.0 + extent)))


@dataclass
class LoopResult:
    """Signals of a direct-loop run.

    Attributes
    ----------
    time : numpy.ndarray, shape (K,)
        Sample times t_k [s], k = 0..N.
    signals : dict of str -> numpy.ndarray, shape (K,) or (K, R)
        Every logged signal (the outputs of :func:`wmrctl.closed_loop`), R runs on the last axis.
    diverged_at : numpy.ndarray, shape () or (R,)
        Time [s] at which each run's state first became non-finite, NaN where it did not.
    kernel : {"numpy", "numba"}
        The loop that ran (:mod:`wmrctl.compiled.loop`).
    """

    time: np.ndarray
    signals: dict
    diverged_at: np.ndarray
    kernel: str = "numpy"


def run_loop(
    scenario,
    controller,
    params=None,
    initial_pose=None,
    disturbance=None,
    progress=None,
    *,
    record=None,
    bound=None,
    sensor=None,
    binding=None,
    kernel="auto",
):
    """Simulate the sampled loop of ``controller`` on ``scenario`` with a plain NumPy loop.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str
        A registered controller (:func:`wmrctl.controller_names`).
    params : dict, optional
        Overrides of block parameters (:mod:`wmrctl.controllers.params`); values may be arrays of
        shape (R,) for R runs.
    initial_pose : array_like, shape (3,) or (R, 3), optional
        Initial poses; default the scenario's.
    disturbance : callable, optional
        ``d(t) -> (3,)`` or ``(R, 3)`` (``t.shape + (R, 3)`` for an array ``t``); default the
        scenario's source.
    progress : callable, optional
        Called as ``progress(k_done)`` every few hundred samples and once at the end with
        ``k_done = N`` (e.g. to update a tqdm bar).
    record : iterable of str, optional
        Signals to log (default all of :func:`~wmrctl.controllers.step.loop_signals`); a batch
        that only needs metrics saves memory and time by logging fewer. The controller's
        ``diagnostics`` are logged only when named here.
    bound : float or array_like, shape (R,), optional
        Position-error bound [m]: a run whose ``hypot(x_ref − x, y_ref − y)`` exceeds it at a
        sample is marked diverged from that sample on and frozen, like a non-finite one. Default
        none (only non-finite states diverge).
    sensor : wmrctl.core.sensor.PoseNoise, optional
        The pose measurement noise (per-run seeds and RMS allowed); default the scenario's
        ``[sensor]`` (none for ``kind = "none"``).
    binding : wmrctl.controllers.binding.Binding, optional
        ``bind(scenario, controller, params)`` when the caller has built it (its reference and
        setup are then not built again); ``params`` is then not read.
    kernel : {"auto", "numpy", "numba"}
        The loop that runs (:mod:`wmrctl.compiled.loop`): ``"auto"`` the compiled one where numba
        is installed and it applies, else NumPy; ``"numpy"`` this module's loop; ``"numba"`` the
        compiled one or a ValueError saying why not. Both give the same numbers to 1e-9.

    Returns
    -------
    LoopResult
    """
    if binding is None:
        binding = bind(scenario, controller, params)
    # Parameters as float arrays: they broadcast over the run axis; the gains are read-only,
    # the law may not write into them (nor into q, z).
    b = binding.as_arrays()
    spec, p, g, setup = b.spec, b.params, b.gains, b.setup
    sim = scenario.simulation
    dt, substeps = sim.dt, sim.substeps
    q = np.asarray(sim.initial_pose if initial_pose is None else initial_pose, dtype=float)
    source = make_disturbance(scenario.disturbance) if disturbance is None else disturbance
    times = scenario.times
    noise = make_sensor(scenario.sensor, dt) if sensor is None else sensor
    # The reference has no state: evaluate it on the whole grid at once.
    ref = b.reference(times)
    ref_rows = np.stack([ref.x, ref.y, ref.theta, ref.v, ref.w], axis=-1)
    run_shape = np.broadcast_shapes(q.shape[:-1], *(v.shape for v in p.values()))
    if noise is not None:
        run_shape = np.broadcast_shapes(run_shape, noise.run_shape)
    actuator = Actuator.from_params(p)
    if actuator is not None:
        run_shape = np.broadcast_shapes(run_shape, actuator.run_shape)
    # Channel-major state: each of x, y, theta is a contiguous row of R runs (wmrctl.core.layout).
    q_start = layout.empty(run_shape, 3)
    q_start[...] = q
    q = q_start
    # Compared with |e|² = e_x² + e_y² (the rotation of eq. 4 keeps the distance).
    bound_sq = (
        None if bound is None else np.broadcast_to(np.square(np.asarray(bound, float)), run_shape)
    )

    names = loop_signals(spec, actuated=actuator is not None)
    if record is not None:
        # A controller's diagnostics are recorded only when asked (Controller(diagnostics=)).
        names = recordable_signals(spec, actuated=actuator is not None)
        unknown = sorted(set(record) - set(names))
        if unknown:
            raise ValueError(f"unknown signal(s) {unknown} for {spec.name!r}; known: {names}")
        names = [n for n in names if n in set(record)]
    chosen = compiled_loop.resolve(
        kernel, spec, source=source, sensor=noise, actuator=actuator, names=names
    )
    out = {n: np.empty((times.size,) + run_shape) for n in names}
    ref_columns = {"x_ref": ref.x, "y_ref": ref.y, "theta_ref": ref.theta}
    ref_columns.update(v_ref=ref.v, w_ref=ref.w)
    for name, column in ref_columns.items():
        if name in out:
            out[name][:] = column[(...,) + (None,) * len(run_shape)]

    # The controller only ever sees measured poses, its first one included.
    z0 = call_initial_state(spec, q if noise is None else q + noise.at(0), b.config)
    z = layout.empty(run_shape, len(spec.states))
    z[...] = z0
    if chosen == "numba":
        if compiled_loop.is_plugin_form(spec):
            check_compiled_form(scenario, controller)
        signals, diverged_at = compiled_loop.run(
            b, q, z, source, bound_sq, run_shape, times, ref_rows, names
        )
        for name, arr in out.items():
            if name in signals:
                arr[...] = signals[name]
        if progress is not None:
            progress(times.size - 1)
        return _blank_diverged(LoopResult(times, out, diverged_at, kernel="numba"))
    v_max, w_max = b.v_max, b.w_max
    diverged_at = np.full(run_shape, np.nan)
    alive = np.ones(run_shape, dtype=bool)
    all_alive = True
    if actuator is not None:
        # The actuator's state, the applied command: the reference's at t = 0 (core.actuator).
        u_act = layout.empty(run_shape, 2)
        u_act[..., 0], u_act[..., 1] = ref.v[0], ref.w[0]
    # The disturbance at the RK4 stage times of the first sample; the last stage of a sample is
    # the first of the next, and its first stage is the logged d(t_k).
    d_offsets = stage_times(0.0, dt, substeps)

    # A diverging run overflows on its way out; it is marked and frozen below, and its warnings
    # would only bury the others' results.
    with np.errstate(over="ignore", invalid="ignore"):
        for k, t in enumerate(times):
            if noise is None:
                step = control_step(spec, t, ref_rows[k], q, z, g, setup, v_max, w_max, dt)
                e = step.e
            else:
                # The law sees the measured pose; the log and the metrics the true error.
                q_meas = q + noise.at(k)
                step = control_step(spec, t, ref_rows[k], q_meas, z, g, setup, v_max, w_max, dt)
                e = posture_error(ref_rows[k][0:3], q)
            v, w = step.v, step.w
            last = k == times.size - 1
            # Stage times of [t_k, t_k+1]; the final sample only needs d(t_N) for the log.
            d = np.asarray(source(t + d_offsets[: 1 if last else None]), dtype=float)
            signals = dict(step.logged)
            signals.update(x=q[..., 0], y=q[..., 1], theta=q[..., 2], e_x=e[..., 0], e_y=e[..., 1])
            signals.update(e_theta=e[..., 2], v_cmd=step.v_cmd, w_cmd=step.w_cmd, v=v, w=w)
            signals.update(d_x=d[0, ..., 0], d_y=d[0, ..., 1], d_theta=d[0, ..., 2])
            u = layout.empty(np.broadcast_shapes(np.shape(v), np.shape(w)), 2)
            u[..., 0], u[..., 1] = v, w
            if actuator is not None:
                now = actuator.now(u_act, u)
                signals.update(v_applied=now[..., 0], w_applied=now[..., 1])
            for name, arr in out.items():
                if name in signals:
                    arr[k] = signals[name]
            if bound_sq is not None:
                far = ~(e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1] <= bound_sq)
                newly = alive & far
                if newly.any():
                    diverged_at = np.where(newly, t, diverged_at)
                    alive &= ~far
                    all_alive = False
                    if not alive.any():
                        break  # every row from here on is blanked below
            if last:
                break
            if actuator is None:
                q_next = unicycle_step(t, q, u, dt, p["plant_uncertainty"], d, substeps)
            else:
                q_next, u_next = actuated_step(
                    t, q, u_act, u, dt, actuator, p["plant_uncertainty"], d, substeps
                )
            # One sum is finite exactly when every term is (or it overflowed: then look closer).
            if not (all_alive and np.isfinite(q_next.sum() + u.sum())):
                finite = np.isfinite(q_next).all(axis=-1) & np.isfinite(u).all(axis=-1)
                newly = alive & ~finite
                diverged_at = np.where(newly, t + dt, diverged_at)
                alive &= finite
                all_alive = False
                if not alive.any():
                    for arr in out.values():
                        arr[k + 1 :] = np.nan
                    break
            if all_alive:
                q, z = q_next, step.z_next
                if actuator is not None:
                    u_act = u_next
            else:
                # Frozen runs keep their last finite state so that they cannot poison the batch.
                keep = alive[..., None]
                q = np.where(keep, q_next, q)
                z = np.where(keep, step.z_next, z)
                if actuator is not None:
                    u_act = np.where(keep, u_next, u_act)
            if progress is not None and k % 500 == 0:
                progress(k)
    if progress is not None:
        progress(times.size - 1)
    result = LoopResult(times, out, diverged_at)
    return result if all_alive else _blank_diverged(result)


#: Plug-in compiled forms (``(step, update)``) already checked in this process.
_CHECKED_FORMS = set()

#: Samples of that check: enough for a state and a filter to act, a fraction of a run's cost.
FORM_CHECK_SAMPLES = 100

#: Agreement the check asks for, relative to each signal's size (at least 1).
FORM_CHECK_TOLERANCE = 1e-9


def check_compiled_form(scenario, controller):
    """Check a plug-in's compiled form against its NumPy law, once per process.

    Both loops run the first :data:`FORM_CHECK_SAMPLES` samples of ``scenario`` (its gains and
    initial pose); every recorded signal must agree to :data:`FORM_CHECK_TOLERANCE`. numba
    does not check indices, so a form that reads or writes beyond ``z``, ``p`` or ``out``, or
    that is simply another law, would otherwise give wrong numbers without a word.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str
        A registered controller with a compiled form (``Controller(compiled=...)``).

    Raises
    ------
    wmrctl.compiled.loop.KernelError
        Naming the first signal and sample where the two disagree.
    """
    from ..registry import get_controller
    from ..scenario import with_overrides

    spec = get_controller(controller)
    key = (spec.compiled.step, spec.compiled.update)
    if key in _CHECKED_FORMS:
        return
    _CHECKED_FORMS.add(key)  # before the runs: the compiled one below must not check again
    try:
        dt = scenario.simulation.dt
        duration = min(scenario.simulation.duration, (FORM_CHECK_SAMPLES - 1) * dt)
        short = with_overrides(scenario, {"simulation.duration": duration})
        a = run_loop(short, controller, kernel="numpy")
        b = run_loop(short, controller, kernel="numba")
        problem = _first_disagreement(a, b)
    except BaseException:
        _CHECKED_FORMS.discard(key)
        raise
    if problem is not None:
        _CHECKED_FORMS.discard(key)
        raise compiled_loop.KernelError(
            f"controller {spec.name!r}: its compiled form disagrees with its law: {problem} "
            f'(docs/engines.md, "A plug-in\'s compiled form")'
        )


def precheck_compiled(scenario, controller):
    """What a command does before its runs start, in its own process, for each controller:
    compile a plug-in's form and check it (:func:`check_compiled_form`) if ``"auto"`` would
    run it on ``scenario``. A bad form is then one :class:`~wmrctl.compiled.loop.KernelError`
    there, not a failed run in a worker; forked workers inherit the compiled, checked form."""
    from ..registry import get_controller

    spec = get_controller(controller)
    if compiled_loop.is_plugin_form(spec) and compiled_loop.check_env() != "numpy":
        if compiled_loop.why_not_scenario(spec, scenario, ()) is None:
            check_compiled_form(scenario, controller)


def _first_disagreement(a, b):
    """Where two loop results first differ beyond the tolerance, in words, or None: the
    earliest sample, and there the command before what follows from it (the pose)."""
    first = []
    for order, name in enumerate(sorted(a.signals, key=lambda n: n not in ("v_cmd", "w_cmd"))):
        x, y = a.signals[name], b.signals[name]
        scale = max(1.0, float(np.nanmax(np.abs(np.where(np.isfinite(x), x, 0.0)), initial=0)))
        with np.errstate(invalid="ignore"):
            same = (x == y) | (np.isnan(x) & np.isnan(y))
            same |= np.abs(x - y) <= FORM_CHECK_TOLERANCE * scale
        bad = np.argwhere(~same.reshape(len(x), -1))
        if len(bad):
            k, r = (int(i) for i in bad[0])
            first.append((k, order, name, r))
    if not first:
        return None
    k, _, name, r = min(first)
    x, y = (res.signals[name].reshape(len(res.time), -1)[k, r] for res in (a, b))
    return f"{name} at t = {a.time[k]:g} s is {x:.10g} by the law, {y:.10g} compiled"


def _blank_diverged(result):
    """A diverged run's samples from its divergence on are not results: blank them."""
    times, diverged_at = result.time, result.diverged_at
    after = times.reshape((-1,) + (1,) * np.ndim(diverged_at)) >= diverged_at
    for arr in result.signals.values():
        arr[after] = np.nan
    return result
