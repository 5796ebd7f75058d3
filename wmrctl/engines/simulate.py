"""Run a closed loop, collect its time series, compute its metrics, detect divergence.

:func:`simulate` runs the python-control interconnection of Fig. 3 with
``control.input_output_response`` on the sample grid t_k = k·dt, k = 0..N
(``engine="interconnect"``, the default), or the same loop written out over the same block
functions (``engine="direct"``, several times faster; a test checks both agree). The result
carries a pandas time series with one row per sample and the metrics of :mod:`wmrctl.core.metrics`.

A run *diverges* when its pose or command becomes non-finite, or when its position error grows
beyond a sane bound (ten times the size of the problem: the reference's extent plus the initial
offset, at least 10 m). A diverged run has ``status = "diverged"``, NaN metrics (never numbers that
look like results) and a message saying when and why. The checks of :mod:`wmrctl.engines.checks` add
two more statuses for runs that did not diverge but must not pass for results: ``unstable`` and
``inaccurate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np
import pandas as pd

from ..controllers import params as P
from ..controllers.binding import bind
from ..controllers.step import is_actuated, loop_signals
from ..core.exceptions import DivergedError
from ..core.metrics import COLUMNS as METRIC_COLUMNS
from ..core.metrics import tracking_metrics
from ..registry import get_controller
from ..systems.diagram import closed_loop, initial_state
from .checks import preflight, quiet_fp, solve_failure, verify_run
from .direct import divergence_bound, run_loop

ENGINES = ("interconnect", "direct")

# Columns of timeseries.csv: the list first (in this order), then the extra signals.
TIMESERIES_COLUMNS = (
    "time", "x", "y", "theta", "x_ref", "y_ref", "theta_ref", "v_ref", "w_ref",
    "v", "w", "e_x", "e_y", "e_theta", "err_x", "err_y",
)  # fmt: skip
# Then the command before the limits and the disturbance; then the controller's own signals.
EXTRA_COLUMNS = ("v_cmd", "w_cmd", "d_x", "d_y", "d_theta")


@dataclass
class SimulationResult:
    """One simulated run.

    Attributes
    ----------
    scenario : Scenario
    controller : str
    timeseries : pandas.DataFrame
        One row per sample; columns :data:`TIMESERIES_COLUMNS` then the extra signals
        (``v_cmd, w_cmd`` before saturation, ``d_x, d_y, d_theta``, and for the fuzzy controller
        ``v_ff, w_ff, v_fb, w_fb``). Units: m, rad, s, m/s, rad/s.
    metrics : dict
        ``controller``, ``status`` and every column of :data:`wmrctl.core.metrics.COLUMNS`.
    status : {"ok", "unstable", "inaccurate", "diverged", "solve_failed"}
        See :mod:`wmrctl.engines.checks` for ``unstable`` (dt too large for the gains),
        ``inaccurate`` (plant integration error per sample too large) and ``solve_failed`` (a
        controller's optimisation failed: :data:`~wmrctl.engines.checks.SOLVE_FAILED`).
    message : str
        Empty when ok; why and when it diverged (or is not trustworthy) otherwise.
    checks : dict
        The numbers behind the status (:func:`wmrctl.engines.checks.verify_run`): ``rho_max``,
        ``rho_time``, ``integration_error``, ``integration_time``.
    """

    scenario: object
    controller: str
    timeseries: pd.DataFrame
    metrics: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    checks: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when the run did not diverge."""
        return self.status == "ok"


def _frame(signals: dict, time) -> pd.DataFrame:
    data = {"time": np.asarray(time, dtype=float)}
    data.update({k: np.asarray(v, dtype=float) for k, v in signals.items()})
    data["err_x"] = data["x_ref"] - data["x"]
    data["err_y"] = data["y_ref"] - data["y"]
    fixed = TIMESERIES_COLUMNS + EXTRA_COLUMNS
    cols = [c for c in fixed if c in data] + [c for c in data if c not in fixed]
    return pd.DataFrame({c: data[c] for c in cols})


def _interconnect_signals(binding):
    scenario, spec = binding.scenario, binding.spec
    loop = closed_loop(scenario, spec, binding=binding)
    x0 = initial_state(scenario, spec, loop, binding=binding)
    resp = ct.input_output_response(loop, scenario.times, X0=x0, params=binding.overrides)
    outputs = np.atleast_2d(resp.outputs)
    names = loop_signals(spec, actuated=is_actuated(scenario))
    return dict(zip(names, outputs, strict=True))


def _direct_loop(binding):
    """The direct loop of the scenario's plant: MuJoCo's runs one scenario, no run axis."""
    scenario, spec = binding.scenario, binding.spec
    if scenario.plant.model == "mujoco":
        from .mujoco import run_loop as run_mujoco_loop

        return run_mujoco_loop(scenario, spec, binding=binding)
    return run_loop(scenario, spec, binding=binding)


def _divergence_message(loop):
    return getattr(loop, "message", "") or (
        f"simulation diverged at t = {float(loop.diverged_at):.4g} s: non-finite state"
    )


@quiet_fp
def simulate(scenario, controller="fuzzy", *, engine="interconnect", params=None, checks=True):
    """Simulate ``controller`` on ``scenario`` and compute its metrics.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str
        A registered controller (:func:`wmrctl.controller_names`), e.g. ``"fuzzy"``.
    engine : {"interconnect", "direct"}
        ``"interconnect"`` runs :func:`wmrctl.closed_loop` with
        ``control.input_output_response``; ``"direct"`` runs :func:`wmrctl.engines.direct.run_loop`
        (:func:`wmrctl.engines.mujoco.run_loop` for ``[plant] model = "mujoco"``), compiled
        where numba is installed and the run is one the compiled loop covers
        (:mod:`wmrctl.compiled.loop`; ``WMRCTL_KERNEL=numpy`` keeps it on NumPy).
    params : dict, optional
        Block-parameter overrides (see :mod:`wmrctl.controllers.params`).
    checks : bool
        Run the numerical-honesty checks of :mod:`wmrctl.engines.checks` (a finite reference before
        the run; sampled-loop stability and plant integration accuracy after it, which may set
        ``status`` to ``"unstable"`` or ``"inaccurate"``). Default True.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ScenarioError
        With ``checks``, if the reference is not finite on the sample grid.
    """
    spec = get_controller(controller)
    controller = spec.name
    # The overrides are checked first: a bad key is one line whatever else is wrong.
    P.block_params(scenario, spec, params)
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r} (expected one of: {', '.join(ENGINES)})")
    if checks:
        preflight(scenario)  # before the setup, which evaluates the reference
    # One binding for the run and its replay: the reference and the setup are built once.
    binding = bind(scenario, spec, params)
    message = ""
    if engine == "interconnect":
        try:
            signals = _interconnect_signals(binding)
        except DivergedError as exc:
            # python-control cannot return a partial response: replay the same loop directly
            # to keep the samples before the divergence for inspection.
            message = str(exc)
            signals = _direct_loop(binding).signals
        except (ValueError, ArithmeticError):
            # python-control may evaluate the law at a state the direct loop never feeds it (a
            # huge but finite pose one step before the overflow is caught): an FLC then refuses
            # the NaN of inf - inf. When the same loop run directly diverges, that divergence
            # is the run's outcome (a status, not a traceback); otherwise the error is real.
            loop = _direct_loop(binding)
            if not np.isfinite(loop.diverged_at):
                raise
            message = _divergence_message(loop)
            signals = loop.signals
    else:
        loop = _direct_loop(binding)
        signals = loop.signals
        if np.isfinite(loop.diverged_at):
            message = _divergence_message(loop)
    timeseries = _frame(signals, scenario.times)
    if not message:
        err = np.hypot(timeseries["err_x"].to_numpy(), timeseries["err_y"].to_numpy())
        bound = divergence_bound(scenario, signals)
        beyond = np.flatnonzero(~(err <= bound))
        if beyond.size:
            t_div = timeseries["time"].iloc[beyond[0]]
            message = (
                f"simulation diverged at t = {t_div:.4g} s: position error "
                f"{err[beyond[0]]:.3g} m exceeds the bound {bound:.3g} m"
            )
            # As for a non-finite state (wmrctl.engines.direct.run_loop): samples from the
            # divergence on are not results, and values of 1e150 m would only wreck the figures'
            # axes.
            timeseries.iloc[beyond[0] :, 1:] = np.nan
    status = "diverged" if message else "ok"
    verdict = {}
    if checks:
        status, message, verdict = verify_run(
            scenario, controller, timeseries, params, status, message
        )
    # A failed solve stops the run (NaN command): its status names it, not "diverged".
    failed_at, failure = solve_failure(signals, scenario.times, controller)
    if failed_at is not None:
        status, message = "solve_failed", failure
    metrics = {"controller": controller, "status": status}
    if status not in ("diverged", "solve_failed"):
        m = scenario.metrics
        values = tracking_metrics(
            timeseries, timeseries["time"].to_numpy(), m.band, m.steady_fraction, m.band_theta
        )
        metrics.update({k: float(v) for k, v in values.items()})
    else:
        metrics.update({k: float("nan") for k in METRIC_COLUMNS})
    return SimulationResult(scenario, controller, timeseries, metrics, status, message, verdict)


def metrics_table(results) -> pd.DataFrame:
    """One row per result: ``controller, status`` and the metric columns.

    Parameters
    ----------
    results : iterable of SimulationResult
        Runs of :func:`simulate`.

    Returns
    -------
    pandas.DataFrame
        Columns ``controller``, ``status`` and :data:`wmrctl.core.metrics.COLUMNS`.
    """
    return pd.DataFrame(
        [r.metrics for r in results], columns=["controller", "status", *METRIC_COLUMNS]
    )
