"""The bench procedure: tune every controller on the training family, score it on the others.

For every controller (:func:`run_bench`):

1. **Tuning** (:func:`wmrctl.analysis.tuning.tune`) on the suite's training family: the same
   objective, budget (candidate evaluations), population, optimiser seed and training set for
   everyone, whatever the number of tuned parameters (recorded beside the result). With
   ``tune=False``, or for a controller that declares no tunables, the scenario's gains as given
   (the controllers' documented defaults unless the suite sets them).
2. **Scoring** on every held-out family with those gains
   (:func:`wmrctl.analysis.tuning.tuned_scenario` applied to the family's scenario): the
   family's Monte Carlo cases
   (:func:`wmrctl.analysis.montecarlo.sample_cases`, the same cases for every controller), each
   run's tuning objective and its parts (:func:`wmrctl.analysis.objective.run_costs`, the cost
   arithmetic of the tuning itself). A diverged run costs its divergence penalty and stays in
   every mean.

:func:`run_bench` returns a :class:`BenchResult` (its scores a
:class:`wmrctl.bench.scoring.Scores`) and neither draws nor writes: the files of a result are
:func:`wmrctl.reporting.bench.write_bench`'s.

Every piece of work is a task of the execution layer (:mod:`wmrctl.engines.execution`, the
``--scheduler`` / ``--workers`` of the command): one task per controller's tuning, then one per
(controller, family) batch, and on the MuJoCo plant (which has no run axis) one per case.
Inside a task everything runs in the task's own process, so the numbers do not depend on where
a task ran: the same inputs give the same files on every backend.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from ..analysis.montecarlo import sample_cases
from ..analysis.objective import (
    Objective,
    check_objective,
    objective_settings,
    record_signals,
    run_costs,
)
from ..analysis.tuning import (
    DEFAULT_POPULATION,
    evaluate_cases,
    parameter_values,
    parameters,
    tune,
    tuned_scenario,
)
from ..engines.batch import case_scenario, cases_frame
from ..engines.execution import DEFAULT_EXECUTION, LocalExecutor, Task, use_executor
from ..registry import check_controller, get_controller
from ..scenario import Scenario
from .scoring import Scores, score
from .suite import Suite

__all__ = [
    "DEFAULT_BOOTSTRAP",
    "DEFAULT_BUDGET",
    "BenchResult",
    "BenchSettings",
    "Tuned",
    "controller_versions",
    "estimate",
    "family_cases",
    "mujoco_available",
    "run_bench",
    "total_run_samples",
]

#: Candidate evaluations per controller (``--budget``).
DEFAULT_BUDGET = 400
#: Bootstrap resamples (``--bootstrap``).
DEFAULT_BOOTSTRAP = 1000
#: Below this many run-samples the local backend runs the bench in-process (as the batch engine).
_PARALLEL_MIN_RUN_SAMPLES = 2_000_000
#: Signals a run keeps for its cost under v1 (the memory estimate; v2 keeps a few more).
_RECORD = ("x", "y", "v_cmd", "w_cmd", "v", "w")


def mujoco_available() -> bool:
    """True when the optional ``mujoco`` package imports."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class Tuned:
    """A controller's gains for the held-out families.

    Attributes
    ----------
    controller : str
    parameters : tuple of wmrctl.analysis.tuning.Parameter
        Its tunables (empty for a controller that declares none).
    values : numpy.ndarray
        The tuned values (or, untuned, the training scenario's), in the parameters' units.
    tuned : bool
        False with ``--no-tune`` or without tunables: the families' gains are used as given.
    scenario : wmrctl.scenario.Scenario
        The training scenario with these gains.
    start_objective, best_objective : float
        Training objective of the scenario's gains and of the tuned ones (NaN untuned).
    header : str
        TOML comment lines saying how the scenario was obtained.
    """

    controller: str
    parameters: tuple
    values: np.ndarray
    tuned: bool
    scenario: Scenario
    start_objective: float = math.nan
    best_objective: float = math.nan
    header: str = ""


def _tune_task(scenario, controller, budget, seed, population, objective):
    """One controller's tuning, in this process (a task of the execution layer)."""
    from ..analysis.tuning import header

    mc = scenario.montecarlo
    with use_executor(LocalExecutor(1)):
        result = tune(
            scenario, controller, budget, seed, population=population, training_runs=mc.runs,
            training_seed=mc.seed, objective=objective,
        )  # fmt: skip
    # The header states the objective the tuning used (tune records v1's two weights only).
    result.settings.update(objective_settings(objective))
    return Tuned(
        controller, result.parameters, result.best, True, result.scenario,
        result.start_objective, result.best_objective, header(result),
    )  # fmt: skip


def _untuned(scenario, controller, why) -> Tuned:
    params = parameters(controller)
    values = parameter_values(scenario, controller) if params else np.zeros(0)
    return Tuned(controller, params, values, False, scenario, header=f"# {why}\n")


def _score_batch(scenario, controller, cases, objective):
    """Every case of one family for one controller, in this process: the cost table."""
    with use_executor(LocalExecutor(1)):
        batch, costs = evaluate_cases(scenario, controller, cases, objective)
    costs.insert(1, "diverged_at", batch.diverged_at)
    return costs, batch.messages


def _score_mujoco_case(scenario, controller, cases, i, objective):
    """Case ``i`` of a family on the MuJoCo plant (one run: MuJoCo has no run axis).

    Divergence has the batch engine's criteria: a non-finite pose or command (the loop stops),
    or a position error beyond :func:`wmrctl.engines.direct.divergence_bound`; the samples
    from then on are blanked, as the batch engine freezes a diverged run.
    """
    from ..controllers.binding import bind
    from ..engines.direct import divergence_bound
    from ..engines.mujoco import run_loop

    sc = case_scenario(scenario, cases, i)
    binding = bind(sc, controller)  # one reference for the run and its bound
    names = record_signals(objective, controller)
    # Objective v2 charges a law's own saturation: its diagnostics, logged when asked.
    wanted = bool(set(names) & set(binding.spec.diagnostics))
    loop = run_loop(sc, controller, binding=binding, diagnostics=wanted)
    t = loop.time
    ref = binding.reference(t)
    bound = divergence_bound(sc, {"x_ref": ref.x, "y_ref": ref.y})
    sig = {n: np.asarray(loop.signals[n], dtype=float).copy() for n in names}
    with np.errstate(invalid="ignore"):
        err = np.hypot(ref.x - sig["x"], ref.y - sig["y"])
    beyond = np.flatnonzero(err > bound)
    diverged_at = float(loop.diverged_at)
    if beyond.size and not (diverged_at <= t[beyond[0]]):
        diverged_at = float(t[beyond[0]])
    if math.isfinite(diverged_at):
        for v in sig.values():
            v[t >= diverged_at] = np.nan
    costs = run_costs(
        sc, t, {n: v[:, None] for n, v in sig.items()}, np.array([diverged_at]), objective,
        bounds=np.array([bound]),
    )  # fmt: skip
    costs.insert(0, "status", "diverged" if math.isfinite(diverged_at) else "ok")
    costs.insert(1, "diverged_at", diverged_at)
    return costs


@dataclass(frozen=True)
class BenchSettings:
    """The options a bench ran with (the same for every controller).

    Attributes
    ----------
    budget : int
        Candidate evaluations per controller.
    population : int
        Candidates per generation.
    seed : int
        Seed of the optimiser and of the bootstrap.
    tune : bool
        False with ``--no-tune``: the families' gains as given.
    bootstrap : int
        Bootstrap resamples.
    effort_weight, limit_weight : float
        The objective's weights (:class:`wmrctl.analysis.objective.Objective`).
    objective : dict
        Empty for v1; for :class:`wmrctl.analysis.objective.ObjectiveV2`, ``objective = "v2"``
        and its other fields (:func:`wmrctl.analysis.objective.objective_settings`).
    """

    budget: int
    population: int
    seed: int
    tune: bool
    bootstrap: int
    effort_weight: float
    limit_weight: float
    objective: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The settings by name, in the order of the fields (the manifest's ``[bench]`` keys).

        A v1 objective writes only its two weights (as before v2); v2 adds its other keys.
        """
        out = asdict(self)
        extra = out.pop("objective")
        out.update({k: v for k, v in extra.items() if k not in out})
        return out


@dataclass
class BenchResult:
    """A finished bench.

    Attributes
    ----------
    suite : wmrctl.bench.suite.Suite
    controllers : tuple of str
    tuned : dict of str -> Tuned
    runs : pandas.DataFrame
        One row per scored run: family, controller, run, the case values, status, diverged_at
        and the cost columns.
    families : tuple of str
        The held-out families scored.
    skipped : dict of str -> str
        Families not run, and why.
    settings : BenchSettings
    scores : wmrctl.bench.scoring.Scores
        The scores of ``runs`` with their bootstrap intervals.
    wall_time : float
        Seconds (printed, never written to a file).
    messages : dict
        ``{controller: {status: why}}`` for the statuses other than ``ok`` of its scored runs
        (the first family's reason; :mod:`wmrctl.engines.batch_checks`).
    """

    suite: Suite
    controllers: tuple
    tuned: dict
    runs: pd.DataFrame
    families: tuple
    skipped: dict
    settings: BenchSettings
    scores: Scores
    wall_time: float = 0.0
    messages: dict = field(default_factory=dict)

    def status_counts(self) -> dict:
        """``{controller: {status: runs}}`` for the statuses other than ``ok``."""
        out = {}
        for c in self.controllers:
            mine = self.runs.loc[self.runs["controller"] == c, "status"].astype(str)
            values, n = np.unique(mine, return_counts=True)
            out[c] = {str(v): int(k) for v, k in zip(values, n, strict=True) if v != "ok"}
        return out


def family_cases(family) -> dict:
    """The Monte Carlo cases of a family (the same for every controller).

    :func:`wmrctl.analysis.montecarlo.sample_cases` of its scenario; with a noisy pose sensor,
    case i also reads its own noise stream, ``[sensor] seed + i`` (one seed for every case
    would give every case the same noise sequence).
    """
    cases = sample_cases(family.scenario)
    sensor = getattr(family.scenario, "sensor", None)
    if sensor is not None and sensor.kind != "none":
        cases["sensor.seed"] = sensor.seed + np.arange(family.runs, dtype=float)
    return cases


def _case_columns(cases, n):
    frame = cases_frame(cases, n)
    return {c: frame[c].to_numpy() for c in frame.columns}


def run_bench(
    suite,
    controllers,
    budget=DEFAULT_BUDGET,
    seed=0,
    *,
    tune_gains=True,
    population=DEFAULT_POPULATION,
    bootstrap=DEFAULT_BOOTSTRAP,
    objective=None,
    execution=None,
):
    """Tune and score ``controllers`` on ``suite`` (see the module docstring).

    Parameters
    ----------
    suite : wmrctl.bench.suite.Suite
    controllers : sequence of str
        Registered controllers.
    budget : int
        Candidate evaluations per controller (>= ``population``).
    seed : int
        Seed of the optimiser (the same for every controller) and of the bootstrap.
    tune_gains : bool
        False: score the families' gains as given.
    population : int
        Candidates per generation.
    bootstrap : int
        Bootstrap resamples (:mod:`wmrctl.bench.bootstrap`).
    objective : wmrctl.analysis.objective.Objective or ObjectiveV2, optional
        Default ``Objective()`` (the tuning's weights), both for the tuning and the scoring.
    execution : wmrctl.engines.execution.Execution, optional
        Where the tasks run (default the current executor) and ``progress(run_samples)`` when
        a task finishes (the total is :func:`~wmrctl.bench.procedure.total_run_samples`);
        default ``Execution()``.

    Returns
    -------
    BenchResult
        With ``scores`` (:class:`wmrctl.bench.scoring.Scores`); no file is written.
    """
    from ..engines import budget as B

    # The bootstrap's arrays are refused before any tuning, not after it (--bootstrap 1e10).
    largest = max([f.runs for f in suite.families], default=0)
    B.check(B.Estimate(
        f"bootstrap: {bootstrap} resamples of {largest} cases", 0,
        B.bootstrap_bytes(bootstrap, largest, len(controllers), len(suite.families)),
    ))  # fmt: skip
    start = time.perf_counter()
    objective = Objective() if objective is None else check_objective(objective)
    controllers = tuple(check_controller(c) for c in controllers)
    execution = DEFAULT_EXECUTION if execution is None else execution
    executor, progress = execution.resolve(), execution.progress
    train = suite.training.scenario
    skipped = {}
    families = []
    for f in suite.families:
        if f.needs_mujoco and not mujoco_available():
            skipped[f.name] = "needs the optional mujoco extra (pip install 'wmrctl[mujoco]')"
        else:
            families.append(f)

    # 1. Tuning: one task per controller that has tunables.
    tuned = {}
    tasks = []
    for c in controllers:
        if not tune_gains:
            tuned[c] = _untuned(train, c, "not tuned (--no-tune): the scenario's gains as given")
        elif not parameters(c):
            tuned[c] = _untuned(train, c, "not tuned: the controller declares no tunables")
        else:
            cost = budget * train.montecarlo.runs * train.n_samples
            tasks.append(
                Task(
                    _tune_task,
                    (train, c, budget, seed, population, objective),
                    runs=cost,
                    label=f"tuning {c}",
                    cost=cost,
                )  # fmt: skip
            )
    results = executor.run(tasks, progress=progress, min_cost=_PARALLEL_MIN_RUN_SAMPLES)
    for task, result in zip(tasks, results, strict=True):
        tuned[task.args[1]] = result

    # 2. Scoring: the same cases of each family for every controller.
    plan = []  # (family, controller, cases, [task indices])
    tasks = []
    for f in families:
        cases = family_cases(f)
        for c in controllers:
            t = tuned[c]
            sc = f.scenario
            if t.tuned:
                sc = tuned_scenario(sc, c, t.values)
            cost = f.runs * sc.n_samples
            if f.needs_mujoco:
                idx = []
                for i in range(f.runs):
                    idx.append(len(tasks))
                    tasks.append(
                        Task(
                            _score_mujoco_case,
                            (sc, c, cases, i, objective),
                            runs=sc.n_samples,
                            label=f"{f.name} {c} run {i}",
                            cost=50.0 * sc.n_samples,
                        )  # fmt: skip
                    )
            else:
                idx = [len(tasks)]
                tasks.append(
                    Task(
                        _score_batch,
                        (sc, c, cases, objective),
                        runs=cost,
                        label=f"{f.name} {c} runs 0-{f.runs - 1}",
                        cost=cost,
                    )  # fmt: skip
                )
            plan.append((f, c, cases, idx))
    results = executor.run(tasks, progress=progress, min_cost=_PARALLEL_MIN_RUN_SAMPLES)
    frames = []
    messages = {c: {} for c in controllers}
    for f, c, cases, idx in plan:
        parts = [results[j] for j in idx]
        for part in parts:
            if isinstance(part, tuple):  # a batch: (costs, messages)
                for status, why in part[1].items():
                    messages[c].setdefault(status, f"family {f.name}: {why}")
        costs = pd.concat([p[0] if isinstance(p, tuple) else p for p in parts], ignore_index=True)
        head = pd.DataFrame(
            {
                "family": f.name,
                "controller": c,
                "run": np.arange(f.runs),
                **_case_columns(cases, f.runs),
            }
        )
        frames.append(pd.concat([head, costs.reset_index(drop=True)], axis=1))
    runs = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    settings = BenchSettings(
        budget=int(budget),
        population=int(population),
        seed=int(seed),
        tune=bool(tune_gains),
        bootstrap=int(bootstrap),
        effort_weight=float(objective.effort_weight),
        limit_weight=float(objective.limit_weight),
        objective={} if type(objective) is Objective else objective_settings(objective),
    )
    scored = tuple(f.name for f in families)
    scores = score(
        runs, controllers, scored, [f.name for f in suite.families], bootstrap, seed
    )  # fmt: skip
    return BenchResult(
        suite, controllers, tuned, runs, scored, skipped, settings, scores,
        wall_time=time.perf_counter() - start, messages=messages,
    )  # fmt: skip


def total_run_samples(suite, controllers, budget, tune_gains=True):
    """Run-samples the progress of :func:`run_bench` counts to (for a progress bar)."""
    train = suite.training.scenario
    n = 0
    for c in controllers:
        if tune_gains and parameters(c):
            n += budget * train.montecarlo.runs * train.n_samples
    for f in suite.families:
        if f.needs_mujoco and not mujoco_available():
            continue
        n += len(controllers) * f.runs * f.scenario.n_samples
    return n


def estimate(suite, controllers, budget, population, bootstrap, tune_gains=True, workers=1):
    """The :class:`wmrctl.engines.budget.Estimate` of :func:`run_bench` (before anything runs).

    Its run-steps are :func:`total_run_samples`; its memory the largest of a tuning
    generation's batch, a family's scored batch (both keep six signals of every run for the
    costs, one task per worker) and the bootstrap.
    """
    from ..engines import budget as B

    train = suite.training.scenario
    steps = total_run_samples(suite, controllers, budget, tune_gains)
    peak = 0.0
    if tune_gains and any(parameters(c) for c in controllers):
        runs = population * train.montecarlo.runs
        peak = B.batch_estimate("", runs, train.n_samples, 1, 1, len(_RECORD)).bytes * workers
    largest = 0
    for f in suite.families:
        largest = max(largest, f.runs)
        one = B.batch_estimate("", f.runs, f.scenario.n_samples, 1, 1, len(_RECORD)).bytes
        peak = max(peak, one * min(workers, len(controllers) * len(suite.families)))
    boot = B.bootstrap_bytes(bootstrap, largest, len(controllers), len(suite.families))
    what = (f"bench {suite.name}: {len(controllers)} controllers, budget {budget}, "
            f"{len(suite.families)} families, {bootstrap} bootstrap resamples")  # fmt: skip
    return B.Estimate(what, steps, max(peak, boot))


def controller_versions(controllers) -> dict:
    """``{name: Controller.version}``."""
    return {c: str(get_controller(c).version) for c in controllers}
