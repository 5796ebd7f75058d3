"""Numerical honesty: the checks that keep a run from reporting a wrong number quietly.

:func:`wmrctl.simulate` calls these (``checks=True``, the default); each can be called on its own.

* :func:`preflight` (before the run): the reference can be built and is finite at every sample.
  A reference of absurd size or speed (``radius = 1e308``, ``period = 1e-300``, waypoints whose
  knot times collapse) is bad input, a :class:`~wmrctl.scenario.ScenarioError` naming the
  ``[reference]`` section, not a "diverged" run or a traceback from deep inside the loop.
* :func:`sampled_stability <wmrctl.systems.stability.sampled_stability>` (after the run): a
  dt too large for the gains makes the sampled loop locally unstable even when the run stays
  bounded. Such a run gets ``status = "unstable"``. The check linearises the *nominal* loop
  (Δ = 0, d = 0) about perfect tracking of the reference, the one operating point of wmrctl's
  linearisations (the same map as the ``wmrctl linearize`` studies; see
  :mod:`wmrctl.systems.stability`), for any registered controller.
* :func:`integration_error` (after the run): the plant's RK4 step over the samples where it is
  hardest (largest |w|, |v|) is compared with ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10)
  from the same pose with the same held command and disturbance (with an ``[actuator]``, the
  applied command's exact course over the sample). A per-sample error above
  :data:`INTEGRATION_TOLERANCE` gives ``status = "inaccurate"`` (raise ``substeps`` or lower dt).

A diverged run keeps ``status = "diverged"``; its message gets the stability verdict appended
when that explains it. Statuses ``unstable`` and ``inaccurate`` keep their metrics (they describe
what was simulated) but are not ``ok``: the command line exits with code 3 and says why.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

from ..controllers import params as P
from ..core.actuator import ACTUATOR_SIGNALS, Actuator
from ..core.disturbance import make_disturbance
from ..core.plant import unicycle_rhs
from ..core.trajectory import SIGNALS as REFERENCE_SIGNALS
from ..core.trajectory import make_reference
from ..scenario import MAX_COORDINATE, ScenarioError

#: Largest plant integration error per sample [m for x, y; rad for theta] of an honest run: a
#: thousandth of the ~1 cm tracking errors the paper's Fig. 7 resolves. The paper's grid
#: (dt = 0.01 s, 4 RK4 substeps) is ~1e-13; dt = 0.5 s is ~1e-5, dt = 1 s ~1e-3 (|w| ~ 10 rad/s).
INTEGRATION_TOLERANCE = 1e-5

#: Samples re-integrated by :func:`integration_error`: the largest |w|, the largest |v| and a few
#: spread over the run.
INTEGRATION_SAMPLES = 12

STATUSES = ("ok", "unstable", "inaccurate", "diverged", "solve_failed")

#: A controller that solves an optimisation at each sample (``mpc``) logs this signal: 0 where
#: the solve succeeded, the solver's (non-zero) exit flag where it failed. Its command there is
#: NaN (never a silent zero), so the run stops as a diverged one would, with the status
#: ``solve_failed`` instead of ``diverged`` (:func:`solve_failure`).
SOLVE_FAILED = "solve_failed"


def solve_failure(signals, times, controller):
    """``(k, message)`` of the first sample whose solve failed (``signals["solve_failed"]``
    non-zero), or ``(None, "")``; ``signals`` of one run, shape (K,)."""
    flags = signals.get(SOLVE_FAILED)
    if flags is None:
        return None, ""
    bad = np.flatnonzero(np.nan_to_num(np.asarray(flags, dtype=float)) != 0)
    if not bad.size:
        return None, ""
    from ..controllers.mpc import DAQP_FLAGS

    k = int(bad[0])
    flag = int(np.asarray(flags, dtype=float)[k])
    what = DAQP_FLAGS.get(flag, "unknown")
    return k, (
        f"controller {controller!r}: the QP solve failed at t = {float(times[k]):.4g} s "
        f"(DAQP exit flag {flag}: {what}); the run is stopped there (its command is NaN, never "
        "a silent zero): raise [mpc] iter_limit or check the weights"
    )


_POSE_SIGNALS = ("x_ref", "y_ref", "theta_ref")


def quiet_fp(fn):
    """Run ``fn`` with NumPy floating-point warnings off.

    A diverging run overflows on its way to inf; the divergence detection reports that in one
    line, so the RuntimeWarnings would only add lines of noise to stderr (and, under
    ``-W error``, turn a reported divergence into an exception).
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with np.errstate(all="ignore"):
            return fn(*args, **kwargs)

    return wrapper


def preflight(scenario, source=None) -> None:
    """Check that the scenario's reference can be built and is finite on the whole sample grid.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    source : str, optional
        The scenario's file, named in the error.

    Raises
    ------
    ScenarioError
        ``<source>: [reference] ...`` naming the first non-finite signal and its time.
    """
    times = scenario.times
    try:
        with np.errstate(all="ignore"):
            sample = make_reference(scenario.reference, scenario.simulation.duration)(times)
    except (ValueError, ArithmeticError) as err:
        raise ScenarioError(
            f"cannot build the reference: {err}", source=source, section="reference"
        ) from None
    values = (sample.x, sample.y, sample.theta, sample.v, sample.w)
    for name, value in zip(REFERENCE_SIGNALS, values, strict=True):
        value = np.broadcast_to(value, times.shape)
        bad = np.flatnonzero(~np.isfinite(value))
        if bad.size:
            k = bad[0]
            raise ScenarioError(
                f"the reference is not finite: {name} = {float(value[k])} at t = {times[k]:.4g} s "
                "(check its size, speed and period)",
                source=source,
                section="reference",
            )
        far = np.flatnonzero(np.abs(value) > MAX_COORDINATE) if name in _POSE_SIGNALS else []
        if len(far):
            k = far[0]
            raise ScenarioError(
                f"the reference leaves the +-{MAX_COORDINATE:g} world: {name} = "
                f"{float(value[k]):.4g} at t = {times[k]:.4g} s (scenario.MAX_COORDINATE)",
                source=source,
                section="reference",
            )


def _hard_samples(timeseries, n):
    """Indices k < N of the samples where the held-command step is hardest, plus a spread."""
    return hard_samples(
        timeseries["v"].to_numpy(),
        timeseries["w"].to_numpy(),
        timeseries[["x", "y", "theta"]].to_numpy(),
        n,
    )


def hard_samples(v, w, pose, n=INTEGRATION_SAMPLES):
    """Indices k < N of the samples where the held-command step is hardest, plus a spread.

    Parameters
    ----------
    v, w : numpy.ndarray, shape (N + 1,)
        The held commands of one run.
    pose : numpy.ndarray, shape (N + 1, 3)
        Its poses.
    n : int
        About how many samples: a third by largest |w|, a third by largest |v|, a third spread.
    """
    v = np.abs(np.asarray(v, dtype=float)[:-1])
    w = np.abs(np.asarray(w, dtype=float)[:-1])
    pose = np.asarray(pose, dtype=float)
    ok = (
        np.isfinite(v)
        & np.isfinite(w)
        & np.isfinite(pose[:-1]).all(1)
        & np.isfinite(pose[1:]).all(1)
    )
    good = np.flatnonzero(ok)
    if good.size == 0:
        return good
    third = max(1, n // 3)
    by_w = good[np.argsort(w[good])[::-1][:third]]
    by_v = good[np.argsort(v[good])[::-1][:third]]
    spread = good[np.linspace(0, good.size - 1, third).round().astype(int)]
    return np.unique(np.concatenate([by_w, by_v, spread]))


#: Most right-hand-side evaluations the reference integrator may spend on one checked sample
#: (DOP853 uses 12 per step: about 1,700 steps, far more than a smooth sample needs). When it is
#: exhausted the sample cannot be checked and the run is reported ``inaccurate``.
MAX_RHS_CALLS = 20_000


class _BudgetExhausted(Exception):
    """The reference integrator hit :data:`MAX_RHS_CALLS`."""


def integration_error(scenario, timeseries, params=None, n=INTEGRATION_SAMPLES):
    """Largest per-sample error of the simulated plant step against ``solve_ivp``.

    For each checked sample k, eq. (1) is integrated over [t_k, t_k + dt] from the logged pose
    q_k with the logged held command (v_k, w_k), the run's Δ and disturbance d(t), by DOP853 at
    rtol = 1e-10, atol = 1e-12, and compared with the logged q_{k+1}. A sample in which a step
    disturbance switches on is skipped (both integrators smear the jump differently).

    The cost is bounded: each checked sample may take at most :data:`MAX_RHS_CALLS` evaluations
    of eq. (1); a sample that needs more (or on which the integrator fails) gives an infinite
    error, so the run is reported ``inaccurate`` in one line.

    Returns
    -------
    error : float
        Max over the checked samples of max(|Δx|, |Δy|, |Δθ|) [m, rad]; 0.0 if none was checked;
        inf if a sample could not be integrated within the budget.
    time : float
        t_k [s] of that sample (NaN if none).
    """
    p = P.common_params(scenario)
    p.update({k: v for k, v in (params or {}).items() if k in P.COMMON + P.ACTUATOR})
    actuator = Actuator.from_params(p)
    return plant_step_error(
        timeseries["time"].to_numpy(),
        timeseries[["x", "y", "theta"]].to_numpy(),
        timeseries[["v", "w"]].to_numpy(),
        scenario.simulation.dt,
        float(p["plant_uncertainty"]),
        make_disturbance(scenario.disturbance),
        getattr(scenario.disturbance, "start_time", None),
        n,
        actuator=actuator,
        applied=None if actuator is None else timeseries[list(ACTUATOR_SIGNALS)].to_numpy(),
    )


def plant_step_error(t, pose, u, dt, uncertainty, source, start=None, n=INTEGRATION_SAMPLES,
                     stop_above=np.inf, actuator=None, applied=None):  # fmt: skip
    """:func:`integration_error` of one run given as arrays (the batch engine's per-run check).

    Parameters
    ----------
    t : numpy.ndarray, shape (N + 1,)
        Sample times [s].
    pose : numpy.ndarray, shape (N + 1, 3)
        The logged poses.
    u : numpy.ndarray, shape (N + 1, 2)
        The logged held commands (v, w).
    dt : float
        Sample time [s].
    uncertainty : float
        The run's Δ.
    source : callable
        The run's disturbance d(t) -> (3,).
    start : float, optional
        Switch-on time of a step disturbance (that sample is skipped).
    n : int
        About how many samples to check (:func:`hard_samples`).
    stop_above : float
        Return at the first checked sample whose error exceeds this (the verdict is then
        known; the batch engine passes the tolerance). Default: check every sample.
    actuator : wmrctl.core.actuator.Actuator, optional
        The run's actuator (one run's parameters): the reference integration then drives
        eq. (1) with the applied command's exact course over the sample,
        ``actuator.at(applied[k], u[k], time - t[k])``, not with ``u[k]`` held.
    applied : numpy.ndarray, shape (N + 1, 2), optional
        The logged applied commands ``v_applied, w_applied`` (with ``actuator``).

    Returns
    -------
    error, time : float
        As :func:`integration_error` (with ``stop_above``, the first error above it).
    """
    from scipy.integrate import solve_ivp

    gain = float(uncertainty)
    worst, at = 0.0, float("nan")
    checked = hard_samples(u[:, 0], u[:, 1], pose, n)
    if actuator is not None:
        checked = np.union1d(checked, kink_samples(actuator, applied, u, pose, dt, n))
    for k in checked:
        if start is not None and t[k] < start < t[k] + dt:
            continue

        calls = [0]

        def rhs(time, q, k=k, calls=calls):
            # A bounded cost whatever the values: an absurd command (a gain of 1e30) makes the
            # reference integrator shrink its step without end.
            calls[0] += 1
            if calls[0] > MAX_RHS_CALLS:
                raise _BudgetExhausted
            if actuator is None:
                return unicycle_rhs(q, u[k], gain, source(time))
            return unicycle_rhs(q, actuator.at(applied[k], u[k], time - t[k]), gain, source(time))

        try:
            sol = solve_ivp(
                rhs, (t[k], t[k] + dt), pose[k], method="DOP853", rtol=1e-10, atol=1e-12
            )
        except _BudgetExhausted:
            return float("inf"), float(t[k])
        if not sol.success:
            return float("inf"), float(t[k])
        err = float(np.max(np.abs(sol.y[:, -1] - pose[k + 1])))
        if err > worst:
            worst, at = err, float(t[k])
        if worst > stop_above:
            break
    return worst, at


def kink_samples(actuator, applied, u, pose, dt, n=INTEGRATION_SAMPLES):
    """Indices k < N of samples in which a rate limit lets go of the applied command.

    There the applied command's slope jumps (from the rate limit to the lag's), and RK4,
    exact for smooth inputs to h^4, is only second order: these are the samples where an
    actuated step is hardest. About ``n // 3`` of them, spread over the run.
    """
    rate = np.asarray(actuator.rate_limit, dtype=float)
    if np.all(np.isinf(rate)) or applied is None:
        return np.zeros(0, dtype=int)
    tau = np.asarray(actuator.time_constant, dtype=float)
    with np.errstate(invalid="ignore"):
        e = np.abs(np.asarray(u, float)[:-1] - np.asarray(applied, float)[:-1])
        t1 = np.maximum(e - np.where(tau > 0, rate * tau, 0.0), 0.0) / rate
        ok = np.isfinite(pose[:-1]).all(1) & np.isfinite(pose[1:]).all(1)
        kinks = np.flatnonzero(((t1 > 0) & (t1 < dt)).any(axis=1) & ok)
    if kinks.size == 0:
        return kinks
    third = max(1, n // 3)
    return kinks[np.unique(np.linspace(0, kinks.size - 1, third).round().astype(int))]


def disturbance_rates(config):
    """Size and speed of a disturbance section, for :func:`integration_bound`.

    Parameters
    ----------
    config : Section or types.SimpleNamespace
        A ``[disturbance]`` section (or the batch engine's per-run namespace of it: amplitudes
        of shape (R, 3) allowed).

    Returns
    -------
    speed : float or numpy.ndarray, shape (R,)
        An upper bound of |d_x| + |d_y| + |d_theta| [m/s + rad/s] at any time.
    turn : float or numpy.ndarray
        An upper bound of |d_theta| [rad/s].
    omega : float or numpy.ndarray
        Its highest angular frequency [rad/s] (0 for none and a step: constant between jumps,
        and the jump's sample is not checked).
    """
    kind = config.kind
    if kind == "none":
        return 0.0, 0.0, 0.0
    a = np.abs(np.asarray(config.amplitude, dtype=float))
    if kind == "noise":
        # K components of amplitude rms·sqrt(2/K): |d| <= rms·sqrt(2K).
        a = a * np.sqrt(2.0 * int(config.components))
        omega = 2.0 * np.pi * float(config.bandwidth)
    elif kind == "sinusoid":
        f = np.abs(np.asarray(config.frequency, dtype=float))
        omega = 2.0 * np.pi * np.max(np.where(a > 0, f, 0.0), axis=-1)
    else:  # step
        omega = 0.0
    return a.sum(axis=-1), a[..., 2], omega


def integration_bound(v, w, dt, substeps, uncertainty=0.0, disturbance=(0.0, 0.0, 0.0),
                      actuator=None, applied=None):  # fmt: skip
    """An upper bound of the per-sample plant integration error, from the run's peak rates.

    RK4 with h = dt / substeps makes a local error of order h^5 times the fifth-order
    derivatives of eq. (1) along the step. With the speed bound M (robot plus disturbance) and
    the rate bound Λ = |(1 + Δ) w| + |d_θ| + ω (ω the disturbance's highest angular frequency)
    every such derivative is at most M·Λ^4 (eq. (1) depends on the state through θ only; for a
    held command it is exactly v·Λ^4 for cos(Λt), whose Simpson error is h^5/2880 of that), so
    ``substeps · M · Λ^4 · h^5`` bounds a sample's error with a margin of more than ten; and
    no step can be off by more than the distance both integrators may travel, ``2·M·dt``.
    ``tests/engines/test_batch_checks.py`` checks the bound against :func:`integration_error`.

    Parameters
    ----------
    v, w : array_like, shape (N + 1, ...)
        Held commands over the run (time first; NaN samples, after a divergence, are ignored).
    dt : float
    substeps : int
    uncertainty : float or array_like, shape (...)
        Δ per run.
    disturbance : tuple
        ``(speed, turn, omega)`` of :func:`disturbance_rates`.
    actuator : wmrctl.core.actuator.Actuator, optional
        The runs' actuator (parameters of shape (..., 2)). The applied command lies between
        its value at the sample and the command sent, so the peaks are taken over both; a lag
        ``tau`` adds ``1/tau`` to the rate bound (the n-th derivative of ``e·exp(-t/tau)`` is
        ``e/tau^n``) and a factor 2 (the product of two varying factors); a rate limit ``a``
        adds the error of RK4 across the sample where the limit lets go (the slope jumps,
        RK4 is second order there): ``(1 + Δ)(a_v + a_w (1 + M dt)) h^2 / 4``, about seven
        times the largest error measured on such samples.
    applied : tuple of array_like, shape (N + 1, ...), optional
        ``(v_applied, w_applied)`` over the run (with ``actuator``).

    Returns
    -------
    numpy.ndarray, shape (...)
        The bound [m, rad] per run.
    """
    gain = np.abs(1.0 + np.asarray(uncertainty, dtype=float))
    with np.errstate(invalid="ignore", over="ignore"):
        v_peak = np.nanmax(np.abs(np.asarray(v, dtype=float)), axis=0, initial=0.0)
        w_peak = np.nanmax(np.abs(np.asarray(w, dtype=float)), axis=0, initial=0.0)
        speed, turn, omega = disturbance
        kink = 0.0
        factor = 1.0
        h = dt / substeps
        lag_rate = 0.0
        if actuator is not None:
            va, wa = (np.abs(np.asarray(a, dtype=float)) for a in applied)
            v_peak = np.maximum(v_peak, np.nanmax(va, axis=0, initial=0.0))
            w_peak = np.maximum(w_peak, np.nanmax(wa, axis=0, initial=0.0))
            tau = np.asarray(actuator.time_constant, dtype=float)
            tau_min = np.min(np.where(tau > 0, tau, np.inf), axis=-1)
            lag_rate = np.where(np.isfinite(tau_min), 1.0 / tau_min, 0.0)
            factor = 2.0
            limit = np.asarray(actuator.rate_limit, dtype=float)
            limit = np.where(np.isfinite(limit), limit, 0.0)
        m = gain * v_peak + speed
        rate = gain * w_peak + turn + omega + lag_rate
        local = factor * substeps * m * rate**4 * h**5
        if actuator is not None:
            kink = gain * (limit[..., 0] + limit[..., 1] * (1.0 + m * dt)) * h**2 / 4.0
        return np.minimum(local + kink, 2.0 * m * dt)


#: Longest run (samples) whose loop :func:`instability_message` rebuilds at dt / 10.
_MAX_SMALLER_DT_SAMPLES = 200_000


def instability_message(stability, scenario, controller, params=None):
    """Why the sampled loop is locally unstable, in one line (``stability`` is unstable).

    The dt advice is given only when it is right: the map is finite and, linearised at a ten
    times smaller dt at the same instants, stable (the continuous loop decays: sampling makes
    it unstable). A non-finite map (the loop overflows or returns NaN one sample from perfect
    tracking) and a loop that is unstable at the smaller dt too (a gain of the wrong sign, a
    law that pushes errors up) say so instead.
    """
    from ..systems.stability import OPERATING_POINT, RHO_TOLERANCE, max_rho

    rho = np.asarray(stability.rho, dtype=float)
    if not np.isfinite(rho).all():
        k = int(np.flatnonzero(~np.isfinite(rho))[0])
        return (
            f"the linearised one-sample error map of the {OPERATING_POINT} is not finite at "
            f"t = {float(stability.times[k]):.4g} s: one sample from perfect tracking the loop's "
            "command or state is already inf or NaN, whatever dt (check the gains and the "
            "controller's law)"
        )
    small = stability.dt / 10.0
    times = stability.times[rho > 1.0 + RHO_TOLERANCE][:4]
    what = stability.describe()
    if scenario.n_samples > _MAX_SMALLER_DT_SAMPLES:
        # The loop at dt / 10 would evaluate the reference on ten times the grid.
        return (
            f"{what}: dt is too large for the gains, or a gain is wrong (not checked at a "
            f"smaller dt: more than {_MAX_SMALLER_DT_SAMPLES} samples)"
        )
    try:
        with np.errstate(all="ignore"):
            rho_small = max_rho(scenario, controller, small, times, params)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        rho_small = float("nan")
    if np.isfinite(rho_small) and rho_small <= 1.0 + RHO_TOLERANCE * small / stability.dt:
        return (
            f"{what}: dt is too large for the gains (at dt = {small:g} s the same map has "
            f"spectral radius {rho_small:.4g}), so small errors grow (or sit on a limit cycle) "
            "instead of decaying"
        )
    return (
        f"{what}; at dt = {small:g} s it is unstable too (spectral radius {rho_small:.4g}): "
        "the gains or the controller's law, not dt alone, make the loop unstable (a gain of "
        "the wrong sign, or far too large)"
    )


def inaccurate_message(err, at, substeps):
    """Why a run's plant integration is not trustworthy: error ``err`` at ``at`` [s]."""
    if np.isinf(err):
        return (
            f"the plant step at t = {at:.4g} s could not be checked: solve_ivp needed more than "
            f"{MAX_RHS_CALLS} evaluations of eq. (1) (the command changes too fast for dt); "
            "the run's integration is not trustworthy"
        )
    return (
        f"plant integration error {err:.3g} per sample at t = {at:.4g} s exceeds "
        f"{INTEGRATION_TOLERANCE:g} (RK4 with {substeps} substeps against "
        "solve_ivp): raise [simulation] substeps or lower dt"
    )


@dataclass(frozen=True)
class StabilityVerdict:
    """The sampled-stability check of one loop (:func:`stability_verdict`).

    Attributes
    ----------
    rho_max, rho_time : float
        The worst spectral radius and its time [s] (NaN when not checked: not the kinematic
        plant, or fewer than two samples).
    unstable : bool
    reason : str
        :func:`instability_message` when unstable, else empty.
    """

    rho_max: float = float("nan")
    rho_time: float = float("nan")
    unstable: bool = False
    reason: str = ""


#: The verdicts kept by :func:`shared_verdicts` (None outside it).
_SHARED = contextvars.ContextVar("wmrctl_shared_verdicts", default=None)


@contextlib.contextmanager
def shared_verdicts():
    """Within this block, :func:`stability_verdict` is computed once per loop that differs only
    in its initial pose, and reused for the others.

    The verdict does not depend on the initial pose (:func:`stability_verdict`), while it
    costs one python-control linearisation of the closed loop per checked sample: a study that
    simulates the same loop from several initial poses (e.g. the perturbation runs of
    ``wmrctl linearize``) pays it once. Every verdict, and so every status and message, is
    the one computed without the block (the same function on the same nominal loop); the
    cache ends with the block.

    Yields
    ------
    None
    """
    token = _SHARED.set({})
    try:
        yield
    finally:
        _SHARED.reset(token)


def _verdict_key(scenario, controller, params):
    """The key of a verdict in :func:`shared_verdicts`: the scenario with its initial pose
    zeroed, the controller object and the overrides (None when one is not hashable)."""
    from ..registry import get_controller

    sim = scenario.simulation
    start = dataclasses.replace(sim, initial_pose=(0.0, 0.0, 0.0))
    try:
        key = (
            dataclasses.replace(scenario, simulation=start),
            id(get_controller(controller)),
            None if params is None else tuple(sorted(params.items())),
        )
        hash(key)
    except TypeError:
        return None
    return key


def stability_verdict(scenario, controller, params=None) -> StabilityVerdict:
    """Run the sampled-stability check of ``controller`` on ``scenario`` (:func:`verify_run`'s).

    It depends on the nominal loop only (:func:`wmrctl.systems.stability.nominal`): the
    reference, dt, substeps, the controller's settings and gains and the actuator limits, not
    on Δ, the disturbance, the sensor noise or the initial pose; the batch engine runs it once
    per class of runs that share those (:mod:`wmrctl.engines.batch_checks`), and inside
    :func:`shared_verdicts` it is reused for runs that differ only in their initial pose.
    """
    shared = _SHARED.get()
    key = None if shared is None else _verdict_key(scenario, controller, params)
    if key is not None and key in shared:
        return shared[key]
    verdict = _stability_verdict(scenario, controller, params)
    if key is not None:
        shared[key] = verdict
    return verdict


def _stability_verdict(scenario, controller, params=None) -> StabilityVerdict:
    with np.errstate(all="ignore"):
        # Imported here: the stability check builds python-control systems, and preflight (the
        # check before any run, also used by `wmrctl scenario`) must not import python-control.
        from ..systems.stability import sampled_stability

        # One column solve per checked sample (compat.state_jacobian): the same map to
        # rounding, ~10x cheaper than python-control's one evaluation per state.
        stability = sampled_stability(scenario, controller, params, columns=True)
    if stability is None:
        return StabilityVerdict()
    t, rho = stability.worst
    if stability.stable:
        return StabilityVerdict(rho, t)
    return StabilityVerdict(
        rho, t, True, instability_message(stability, scenario, controller, params)
    )


def verify_run(scenario, controller, timeseries, params=None, status="ok", message=""):
    """Apply the after-run checks to a simulated run.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str or wmrctl.controllers.spec.Controller
        As given to :func:`wmrctl.simulate`.
    timeseries : pandas.DataFrame
        The run's time series.
    params : dict, optional
        As given to :func:`wmrctl.simulate`.
    status, message : str
        The run's status (``"ok"`` or ``"diverged"``) and message so far.

    Returns
    -------
    status : str
        One of :data:`STATUSES`.
    message : str
        Why the status is not ``ok`` (empty when it is).
    checks : dict
        ``rho_max`` and ``rho_time`` (NaN when not checked), ``integration_error`` [m, rad per
        sample] and ``integration_time``.
    """
    verdict = stability_verdict(scenario, controller, params)
    checks = {"rho_max": verdict.rho_max, "rho_time": verdict.rho_time}
    unstable, reason = verdict.unstable, verdict.reason
    if status == "diverged":
        if unstable:
            message = f"{message}; {reason}"
        checks.update(integration_error=np.nan, integration_time=np.nan)
        return status, message, checks
    if scenario.plant.model == "kinematic":
        err, at = integration_error(scenario, timeseries, params)
    else:
        err, at = np.nan, np.nan
    checks.update(integration_error=err, integration_time=at)
    inaccurate = inaccurate_message(err, at, scenario.simulation.substeps)
    if unstable:
        message = f"{reason}; the metrics are not those of a working loop"
        if err > INTEGRATION_TOLERANCE:
            message += f"; also {inaccurate}"
        return "unstable", message, checks
    if err > INTEGRATION_TOLERANCE:
        return "inaccurate", inaccurate, checks
    return status, message, checks
