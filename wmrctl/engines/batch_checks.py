"""The checks of :mod:`wmrctl.engines.checks` for every run of a batch, at a small cost.

A batch run gets the status :func:`wmrctl.simulate` gives its scenario
(:func:`wmrctl.engines.batch.case_scenario`): ``diverged``, else ``unstable`` when its sampled
loop is locally unstable, else ``inaccurate`` when its plant integration error exceeds
:data:`~wmrctl.engines.checks.INTEGRATION_TOLERANCE`, else ``ok``. The two checks are paid for
differently, according to what their verdicts depend on.

**Sampled stability: once per class.** The check linearises the *nominal* loop (Δ = 0, d = 0,
no pose noise) about perfect tracking of the reference
(:func:`wmrctl.systems.stability.nominal`), so its verdict depends on the reference, dt,
substeps and the controller's settings, which a batch shares, and on the per-run keys that reach
that loop: the controller's own gains (its section's keys) and the actuator limits
(``robot.v_max``, ``robot.w_max``: a saturated command has no slope). It does not depend on the
initial pose (the operating point is the reference itself), Δ, the disturbance, the sensor's
noise or another controller's gains. Runs that agree on every key that matters form a *class*;
the check runs once per class, on the scenario of its first run, and is exact for every other
run of the class (the same nominal loop). A Monte Carlo study has one class per controller; a
sweep over gains or limits one per grid point. Each class is one task of the execution layer,
run beside the batch's chunks.

**Integration accuracy: per run, cheaply.** The error depends on each run's own commands, Δ and
disturbance (a run that turns faster integrates worse), so no class is sound for it. Each run's
peak rates give an upper bound of its error (:func:`wmrctl.engines.checks.integration_bound`);
where that bound is below the tolerance (the paper's dt = 0.01 s with 4 substeps: every run of
sane gains, bounds ~1e-9) the run is accurate whatever :func:`simulate
<wmrctl.simulate>` would measure, and only the other runs (coarse dt, huge commands) are
measured exactly as :func:`wmrctl.simulate` measures them
(:func:`wmrctl.engines.checks.plant_step_error`, up to ~20 ms a run, stopping at the first
sample above the tolerance), in the chunk's own worker.

This module does not import python-control; the stability task imports it when it runs.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd

from ..controllers import params as P
from ..core.actuator import ACTUATOR_SIGNALS, Actuator
from ..core.disturbance import make_disturbance
from ..registry import controllers as registered
from ..registry import get_controller
from .checks import (
    INTEGRATION_TOLERANCE,
    StabilityVerdict,
    disturbance_rates,
    inaccurate_message,
    integration_bound,
    plant_step_error,
    stability_verdict,
)

#: Per-run keys that do not reach the nominal loop the stability check linearises.
NOMINAL_FREE_KEYS = ("simulation.initial_pose", "plant.uncertainty")
NOMINAL_FREE_SECTIONS = ("disturbance", "sensor")

#: Signals a chunk logs for the integration check (besides the metrics' x, y, v, w).
SIGNALS = ("theta",)

#: And with an actuator: the applied command (:func:`check_signals`).
ACTUATED_SIGNALS = SIGNALS + ACTUATOR_SIGNALS


def check_signals(actuated):
    """The signals a chunk logs for the integration check, with or without an actuator."""
    return ACTUATED_SIGNALS if actuated else SIGNALS


#: Estimated cost of one stability task in run-samples (about 0.2 s, for the local backend's
#: choice between in-process and a pool).
STABILITY_COST = 500_000


def stability_keys(cases, controller) -> list:
    """The case keys that can change ``controller``'s stability verdict (module docstring)."""
    spec = get_controller(controller)
    others = {s.section for s in registered() if s.section != spec.section}
    keep = []
    for key in cases:
        section = key.partition(".")[0]
        if key in NOMINAL_FREE_KEYS or section in NOMINAL_FREE_SECTIONS or section in others:
            continue
        keep.append(key)
    return keep


def stability_classes(cases, n, controller):
    """The classes of runs with one stability verdict.

    Returns
    -------
    first : numpy.ndarray of int
        The first run of each class.
    index : numpy.ndarray of int, shape (n,)
        The class of each run.
    """
    keys = stability_keys(cases, controller)
    if not keys:
        return np.zeros(1, dtype=int), np.zeros(n, dtype=int)
    table = np.concatenate([np.asarray(cases[k], dtype=float).reshape(n, -1) for k in keys], 1)
    _, first, index = np.unique(table, axis=0, return_index=True, return_inverse=True)
    return first, np.asarray(index).reshape(-1)


def stability_task(scenario, controller) -> StabilityVerdict:
    """The stability verdict of a class, from its first run's scenario (a task)."""
    return stability_verdict(scenario, controller)


def _run_value(value, i, n):
    return value[i] if isinstance(value, np.ndarray) and value.ndim and len(value) == n else value


def chunk_integration(scenario, controller, inputs, signals, time, diverged_at):
    """Integration check of every run of a chunk (module docstring).

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        The batch's scenario.
    controller : str
    inputs : wmrctl.engines.batch._Inputs
        The chunk's per-run inputs.
    signals : dict of str -> numpy.ndarray, shape (K, n)
        The logged ``x, y, theta, v, w``.
    time : numpy.ndarray, shape (K,)
    diverged_at : numpy.ndarray, shape (n,)

    Returns
    -------
    error, at : numpy.ndarray, shape (n,)
        :func:`wmrctl.engines.checks.integration_error` of each run that was measured (for an
        inaccurate run the first checked sample above the tolerance: the verdict is known
        then), the bound of the others (below the tolerance), NaN for a diverged run; and the
        time [s] of the measured sample (NaN where not measured).
    """
    n = inputs.n
    sim = scenario.simulation
    base = P.common_params(scenario)["plant_uncertainty"]
    delta = np.broadcast_to(inputs.params.get("plant_uncertainty", base), (n,))
    dist = SimpleNamespace(**inputs.disturbance)
    base_params = P.common_params(scenario)
    act_params = {k: inputs.params.get(k, base_params.get(k)) for k in P.ACTUATOR}
    actuator = None if act_params["actuator_tau_v"] is None else Actuator.from_params(act_params)
    applied = None if actuator is None else (signals["v_applied"], signals["w_applied"])
    bound = integration_bound(
        signals["v"], signals["w"], sim.dt, sim.substeps, delta, disturbance_rates(dist),
        actuator, applied,
    )  # fmt: skip
    bound = np.broadcast_to(bound, (n,))
    diverged = np.isfinite(diverged_at)
    error = np.where(diverged, np.nan, bound)
    at = np.full(n, np.nan)
    start = inputs.disturbance.get("start_time")
    for i in np.flatnonzero(~diverged & ~(bound <= INTEGRATION_TOLERANCE)):
        source = make_disturbance(
            SimpleNamespace(**{k: _run_value(v, i, n) for k, v in inputs.disturbance.items()})
        )
        pose = np.stack([signals[c][:, i] for c in ("x", "y", "theta")], axis=1)
        u = np.stack([signals["v"][:, i], signals["w"][:, i]], axis=1)
        own, own_applied = None, None
        if actuator is not None:
            own = Actuator(
                np.broadcast_to(actuator.time_constant, (n, 2))[i],
                np.broadcast_to(actuator.rate_limit, (n, 2))[i],
            )
            own_applied = np.stack([a[:, i] for a in applied], axis=1)
        error[i], at[i] = plant_step_error(
            time, pose, u, sim.dt, float(delta[i]), source, start,
            stop_above=INTEGRATION_TOLERANCE, actuator=own, applied=own_applied,
        )  # fmt: skip
    return error, at


def statuses(diverged_at, classes, verdicts, error, at, substeps):
    """Each run's status, the numbers behind it and one message per status.

    Parameters
    ----------
    diverged_at : numpy.ndarray, shape (R,)
    classes : numpy.ndarray of int, shape (R,)
        The stability class of each run (:func:`stability_classes`).
    verdicts : sequence of StabilityVerdict
        One per class.
    error, at : numpy.ndarray, shape (R,)
        :func:`chunk_integration`'s.
    substeps : int

    Returns
    -------
    status : numpy.ndarray of str, shape (R,)
    checks : pandas.DataFrame
        ``rho_max``, ``rho_time``, ``integration_error``, ``integration_time`` per run.
    messages : dict of str -> str
        For each status but ``ok`` found: why, for the first run that has it.
    """
    rho = np.array([v.rho_max for v in verdicts], dtype=float)[classes]
    rho_t = np.array([v.rho_time for v in verdicts], dtype=float)[classes]
    unstable = np.array([v.unstable for v in verdicts], dtype=bool)[classes]
    diverged = np.isfinite(diverged_at)
    inaccurate = ~diverged & (error > INTEGRATION_TOLERANCE)
    status = np.where(
        diverged,
        "diverged",
        np.where(unstable, "unstable", np.where(inaccurate, "inaccurate", "ok")),
    )
    messages = {}
    for name in ("diverged", "unstable", "inaccurate"):
        found = np.flatnonzero(status == name)
        if not found.size:
            continue
        i = int(found[0])
        reason = verdicts[classes[i]].reason
        if name == "diverged":
            text = f"run {i} diverged at t = {diverged_at[i]:.4g} s"
            text += f"; {reason}" if reason else ""
        elif name == "unstable":
            text = f"{reason}; the metrics are not those of a working loop"
        else:
            worst = int(found[np.argmax(error[found])])
            text = f"run {worst}: " + inaccurate_message(error[worst], at[worst], substeps)
        messages[name] = text
    checks = pd.DataFrame(
        {"rho_max": rho, "rho_time": rho_t, "integration_error": error, "integration_time": at}
    )
    return status.astype(object), checks, messages
