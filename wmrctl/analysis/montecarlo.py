"""Monte Carlo robustness study: several controllers on the same sampled cases.

The ``[montecarlo]`` section of a scenario (:class:`wmrctl.scenario.MonteCarlo`) gives the ranges;
:func:`sample_cases` draws ``runs`` cases from them with ``numpy.random.default_rng(seed)``:

* ``plant.uncertainty``: Δ uniform in ``uncertainty = [min, max]``;
* ``disturbance.amplitude``: per channel uniform in ``[amplitude_min, amplitude_max]`` (sinusoid,
  step and noise disturbances);
* ``disturbance.phase``: per channel uniform in ``[phase_min, phase_max]`` (sinusoid only);
* ``simulation.initial_pose``: the scenario's ``initial_pose`` plus an offset per coordinate
  uniform in ``±pose_offset``;
* ``actuator.time_constant``, ``actuator.rate_limit``: per channel (v, w) uniform in
  ``[actuator_time_constant_min, actuator_time_constant_max]`` and
  ``[actuator_rate_limit_min, actuator_rate_limit_max]``, when those ranges are given (they
  need a first_order ``[actuator]``); drawn after the others, in this order.

The first four are drawn for every case in this order whatever the disturbance kind, so a seed
draws the same Δ and poses for any kind (and whether or not the actuator ranges are given).
With a pose sensor (``[sensor] kind = "noise"``) case ``i`` also gets its own noise stream,
``sensor.seed = [sensor] seed + i`` (drawn from nothing: the other values are those of the
scenario without a sensor), so that the cases are independent.
:func:`run_study` runs the controllers on the cases with the batch engine
(:mod:`wmrctl.engines.batch`): by default the paper's pair
(:func:`wmrctl.registry.default_controllers`), or any registered controllers, resolved from the
registry when the study runs. Each case ``i`` is the scenario
``wmrctl.engines.batch.case_scenario(scenario, study.cases, i)``, reproducible on its own with
:func:`wmrctl.simulate`.

The result is a :class:`Study` (its ``runs`` and ``summary`` tables); this module neither draws nor
writes. :mod:`wmrctl.reporting.montecarlo` prints it, draws it and writes its files
(:func:`wmrctl.reporting.montecarlo.write_study`): ``runs.csv`` (one row per case and controller:
``run``, ``controller``, the sampled values, ``status`` and every metric of ``metrics.csv``),
``summary.csv`` (per controller and metric over the runs that did not diverge: ``runs``,
``diverged``, ``mean``, ``std`` (ddof = 1), ``p5``, ``p50``, ``p95`` and ``worst``, the largest
value: every metric is smaller-is-better), ``distributions.png`` and ``scenario.toml``. The same
scenario and seed give the same files, byte for byte.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core.metrics import COLUMNS as METRIC_COLUMNS
from ..engines.batch import run_batches
from ..registry import default_controllers, get_controller, resolve_names
from ..scenario import with_overrides

__all__ = [
    "configure",
    "STATISTICS",
    "Study",
    "percentile",
    "run_study",
    "sample_cases",
    "study_controllers",
    "summary_table",
]

#: Columns of ``summary.csv`` after ``controller, metric``.
STATISTICS = ("runs", "diverged", "mean", "std", "p5", "p50", "p95", "worst")


def configure(scenario, runs=None, seed=None):
    """``scenario`` with ``[montecarlo] runs`` and ``seed`` overridden where given (validated)."""
    overrides = {}
    if runs is not None:
        overrides["montecarlo.runs"] = runs
    if seed is not None:
        overrides["montecarlo.seed"] = seed
    if overrides:
        scenario = with_overrides(scenario, overrides, source="<command line>")
    return scenario


def sample_cases(scenario, runs=None, seed=None):
    """Draw the cases of a study from the scenario's ``[montecarlo]`` ranges.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    runs, seed : int, optional
        Override ``[montecarlo] runs`` and ``seed``.

    Returns
    -------
    dict of str -> numpy.ndarray
        Batch cases (:mod:`wmrctl.engines.batch`): ``plant.uncertainty`` (R,), and where the
        disturbance kind has them ``disturbance.amplitude`` (R, 3) and ``disturbance.phase``
        (R, 3); ``simulation.initial_pose`` (R, 3); with a pose sensor ``sensor.seed`` (R,),
        ``[sensor] seed + i`` for case i; with the actuator ranges
        ``actuator.time_constant`` and ``actuator.rate_limit`` (R, 2).
    """
    mc = configure(scenario, runs, seed).montecarlo
    rng = np.random.default_rng(mc.seed)
    n = mc.runs
    delta = rng.uniform(*mc.uncertainty, size=n)
    amplitude = rng.uniform(mc.amplitude_min, mc.amplitude_max, size=(n, 3))
    phase = rng.uniform(mc.phase_min, mc.phase_max, size=(n, 3))
    offset = rng.uniform(-1.0, 1.0, size=(n, 3)) * np.asarray(mc.pose_offset)
    cases = {"plant.uncertainty": delta}
    kind = scenario.disturbance.kind
    if kind in ("sinusoid", "step", "noise"):
        cases["disturbance.amplitude"] = amplitude
    if kind == "sinusoid":
        cases["disturbance.phase"] = phase
    cases["simulation.initial_pose"] = np.asarray(scenario.simulation.initial_pose) + offset
    if scenario.sensor.kind != "none":
        cases["sensor.seed"] = scenario.sensor.seed + np.arange(n)
    # Drawn after the others and only when asked for, so that every other draw is unchanged.
    for name in ("time_constant", "rate_limit"):
        lows = getattr(mc, f"actuator_{name}_min")
        if lows is not None:
            highs = getattr(mc, f"actuator_{name}_max")
            cases[f"actuator.{name}"] = rng.uniform(lows, highs, size=(n, 2))
    return cases


@dataclass
class Study:
    """A finished Monte Carlo study: what :func:`run_study` computes, drawn nothing and written
    nowhere (:mod:`wmrctl.reporting.montecarlo` prints, draws and writes it).

    Attributes
    ----------
    scenario : Scenario
        The scenario, with ``[montecarlo] runs`` and ``seed`` as run.
    cases : dict of str -> numpy.ndarray
        The sampled cases.
    results : dict of str -> wmrctl.engines.batch.BatchResult
        Per controller.
    runs : pandas.DataFrame
        ``runs.csv``.
    summary : pandas.DataFrame
        ``summary.csv``.
    wall_time : float
        Seconds taken by the simulations (not written to any file: files depend on the seed only).
    """

    scenario: object
    cases: dict
    results: dict
    runs: pd.DataFrame
    summary: pd.DataFrame
    wall_time: float

    @property
    def n_diverged(self) -> dict:
        """Diverged runs per controller."""
        return {c: int((r.status == "diverged").sum()) for c, r in self.results.items()}

    @property
    def status_counts(self) -> dict:
        """``{controller: {status: runs}}`` for the statuses other than ``ok``."""
        return {c: r.counts() for c, r in self.results.items()}

    @property
    def messages(self) -> dict:
        """``{controller: {status: why}}`` (each :class:`~wmrctl.engines.batch.BatchResult`'s)."""
        return {c: r.messages for c, r in self.results.items()}


def study_controllers(controllers=None) -> tuple[str, ...]:
    """The controllers of a study, checked against the registry now.

    Parameters
    ----------
    controllers : sequence of str, or str, optional
        Registered names; a string is a comma list or ``"all"``
        (:func:`wmrctl.registry.resolve_names`). Default: the paper's pair
        (:func:`wmrctl.registry.default_controllers`).

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For a name that is not registered (one line naming the registered ones), a name
        listed twice, or no controller at all.
    """
    from ..registry import UnknownControllerError

    if controllers is None:
        return default_controllers()
    if isinstance(controllers, str):
        return resolve_names(controllers)
    names = tuple(get_controller(c).name for c in controllers)
    if not names:
        raise UnknownControllerError("a study needs at least one controller")
    if len(set(names)) != len(names):
        raise UnknownControllerError(f"controller listed twice in {list(names)}")
    return names


def run_study(
    scenario,
    runs=None,
    seed=None,
    *,
    controllers=None,
    execution=None,
    checks=True,
    kernel="numpy",
):
    """Sample the cases and run every controller on them.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    runs, seed : int, optional
        Override ``[montecarlo] runs`` and ``seed``.
    controllers : sequence of str, or str, optional
        Registered controllers (see :func:`study_controllers`); default the paper's pair.
    execution : wmrctl.engines.execution.Execution, optional
    checks : bool, optional
        As for :func:`wmrctl.engines.batch.run_batches`; ``execution.progress`` counts
        run-samples, out of ``len(controllers) × runs × n_samples``, ``execution.prepare`` the
        runs validated before the first is stepped, out of ``runs``; ``checks`` gives every
        run the status ``wmrctl.simulate`` gives it (``unstable``, ``inaccurate``).
    kernel : {"numpy", "auto", "numba"}, optional
        The loop of the runs, as for :func:`wmrctl.engines.batch.run_batches` (default NumPy:
        the study's numbers do not depend on whether numba is installed).

    Returns
    -------
    Study

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For an unknown controller.
    """
    controllers = study_controllers(controllers)
    scenario = configure(scenario, runs, seed)
    cases = sample_cases(scenario)
    start = time.perf_counter()
    results = run_batches(
        scenario, controllers, cases, execution=execution, checks=checks, kernel=kernel,
    )  # fmt: skip
    wall = time.perf_counter() - start
    table = pd.concat([r.frame() for r in results.values()], ignore_index=True)
    return Study(scenario, cases, results, table, summary_table(table), wall)


def percentile(values, q) -> float:
    """The q-th percentile with linear interpolation between order statistics (NumPy's default).

    Unlike ``np.percentile``, a percentile next to an infinite value (a run that never settles)
    is inf, not NaN.
    """
    s = np.sort(np.asarray(values, dtype=float))
    pos = q / 100.0 * (s.size - 1)
    lo = int(np.floor(pos))
    hi = min(lo + 1, s.size - 1)
    t = pos - lo
    a, b = s[lo], s[hi]
    if t == 0.0 or a == b:
        return float(a)
    return float(b) if np.isinf(b) else float(a + (b - a) * t)


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per controller and metric: :data:`STATISTICS` over the runs that did not diverge."""
    rows = []
    for controller, group in runs.groupby("controller", sort=False):
        # Unstable and inaccurate runs keep their metrics (what was simulated); their status
        # says they are no result, and the command exits 3.
        ok = group[group["status"] != "diverged"]
        diverged = int((group["status"] == "diverged").sum())
        for metric in METRIC_COLUMNS:
            v = ok[metric].to_numpy(dtype=float)
            row = {"controller": controller, "metric": metric, "runs": len(v), "diverged": diverged}
            if v.size:
                # settle_* is inf for a run that never settles: its mean is inf, its std NaN.
                with np.errstate(invalid="ignore"):
                    row.update(
                        mean=float(np.mean(v)),
                        std=float(np.std(v, ddof=1)) if v.size > 1 else float("nan"),
                        p5=percentile(v, 5.0),
                        p50=percentile(v, 50.0),
                        p95=percentile(v, 95.0),
                        worst=float(np.max(v)),
                    )
            rows.append(row)
    return pd.DataFrame(rows, columns=["controller", "metric", *STATISTICS])
