"""Batch simulation: many runs of one controller at once, with per-run status and metrics.

A batch is a scenario and a set of *cases*: a mapping from dotted scenario keys (the keys of
:func:`wmrctl.scenario.with_overrides`) to arrays whose first axis is the run::

    cases = {"plant.uncertainty": [0.0, 0.1, -0.2],                     # (R,)
             "simulation.initial_pose": [[0, 0, 0], [0.1, 0, 0], [0, 0.2, 0.5]],  # (R, 3)
             "backstepping.kx": [1.0, 2.0, 3.0]}
    result = run_batch(scenario, "backstepping", cases)
    result.metrics                 # one row per run: status and every metric of metrics.csv

Run i of the batch *is* :func:`case_scenario` ``(scenario, cases, i)``, the scenario with the i-th
value of every varied key, simulated as :func:`wmrctl.simulate` simulates it: the batch steps all
runs together through :func:`wmrctl.engines.direct.run_loop` (the same block functions as the
python-control blocks, broadcast over a leading run axis), and a test checks several runs
against ``control.input_output_response`` of the interconnected loop to 1e-9. Every case is
validated like a scenario file (a bad value is a :class:`~wmrctl.scenario.ScenarioError` naming
the key and the run).

The keys that may vary per run are :func:`batch_keys`: the initial pose, the uncertainty Δ, the
disturbance's amplitude, frequency and phase, the pose sensor's noise RMS and seed (each run
its own noise stream: :mod:`wmrctl.core.sensor`), the actuator limits (``robot.v_max``,
``robot.w_max``), the actuator's time constants and rate limits (``actuator.time_constant``,
``actuator.rate_limit``, pairs ``[v, w]`` per run: :mod:`wmrctl.core.actuator`; the base
scenario's ``[actuator]`` must then be ``kind = "first_order"``) and every registered
controller's gains (``section.key``). Structural keys (dt, duration, the reference, a
controller's ``per_run=False`` settings such as σ of the FLCs or the eq. (9) mode) are the
same for every run of a batch: vary them with one batch each.

Divergence is per run, with the criteria of :func:`wmrctl.simulate`: a non-finite pose or
command, or a position error beyond :func:`wmrctl.engines.direct.divergence_bound`. A diverged
run is frozen from then on (it cannot poison the others), gets ``status = "diverged"`` and NaN
metrics. Its ``diverged_at`` is the first sample that meets either criterion (``simulate``
reports the non-finite one when python-control raises, which may come later). The
numerical-honesty checks of :mod:`wmrctl.engines.checks` give every run the status
:func:`wmrctl.simulate` gives its scenario (``unstable``, ``inaccurate``; ``checks=True``, the
default): the sampled-stability check once per class of runs that share what it depends on,
the integration check per run from a bound, measured only where the bound is not small enough
(:mod:`wmrctl.engines.batch_checks`).

Speed
-----
Runs are stepped in chunks of ``Execution.chunk_size`` (default 1000: NumPy's per-call overhead
is then spread over enough runs while a step's temporaries stay in cache); the chunks are the
tasks of the execution layer (:mod:`wmrctl.engines.execution`: in-process, a local process pool
or a Dask cluster, with the same results on each), and :func:`run_batches` runs several
controllers' chunks as one set of tasks. Only the signals the metrics need are logged unless
``record`` asks for more. See ``benchmarks/`` and ``reports/benchmarks.md`` for measured
numbers.

Worker processes tune glibc's allocator for the engine's many short-lived arrays
(:func:`~wmrctl.engines.memory.prefer_heap_memory`); the caller's own process is left alone
unless it asks for the same with ``Execution(tune_memory=True)`` (the command line does: it is
the whole process).

This module is NumPy only: it does not import python-control (nor does anything it imports).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pandas as pd

from ..controllers.binding import bind
from ..controllers.params import scenario_params
from ..controllers.step import is_actuated, loop_signals, recordable_signals
from ..core.disturbance import make_disturbance
from ..core.metrics import COLUMNS as METRIC_COLUMNS
from ..core.metrics import tracking_metrics
from ..core.sensor import make_sensor
from ..core.trajectory import make_reference
from ..registry import check_controller, get_controller
from ..registry import controllers as registered
from ..scenario import ScenarioError, with_overrides
from . import batch_checks
from .checks import SOLVE_FAILED
from .direct import check_compiled_form, divergence_bound, run_loop
from .execution import DEFAULT_EXECUTION, Task
from .memory import prefer_heap_memory

__all__ = [
    "COMMON_BATCH_KEYS",
    "batch_keys",
    "components",
    "BatchResult",
    "case_scenario",
    "cases_frame",
    "normalise_cases",
    "run_batch",
    "run_batches",
]

#: The scenario's own keys that may take a different value in each run of a batch; every
#: registered controller adds its gains (:func:`batch_keys`).
COMMON_BATCH_KEYS = (
    "simulation.initial_pose",
    "plant.uncertainty",
    "disturbance.amplitude",
    "disturbance.frequency",
    "disturbance.phase",
    "sensor.position_rms",
    "sensor.heading_rms",
    "sensor.seed",
    "robot.v_max",
    "robot.w_max",
    "actuator.time_constant",
    "actuator.rate_limit",
)

_COMMON_COMPONENTS = {
    "simulation.initial_pose": ("x", "y", "theta"),
    "disturbance.amplitude": ("x", "y", "theta"),
    "disturbance.frequency": ("x", "y", "theta"),
    "disturbance.phase": ("x", "y", "theta"),
    "actuator.time_constant": ("v", "w"),
    "actuator.rate_limit": ("v", "w"),
}


def batch_keys(controllers=None):
    """Dotted scenario keys that may vary per run: the common ones, then each controller's gains.

    Parameters
    ----------
    controllers : iterable of str, optional
        Default: every registered controller.
    """
    specs = registered() if controllers is None else [get_controller(c) for c in controllers]
    keys = list(COMMON_BATCH_KEYS)
    for spec in specs:
        keys += [k for k in spec.batch_keys if k not in keys]
    return tuple(keys)


def components(key):
    """Names of the elements of an array-valued batch key (``disturbance.amplitude[theta]``)."""
    if key in _COMMON_COMPONENTS:
        return _COMMON_COMPONENTS[key]
    section, _, name = key.partition(".")
    for spec in registered():
        if spec.section == section:
            for f in dataclasses.fields(spec.config):
                if f.name == name:
                    return tuple(f.metadata.get("components") or ())
    return ()


# Signals the metrics are computed from (err_x, err_y come from x, y and the reference).
_METRIC_SIGNALS = ("x", "y", "e_x", "e_y", "e_theta", "v", "w")

# Below this many run-samples a batch runs in-process: starting workers costs more than it saves.
_PARALLEL_MIN_RUN_SAMPLES = 2_000_000


@dataclass
class BatchResult:
    """The runs of one controller in a batch.

    Attributes
    ----------
    scenario : Scenario
        The base scenario.
    controller : str
    cases : dict of str -> numpy.ndarray
        The varied keys, each an array with the run on its first axis (see :func:`case_scenario`).
    metrics : pandas.DataFrame
        One row per run (index ``run``): ``status`` and every column of
        :data:`wmrctl.core.metrics.COLUMNS` (NaN for a diverged run).
    diverged_at : numpy.ndarray, shape (R,)
        Time [s] at which each run diverged, NaN where it did not.
    time : numpy.ndarray, shape (K,)
        Sample times [s].
    signals : dict of str -> numpy.ndarray, shape (K, R)
        The signals asked for with ``record`` (samples from a divergence on are NaN).
    checks : pandas.DataFrame or None
        The numbers behind the statuses, one row per run (``rho_max``, ``rho_time``,
        ``integration_error``, ``integration_time``: :mod:`wmrctl.engines.batch_checks`); None
        when the batch ran without checks.
    messages : dict of str -> str
        For each status other than ``ok`` that some run has: why, for its first run.
    """

    scenario: object
    controller: str
    cases: dict
    metrics: pd.DataFrame
    diverged_at: np.ndarray
    time: np.ndarray
    signals: dict = field(default_factory=dict)
    checks: pd.DataFrame | None = None
    messages: dict = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        """Number of runs R."""
        return len(self.metrics)

    @property
    def status(self) -> np.ndarray:
        """``"ok"``, ``"unstable"``, ``"inaccurate"``, ``"diverged"`` or ``"solve_failed"`` per
        run."""
        return self.metrics["status"].to_numpy()

    def counts(self) -> dict:
        """``{status: number of runs}`` for every status but ``ok`` that some run has."""
        values, n = np.unique(self.status.astype(str), return_counts=True)
        return {str(v): int(k) for v, k in zip(values, n, strict=True) if v != "ok"}

    def frame(self) -> pd.DataFrame:
        """One row per run: ``run, controller``, the case values, ``status`` and the metrics."""
        head = pd.DataFrame({"run": np.arange(self.n_runs), "controller": self.controller})
        body = self.metrics.reset_index(drop=True)
        return pd.concat([head, cases_frame(self.cases, self.n_runs), body], axis=1)


def normalise_cases(cases=None, n_runs=None):
    """Check a cases mapping and return it as float arrays, with the number of runs.

    Parameters
    ----------
    cases : mapping of str -> array_like, optional
        Dotted keys of :func:`batch_keys` to arrays with the run on the first axis.
    n_runs : int, optional
        Number of runs; required when ``cases`` is empty (R identical runs), else checked.

    Returns
    -------
    cases : dict of str -> numpy.ndarray
    n_runs : int

    Raises
    ------
    ScenarioError
        For a key that cannot vary per run, or arrays of different lengths.
    """
    out = {}
    for key, values in dict(cases or {}).items():
        allowed = batch_keys()
        if key not in allowed:
            raise ScenarioError(
                f"cannot vary per run in a batch (keys that can: {', '.join(allowed)})",
                source="<cases>",
                key=str(key),
            )
        try:
            arr = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError("expected an array of numbers", source="<cases>", key=key) from None
        if arr.ndim == 0:
            raise ScenarioError("expected one value per run (an array)", source="<cases>", key=key)
        out[key] = arr
    lengths = {len(a) for a in out.values()}
    if n_runs is not None:
        lengths.add(int(n_runs))
    if len(lengths) > 1:
        sizes = ", ".join(f"{k}: {len(a)}" for k, a in out.items())
        extra = f", n_runs: {n_runs}" if n_runs is not None else ""
        raise ScenarioError(
            f"every key needs one value per run, got {sizes}{extra}", source="<cases>"
        )
    n = lengths.pop() if lengths else 1
    if n < 1:
        raise ScenarioError("a batch needs at least one run", source="<cases>")
    return out, n


#: Batch keys whose values are integers: cases travel as float arrays, exact up to 2^53.
_INTEGER_KEYS = frozenset({"sensor.seed"})


def _value(arr, integer=False):
    """A case value as with_overrides takes it: a float or a list of floats.

    For an integer key a whole number becomes an int (any other value stays a float, so that
    the scenario's validation names the key: "expected an integer, got float 2.5").
    """
    if np.ndim(arr) == 0:
        value = float(arr)
        return int(value) if integer and value.is_integer() else value
    return [float(v) for v in np.ravel(arr)]


def case_scenario(scenario, cases, i):
    """The scenario of run ``i`` of a batch: ``scenario`` with the i-th value of each case key.

    This is the definition of a batch run: simulating it with :func:`wmrctl.simulate` gives the
    batch's run ``i``.

    Raises
    ------
    ScenarioError
        If a value is invalid (the message names the key and the run).
    """
    cases, _ = normalise_cases(cases)
    return _run_scenario(scenario, cases, i)


def _run_scenario(scenario, cases, i):
    """:func:`case_scenario` of cases already normalised (a batch checks them once, not per run)."""
    overrides = {key: _value(arr[i], key in _INTEGER_KEYS) for key, arr in cases.items()}
    return with_overrides(scenario, overrides, source=f"<cases> run {i}")


def cases_frame(cases, n_runs=None) -> pd.DataFrame:
    """The case values as a table: one row per run, one column per scalar.

    Array-valued keys give one column per element, named by :func:`components`
    (``disturbance.amplitude[theta]``) or by index.
    """
    cases, n = normalise_cases(cases, n_runs)
    columns = {}
    for key, arr in cases.items():
        if arr.ndim == 1:
            columns[key] = arr
            continue
        flat = arr.reshape(n, -1)
        names = components(key)
        for j in range(flat.shape[1]):
            label = names[j] if flat.shape[1] == len(names) else str(j)
            columns[f"{key}[{label}]"] = flat[:, j]
    return pd.DataFrame(columns, index=pd.RangeIndex(n))


@dataclass(frozen=True)
class _Inputs:
    """Per-run inputs of the engine, for runs ``start .. start + n``."""

    start: int
    params: dict
    initial_pose: np.ndarray
    disturbance: dict
    bound: np.ndarray
    sensor: dict

    @property
    def n(self) -> int:
        return len(self.initial_pose)

    def slice(self, lo, hi) -> _Inputs:
        def cut(v):
            return v[lo:hi] if isinstance(v, np.ndarray) and v.ndim and len(v) == self.n else v

        return _Inputs(
            self.start + lo,
            {k: cut(v) for k, v in self.params.items()},
            self.initial_pose[lo:hi],
            {k: cut(v) for k, v in self.disturbance.items()},
            self.bound[lo:hi],
            {k: cut(v) for k, v in self.sensor.items()},
        )


def _stack(values):
    """One value if all runs share it, else an array with the run first."""
    first = values[0]
    if all(v == first for v in values[1:]):
        return first
    return np.asarray(values, dtype=float)


#: Runs validated between two calls of the ``Execution.prepare`` callback.
PREPARE_STEP = 1000


def _case_scenarios(scenario, cases, n_runs, prepare=None):
    """Every run's scenario, validated.

    Runs with the same value of every key share one scenario, validated once (a repeated
    case, a study whose ranges are zero): the scenario is a function of its override values,
    and an error names the first run with them, as before (runs are validated in order).
    ``prepare(runs)`` is called with the runs validated since its last call, every
    :data:`PREPARE_STEP` runs and at the end.
    """
    cases, _ = normalise_cases(cases, n_runs)  # once for the batch (it was once per run)
    if not cases:
        if prepare is not None:
            prepare(n_runs)
        return [scenario] * n_runs
    # Each run's values as one row of bytes; np.unique finds the first run with each row (equal
    # bytes: exact equality), with transient memory only (a dict of every row would be kept).
    rows = np.concatenate([np.reshape(a, (n_runs, -1)) for a in cases.values()], axis=1)
    rows = np.ascontiguousarray(rows)
    flat = rows.view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1]))).ravel()
    _, first, inverse = np.unique(flat, return_index=True, return_inverse=True)
    first_of = first[np.ravel(inverse)]
    del rows, flat, first, inverse
    runs = [None] * n_runs
    for i in range(n_runs):
        j = int(first_of[i])
        runs[i] = _run_scenario(scenario, cases, i) if j == i else runs[j]
        if prepare is not None and (i + 1) % PREPARE_STEP == 0:
            prepare(PREPARE_STEP)
    if prepare is not None and n_runs % PREPARE_STEP:
        prepare(n_runs % PREPARE_STEP)
    return runs


def _divergence_bounds(scenario, runs):
    """:func:`~wmrctl.engines.direct.divergence_bound` of every run, once for all controllers.

    The same numbers, cheaper: ``hypot`` (the cost) is evaluated only at the samples whose
    squared distance is within 1e-9 (relative) of the largest, the only ones where the largest
    ``hypot`` can be (both are accurate to a few ulp, far below 1e-9). A reference with a
    non-finite sample takes the definition's own path.
    """
    ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
    ref_xy = {"x_ref": ref.x, "y_ref": ref.y}
    if not (np.isfinite(ref.x).all() and np.isfinite(ref.y).all()):
        return np.array([divergence_bound(s, ref_xy) for s in runs])
    out = np.empty(len(runs))
    for i, s in enumerate(runs):
        x0, y0 = s.simulation.initial_pose[:2]
        dx, dy = ref.x - x0, ref.y - y0
        d2 = dx * dx + dy * dy
        near = d2 >= d2.max() * (1.0 - 1e-9)
        extent = float(np.max(np.hypot(dx[near], dy[near])))
        out[i] = max(10.0, 10.0 * (1.0 + extent))
    return out


def _engine_inputs(scenario, runs, controller, bound=None) -> _Inputs:
    """Gather the engine's per-run inputs of ``controller`` from the runs' scenarios
    (``bound``: :func:`_divergence_bounds` of the runs, shared by the controllers)."""
    per_run = [scenario_params(s, controller) for s in runs]
    base = scenario_params(scenario, controller)
    params = {}
    for key in per_run[0]:
        value = _stack([p[key] for p in per_run])
        # A value every run shares is still an override when it is not the base scenario's
        # (run_loop starts from the base's parameters): e.g. a one-run batch of other gains.
        if isinstance(value, np.ndarray) or value != base[key]:
            params[key] = value
    dist = {"kind": scenario.disturbance.kind}
    for f in dataclasses.fields(scenario.disturbance):
        if f.name != "kind":
            dist[f.name] = _stack([getattr(s.disturbance, f.name) for s in runs])
    # The pose noise of each run: its RMS and seed (one value when every run shares it).
    sensor = {"kind": scenario.sensor.kind}
    for f in dataclasses.fields(scenario.sensor):
        if f.name != "kind":
            sensor[f.name] = _stack([getattr(s.sensor, f.name) for s in runs])
    poses = np.array([s.simulation.initial_pose for s in runs], dtype=float)
    if bound is None:
        bound = _divergence_bounds(scenario, runs)
    return _Inputs(0, params, poses, dist, bound, sensor)


def _run_chunk(
    scenario, controller, inputs: _Inputs, record, progress=None, checks=False, kernel="numpy"
):
    """Run one chunk of a batch; return its metrics, divergence times and recorded signals
    (and with ``checks`` each run's integration error, :mod:`wmrctl.engines.batch_checks`)."""
    source = make_disturbance(SimpleNamespace(**inputs.disturbance))
    noise = make_sensor(SimpleNamespace(**inputs.sensor), scenario.simulation.dt)
    done = [0]

    def report(k):
        if progress is not None and k > done[0]:
            progress((k - done[0]) * inputs.n)
            done[0] = k

    # One binding for the chunk's runs: its reference serves the loop and the metrics.
    binding = bind(scenario, controller, inputs.params)
    loop = run_loop(
        scenario,
        controller,
        binding=binding,
        initial_pose=inputs.initial_pose,
        disturbance=source,
        progress=report,
        record=tuple(_METRIC_SIGNALS)
        + tuple(record)
        + (batch_checks.check_signals(is_actuated(scenario)) if checks else ())
        + _failure_signal(controller),
        bound=inputs.bound,
        sensor=noise,
        kernel=kernel,
    )
    sig, t = loop.signals, loop.time
    ref = binding.reference(t)
    data = {name: sig[name] for name in ("e_x", "e_y", "e_theta", "v", "w")}
    data["err_x"] = ref.x[:, None] - sig["x"]
    data["err_y"] = ref.y[:, None] - sig["y"]
    m = scenario.metrics
    # A run's huge but finite commands before it diverged overflow the effort's squares: its
    # metrics are NaN below anyway (a diverged run), so the warning would only be noise.
    with np.errstate(invalid="ignore", over="ignore"):
        values = tracking_metrics(data, t, m.band, m.steady_fraction, m.band_theta)
    diverged = np.isfinite(loop.diverged_at)
    metrics = {k: np.where(diverged, np.nan, np.asarray(v, dtype=float)) for k, v in values.items()}
    failed = np.zeros(np.shape(loop.diverged_at), dtype=bool)
    if _failure_signal(controller):
        failed = np.any(np.nan_to_num(sig[SOLVE_FAILED]) != 0, axis=0)
        metrics = {k: np.where(failed, np.nan, v) for k, v in metrics.items()}
    out = {
        "start": inputs.start,
        "metrics": metrics,
        "failed": failed,
        "diverged_at": loop.diverged_at,
        "signals": {name: sig[name] for name in record},
    }
    if checks:
        out["integration"] = batch_checks.chunk_integration(
            scenario, controller, inputs, sig, t, loop.diverged_at
        )
    return out


def _failure_signal(controller):
    """``("solve_failed",)`` for a controller that logs it (:data:`checks.SOLVE_FAILED`)."""
    return (SOLVE_FAILED,) if SOLVE_FAILED in get_controller(controller).signals else ()


def _check_record(controller, record, actuated=False):
    if record is None:
        return ()
    spec = get_controller(controller)
    names = loop_signals(spec, actuated=actuated)
    record = tuple(names) if record == "all" else tuple(record)
    # Diagnostics (Controller(diagnostics=)) are kept when named, not with "all".
    names = recordable_signals(spec, actuated=actuated)
    unknown = sorted(set(record) - set(names))
    if unknown:
        raise ValueError(f"unknown signal(s) {unknown} for {controller!r}; known: {names}")
    return record


def run_batches(
    scenario,
    controllers,
    cases=None,
    *,
    n_runs=None,
    record=None,
    execution=None,
    checks=True,
    kernel="numpy",
):
    """Run the same cases with several controllers; chunks of all of them share one executor.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controllers : sequence of str
        Registered controllers (:func:`wmrctl.registry.controller_names`), each once.
    cases : mapping of str -> array_like, optional
        Per-run values of :func:`batch_keys` (see the module docstring).
    n_runs : int, optional
        Number of runs when ``cases`` is empty.
    record : iterable of str or "all", optional
        Signals to keep in ``BatchResult.signals`` (memory: 8 bytes × samples × runs each);
        ``"all"`` is :func:`~wmrctl.controllers.step.loop_signals`, a controller's
        ``diagnostics`` (e.g. ``own_excess_v``) are kept when named.
    execution : wmrctl.engines.execution.Execution, optional
        Where and how the chunks run (workers, chunk size, the progress callback, which counts
        run-samples out of ``len(controllers) × n_runs × n_samples``, the ``prepare`` callback
        of the validation of the cases, the allocator setting, the executor); default
        ``Execution()``. The results are the same whatever it says:
        chunks are gathered in submission order.
    checks : bool
        Give every run the status :func:`wmrctl.simulate` gives it (``unstable``,
        ``inaccurate``: :mod:`wmrctl.engines.batch_checks`); default True. False leaves
        ``ok`` and ``diverged`` only (a tuning's candidates, checked once tuned).
    kernel : {"numpy", "auto", "numba"}
        The loop of each chunk (:func:`wmrctl.engines.direct.run_loop`). Default ``"numpy"``:
        a batch's numbers are then the same bit for bit whether numba is installed or not
        (tunings and the bench rank candidates and controllers on them, and a copy of a
        controller must tie with it exactly); ``"auto"`` or ``"numba"`` take the compiled loop
        (:mod:`wmrctl.compiled.loop`), the same numbers to 1e-9.

    Returns
    -------
    dict of str -> BatchResult
        Keyed by controller, in the order given.

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For a name that is not registered.
    ValueError
        For a controller listed twice.
    wmrctl.engines.execution.ChunkError
        For a chunk that failed (one line naming the controller and its run numbers).
    wmrctl.compiled.loop.KernelError
        For an unknown ``kernel``, or ``"numba"`` for a controller or scenario the compiled loop
        does not cover (before any run).
    """
    controllers = [check_controller(c) for c in controllers]
    if len(set(controllers)) != len(controllers):
        raise ValueError(f"controller listed twice in {controllers}")
    from ..compiled.loop import (
        KernelError,
        check_env,
        check_kernel,
        is_plugin_form,
        why_not_scenario,
    )

    # "auto" means what $WMRCTL_KERNEL says (the chunks are cut for the loop that will run).
    kernel = check_env() if check_kernel(kernel) == "auto" else kernel
    if scenario.plant.model != "kinematic":
        raise ScenarioError(
            f"the batch engine simulates the kinematic plant of eq. (1) only, got "
            f"{scenario.plant.model!r} (simulate other plants one run at a time)",
            section="plant",
            key="model",
        )
    records = {c: _check_record(c, record, is_actuated(scenario)) for c in controllers}
    compiled = set()
    if kernel != "numpy":
        for c in controllers:
            names = tuple(_METRIC_SIGNALS) + records[c] + _failure_signal(c)
            if checks:
                names += batch_checks.check_signals(is_actuated(scenario))
            reason = why_not_scenario(get_controller(c), scenario, names)
            if reason is None:
                compiled.add(c)
                # A plug-in's form is checked against its law here, before any chunk runs.
                if is_plugin_form(get_controller(c)):
                    check_compiled_form(scenario, c)
            elif kernel == "numba":
                # Refused before any run starts, in one line, rather than by every chunk.
                raise KernelError(f"kernel 'numba' does not apply to {c!r}: {reason}")
    cases, n = normalise_cases(cases, n_runs)
    execution = DEFAULT_EXECUTION if execution is None else execution
    chunk_size = max(1, int(execution.chunk_size))
    runs = _case_scenarios(scenario, cases, n, execution.prepare)
    bound = _divergence_bounds(scenario, runs)
    inputs = {c: _engine_inputs(scenario, runs, c, bound) for c in controllers}
    # The compiled loop steps one run at a time (no gain from many runs in one NumPy step):
    # its chunks are cut so that every core gets one. The numbers do not depend on the chunks.
    cores = max(1, os.cpu_count() or 1)
    size = {
        c: min(chunk_size, -(-n // cores)) if c in compiled else chunk_size for c in controllers
    }
    jobs = [
        (c, inputs[c].slice(lo, min(lo + size[c], n)))
        for c in controllers
        for lo in range(0, n, size[c])
    ]
    executor = execution.resolve()
    if execution.tune_memory:
        prefer_heap_memory()
    k = scenario.n_samples
    tasks = [
        Task(
            _run_chunk,
            (scenario, c, chunk, records[c], None, checks, kernel),
            runs=chunk.n,
            label=f"{c} runs {chunk.start}-{chunk.start + chunk.n - 1}",
            cost=chunk.n * k * _cost_factor(c),
        )
        for c, chunk in jobs
    ]
    # One stability check per class of runs (batch_checks), as tasks beside the chunks.
    classes = (
        {c: batch_checks.stability_classes(cases, n, c) for c in controllers} if checks else {}
    )
    checked = [(c, int(i)) for c in classes for i in classes[c][0]]
    tasks += [
        Task(
            batch_checks.stability_task,
            (runs[i], c),
            runs=0,
            label=f"{c} stability check (run {i} and the runs with its gains and limits)",
            cost=batch_checks.STABILITY_COST,
        )
        for c, i in checked
    ]
    progress = execution.progress
    report = None if progress is None else (lambda runs: progress(runs * k))
    parts = executor.run(tasks, progress=report, min_cost=_PARALLEL_MIN_RUN_SAMPLES)
    verdicts = parts[len(jobs) :]
    parts = parts[: len(jobs)]
    results = {}
    for c in controllers:
        mine = [part for (job_c, _), part in zip(jobs, parts, strict=True) if job_c == c]
        metrics = {k: np.concatenate([p["metrics"][k] for p in mine]) for k in METRIC_COLUMNS}
        diverged_at = np.concatenate([p["diverged_at"] for p in mine])
        table = pd.DataFrame(metrics, index=pd.RangeIndex(n, name="run"))
        status = np.where(np.isfinite(diverged_at), "diverged", "ok")
        verdict, messages = None, {}
        if checks:
            error = np.concatenate([p["integration"][0] for p in mine])
            at = np.concatenate([p["integration"][1] for p in mine])
            own = [v for (job_c, _), v in zip(checked, verdicts, strict=True) if job_c == c]
            status, verdict, messages = batch_checks.statuses(
                diverged_at, classes[c][1], own, error, at, scenario.simulation.substeps
            )
            verdict.index = table.index
        failed = np.concatenate([p["failed"] for p in mine])
        if failed.any():
            status = np.where(failed, "solve_failed", status)
            i = int(np.flatnonzero(failed)[0])
            messages = {k: v for k, v in messages.items() if k in set(status.tolist())}
            messages["solve_failed"] = (
                f"run {i}: a QP solve of {c!r} failed (its command NaN from then on); raise "
                "[mpc] iter_limit or check the weights"
            )
        table.insert(0, "status", status)
        signals = {
            name: np.concatenate([p["signals"][name] for p in mine], axis=1) for name in records[c]
        }
        results[c] = BatchResult(
            scenario, c, cases, table, diverged_at, scenario.times, signals, verdict, messages
        )
    return results


def _cost_factor(controller):
    # A controller's state and logged signals are a fair proxy of its cost per step (the local
    # backend's threshold is about run-samples, so the factor stays close to 1).
    spec = get_controller(controller)
    return 1.0 + 0.01 * (len(spec.states) + len(spec.signals))


def run_batch(scenario, controller, cases=None, **options) -> BatchResult:
    """Run the cases of a batch with one controller (see :func:`run_batches` for the options).

    Examples
    --------
    >>> from wmrctl import load_scenario, with_overrides
    >>> sc = with_overrides(load_scenario(), {"simulation.duration": 2.0})
    >>> res = run_batch(sc, "backstepping", {"backstepping.kx": [0.5, 1.0, 2.0]})
    >>> res.metrics["status"].tolist()
    ['ok', 'ok', 'ok']
    """
    name = check_controller(controller)
    return run_batches(scenario, [name], cases, **options)[name]
