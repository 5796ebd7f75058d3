"""The bench v2 procedure: every track × controller × optimiser seed tuned, then scored.

For a format-2 suite (:class:`wmrctl.bench.suite_v2.SuiteV2`), :func:`run_bench_v2`:

1. **Tuning**, one task per (track, controller, optimiser seed of ``[tuning] seeds``):
   :func:`wmrctl.analysis.tuning.tune` on the track's training family with the suite's
   objective, population, convergence settings and budget cap (the controller's own cap where
   its table sets one), its ``tunables`` and ``bounds``. Recorded per tuning: the gains, whether
   it converged before the cap (``TuningResult.converged``, tuning v2; without it a tuning that
   ran to the cap is *not converged*), why it stopped, the per-generation history (best, median
   and spread of the population's objective) and the tunables that ended within 2 % of the
   search range from a bound (:func:`at_bound`).
2. **Scoring**, one task per (track, held-out family, controller): the family's Monte Carlo cases
   (:func:`wmrctl.bench.procedure.family_cases`, the same for every controller and seed) run
   once per seed's gains, all in one batch (the gains are per-run batch keys); on the MuJoCo
   plant one task per (seed, case).

The result is a :class:`BenchResultV2`: its ``runs`` table has ``track`` and ``seed`` columns
and its scores (:class:`wmrctl.bench.scoring_v2.ScoresV2`) hierarchical intervals
(:mod:`wmrctl.bench.bootstrap`). Nothing is drawn or written here
(:func:`wmrctl.reporting.bench_v2.write_bench_v2` writes it). Every piece of work is a task of
the execution layer (:mod:`wmrctl.engines.execution`), run in its own process: the same inputs
give the same numbers on every backend.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..analysis.tuning import (
    Objective,
    parameter_cases,
    parameter_values,
    parameters,
)
from ..analysis.tuning_lockstep import tune_lockstep
from ..engines.execution import DEFAULT_EXECUTION, LocalExecutor, Task, use_executor
from ..registry import check_controller
from ..scenario import with_overrides
from .procedure import (
    _PARALLEL_MIN_RUN_SAMPLES,
    _RECORD,
    _case_columns,
    _score_batch,
    _score_mujoco_case,
    family_cases,
    mujoco_available,
)
from .scoring_v2 import ScoresV2, score_v2

__all__ = [
    "AT_BOUND_FRACTION",
    "MUJOCO_STEP_COST",
    "BenchResultV2",
    "TunedV2",
    "at_bound",
    "estimate_v2",
    "gain_cases",
    "make_objective",
    "run_bench_v2",
    "time_model_v2",
    "total_run_samples_v2",
]

#: A tunable within this fraction of its search range (search scale) from a bound is flagged.
AT_BOUND_FRACTION = 0.02
#: CPU cost of a MuJoCo run-step in batch-engine run-steps: 0.8-1.0 CPU ms per MuJoCo step
#: (10 s runs of backstepping and fuzzy at dt = 0.01 s) against 5.7 us per run-step of a
#: tuning (``--estimate``'s rate), measured on this project's 2-core machine.
MUJOCO_STEP_COST = 160


@dataclass(frozen=True)
class TunedV2:
    """One tuning of one controller on one track with one optimiser seed.

    Attributes
    ----------
    track, controller : str
    seed : int
        The optimiser seed.
    parameters : tuple of wmrctl.analysis.tuning.Parameter
        The tunables searched (the suite's ``tunables``, with its ``bounds``; the others keep
        the suite's values).
    values : numpy.ndarray
        Their values as scored (in their units).
    tuned : bool
        False for a controller without tunables (or ``tune_gains=False``).
    scenario : wmrctl.scenario.Scenario
        The track's training scenario with these gains.
    start_objective, best_objective : float
    evaluations : int
        Candidates evaluated.
    budget : int
        The cap.
    converged : bool
        Converged before the cap (False for a tuning that ran to the cap).
    stop_reason : str
    generations : pandas.DataFrame
        The tuning's ``TuningResult.generations``: per generation the candidates evaluated
        so far, the population's best and median objective, its spread, the best's relative
        improvement over the convergence window, the parameters' spread and ``converged``.
    at_bound : dict
        ``{tunable: "lower" | "upper"}`` (:func:`at_bound`).
    header : str
        TOML comment lines (provenance, convergence and the bound flags).
    seconds : float
        Wall time of the tuning task (every seed of the track and controller together, in
        lock-step); for the terminal only, never written to a file.
    """

    track: str
    controller: str
    seed: int
    parameters: tuple
    values: np.ndarray
    tuned: bool
    scenario: object
    start_objective: float = math.nan
    best_objective: float = math.nan
    evaluations: int = 0
    budget: int = 0
    converged: bool = False
    stop_reason: str = ""
    generations: pd.DataFrame = field(default_factory=pd.DataFrame)
    at_bound: dict = field(default_factory=dict)
    header: str = ""
    seconds: float = 0.0


def at_bound(params, values, fraction=AT_BOUND_FRACTION) -> dict:
    """Tunables that end within ``fraction`` of their search range from a bound.

    Parameters
    ----------
    params : sequence of wmrctl.analysis.tuning.Parameter
        The searched tunables, with the bounds searched.
    values : array_like
        Their values, in their units.
    fraction : float
        Of the search range (log10 for a log-searched tunable).

    Returns
    -------
    dict
        ``{name: "lower" | "upper"}``.
    """
    from ..analysis.tuning_convergence import bound_flags

    # The tuning's own rule (one definition of "at a bound").
    return bound_flags(params, values, fraction)


def make_objective(table):
    """The objective of a suite's ``[objective]`` table.

    ``kind = "v1"``: :class:`wmrctl.analysis.objective.Objective` with its weights;
    ``kind = "v2"``: :class:`wmrctl.analysis.objective.ObjectiveV2` (objective v2, issue 20).

    Raises
    ------
    ValueError
        For a weight the objective does not have (one line).
    """
    from ..analysis.objective import ObjectiveV2

    weights = {k: v for k, v in table.items() if k != "kind"}
    cls = Objective if table["kind"] == "v1" else ObjectiveV2
    try:
        return cls(**{k: float(v) for k, v in weights.items()})
    except TypeError as exc:
        raise ValueError(f"[objective]: {exc}") from None


def _tune_options(suite, plan) -> dict:
    """The keyword arguments of ``tune`` that the suite and the controller's plan set (tuning
    v2: population, convergence, tunables, bounds)."""
    from ..analysis.tuning import Convergence

    t = suite.tuning
    wanted = {}
    if t.population == "auto":
        wanted["population"] = "auto"
    if t.convergence:
        try:
            wanted["convergence"] = Convergence(**t.convergence)
        except TypeError as exc:
            raise ValueError(f"[tuning.convergence]: {exc}") from None
    if plan.tunables is not None:
        wanted["tunables"] = plan.tunables
    if plan.bounds:
        wanted["bounds"] = dict(plan.bounds)
    return wanted


def _provenance(result, converged, reason, flags) -> str:
    from ..analysis.tuning import header

    lines = header(result)
    if "# at a bound" in lines:  # tuning v2's header states both already
        return lines
    lines += f"# converged before the cap: {'yes' if converged else 'no'} ({reason})\n"
    if flags:
        lines += (
            "# at a bound (within 2 % of the search range): "
            + ", ".join(f"{k} = {v}" for k, v in flags.items())
            + "\n"
        )
    else:
        lines += "# at a bound: none\n"
    return lines


def _tune_task(track, scenario, controller, budget, seeds, population, objective, options):
    """Every optimiser seed's tuning of one controller on one track, in this process (a task
    of the execution layer): in lock-step (:mod:`wmrctl.analysis.tuning_lockstep`), each
    generation of every seed simulated as one batch."""
    mc = scenario.montecarlo
    start = time.perf_counter()
    # No check of the tuned gains on the training set (check=False): the scoring checks every
    # scored run, and the bench keeps no training statuses.
    with use_executor(LocalExecutor(1)):
        results = tune_lockstep(
            scenario, controller, budget, seeds, population=population,
            training_runs=mc.runs, training_seed=mc.seed, objective=objective, check=False,
            **options,
        )  # fmt: skip
    seconds = time.perf_counter() - start
    return tuple(
        dataclasses.replace(
            _tuned_v2(track, controller, seed, budget, objective, result), seconds=seconds
        )
        for seed, result in zip(seeds, results, strict=True)
    )


def _tuned_v2(track, controller, seed, budget, objective, result) -> TunedV2:
    """One seed's :class:`~wmrctl.analysis.tuning.TuningResult` as the bench keeps it."""
    from ..analysis.objective import objective_settings

    # The header states the objective the tuning used (tune records v1's weights only).
    result.settings.update(objective_settings(objective))
    flags = dict(result.at_bound)
    converged = bool(result.converged)
    reason = str(result.stop_reason or "ran to the budget cap")
    return TunedV2(
        track, controller, int(seed), tuple(result.parameters), np.asarray(result.best, float),
        True, result.scenario, result.start_objective, result.best_objective,
        int(len(result.history)), int(budget), converged, reason, result.generations, flags,
        _provenance(result, converged, reason, flags),
    )  # fmt: skip


def gain_cases(controller, params, values, scenario) -> dict:
    """Batch cases setting ``params`` (the tunables a tuning searched) to ``values`` (S, P).

    :func:`wmrctl.analysis.tuning.parameter_cases` for these parameters.
    """
    return parameter_cases(controller, values, scenario, params=tuple(params))


def _untuned(track, scenario, controller, seed, why) -> TunedV2:
    params = parameters(controller)
    values = parameter_values(scenario, controller) if params else np.zeros(0)
    return TunedV2(track, controller, int(seed), params, values, False, scenario,
                   converged=True, stop_reason=why, header=f"# {why}\n")  # fmt: skip


@dataclass
class BenchResultV2:
    """A finished bench v2.

    Attributes
    ----------
    suite : wmrctl.bench.suite_v2.SuiteV2
    controllers : tuple of str
    seeds : tuple of int
        The optimiser seeds.
    tuned : dict
        ``{(track, controller, seed): TunedV2}``.
    runs : pandas.DataFrame
        One row per scored run: track, family, controller, seed, run, the case values,
        status, diverged_at and the cost columns.
    families : dict
        ``{track: tuple of the held-out families scored}``.
    skipped : dict
        ``{(track, family): why}`` for the families not run.
    settings : dict
        The options (the manifest's ``[bench]`` keys).
    scores : wmrctl.bench.scoring_v2.ScoresV2
    objective : object
        The objective every controller was tuned and scored with.
    wall_time : float
        Seconds (printed, never written).
    timings : dict
        Seconds of the tuning and the scoring phases (printed, never written).
    messages : dict
        ``{controller: {status: why}}``.
    """

    suite: object
    controllers: tuple
    seeds: tuple
    tuned: dict
    runs: pd.DataFrame
    families: dict
    skipped: dict
    settings: dict
    scores: ScoresV2
    objective: object = None
    wall_time: float = 0.0
    timings: dict = field(default_factory=dict)
    messages: dict = field(default_factory=dict)

    def converged(self, track, controller) -> tuple[int, int]:
        """``(converged tunings, tunings)`` of a controller on a track."""
        mine = [self.tuned[(track, controller, s)] for s in self.seeds]
        return sum(t.converged for t in mine), len(mine)

    def bound_flags(self, track, controller) -> dict:
        """``{tunable: {"lower": seeds, "upper": seeds}}`` over the seeds (flagged ones only)."""
        out = {}
        for s in self.seeds:
            for k, side in self.tuned[(track, controller, s)].at_bound.items():
                out.setdefault(k, {}).setdefault(side, 0)
                out[k][side] += 1
        return out

    def status_counts(self) -> dict:
        """``{controller: {status: runs}}`` for the statuses other than ``ok``."""
        out = {}
        for c in self.controllers:
            mine = self.runs.loc[self.runs["controller"] == c, "status"].astype(str)
            values, n = np.unique(mine, return_counts=True)
            out[c] = {str(v): int(k) for v, k in zip(values, n, strict=True) if v != "ok"}
        return out


def _budget(suite, controller, override):
    if override is not None:
        return int(override)
    own = suite.plan(controller).budget
    return int(own if own is not None else suite.tuning.budget)


def _population(suite, population):
    if population is not None:
        return population
    return suite.tuning.population


def _families(suite):
    scored, skipped = {}, {}
    for t in suite.tracks:
        keep = []
        for f in t.families:
            if f.needs_mujoco and not mujoco_available():
                skipped[(t.name, f.name)] = (
                    "needs the optional mujoco extra (pip install 'wmrctl[mujoco]')"
                )
            else:
                keep.append(f)
        scored[t.name] = tuple(keep)
    return scored, skipped


def run_bench_v2(
    suite,
    controllers=None,
    *,
    seeds=None,
    budget=None,
    population=None,
    tune_gains=True,
    bootstrap=1000,
    bootstrap_seed=0,
    execution=None,
):
    """Tune and score ``controllers`` on every track of a format-2 suite (module docstring).

    Parameters
    ----------
    suite : wmrctl.bench.suite_v2.SuiteV2
    controllers : sequence of str, optional
        Registered controllers; default the suite's (``[controllers] run`` and the registered
        ``optional`` ones).
    seeds : sequence of int, optional
        Optimiser seeds; default ``[tuning] seeds``.
    budget : int, optional
        One cap for every controller (default: each controller's, else ``[tuning] budget``).
    population : int or "auto", optional
        Default ``[tuning] population``.
    tune_gains : bool
        False: score the families' gains as given (one "seed").
    bootstrap : int
        Resamples of the hierarchical bootstrap.
    bootstrap_seed : int
        Its seed.
    execution : wmrctl.engines.execution.Execution, optional

    Returns
    -------
    BenchResultV2
    """
    start = time.perf_counter()
    names = tuple(check_controller(c) for c in (controllers or suite.controllers))
    seeds = tuple(int(s) for s in _seeds_of(suite, seeds, tune_gains))
    objective = make_objective(suite.objective)
    pop = _population(suite, population)
    options = {c: _tune_options(suite, suite.plan(c)) if tune_gains else {} for c in names}
    for c in names:  # the population is `pop` (the suite's, or the caller's override)
        options[c].pop("population", None)
    execution = DEFAULT_EXECUTION if execution is None else execution
    executor, progress = execution.resolve(), execution.progress
    scored, skipped = _families(suite)

    # 1. Tuning: one task per track x controller (its seeds in lock-step).
    tuned, tasks = {}, []
    for t in suite.tracks:
        train = t.training.scenario
        for c in names:
            if not tune_gains or not parameters(c):
                why = ("not tuned (--no-tune): the scenario's gains as given" if not tune_gains
                       else "not tuned: the controller declares no tunables")  # fmt: skip
                for s in seeds:
                    tuned[(t.name, c, s)] = _untuned(t.name, train, c, s, why)
                continue
            # One task per track x controller: its seeds in lock-step (one batch a generation).
            b = _budget(suite, c, budget)
            cost = len(seeds) * b * train.montecarlo.runs * train.n_samples
            tasks.append(Task(
                _tune_task, (t.name, train, c, b, seeds, pop, objective, options[c]),
                runs=cost, label=f"tuning {t.name} {c} seeds {list(seeds)}", cost=cost,
            ))  # fmt: skip
    results = executor.run(tasks, progress=progress, min_cost=_PARALLEL_MIN_RUN_SAMPLES)
    for result in results:
        for tk in result:
            tuned[(tk.track, tk.controller, tk.seed)] = tk
    tuning_time = time.perf_counter() - start

    # 2. Scoring: per track x family x controller, every seed's gains on the same cases.
    plan, tasks = [], []
    for t in suite.tracks:
        for f in scored[t.name]:
            cases = family_cases(f)
            n = f.runs
            for c in names:
                mine = [tuned[(t.name, c, s)] for s in seeds]
                if f.needs_mujoco:
                    idx = []
                    for k, tk in enumerate(mine):
                        sc = f.scenario
                        if tk.parameters:
                            gains = gain_cases(c, tk.parameters, tk.values[None, :], sc)
                            sc = with_overrides(sc, {
                                k: float(v[0]) if v.ndim == 1 else [float(x) for x in v[0]]
                                for k, v in gains.items()
                            }, source="<tuned values>")  # fmt: skip
                        for i in range(n):
                            idx.append(len(tasks))
                            tasks.append(Task(
                                _score_mujoco_case, (sc, c, cases, i, objective),
                                runs=sc.n_samples, cost=50.0 * sc.n_samples,
                                label=f"{t.name} {f.name} {c} seed {seeds[k]} run {i}",
                            ))  # fmt: skip
                else:
                    all_cases = {k: np.concatenate([v] * len(seeds)) for k, v in cases.items()}
                    if mine[0].parameters:
                        values = np.stack([tk.values for tk in mine])
                        gains = gain_cases(c, mine[0].parameters, values, f.scenario)
                        all_cases.update({k: np.repeat(v, n, axis=0) for k, v in gains.items()})
                    cost = len(seeds) * n * f.scenario.n_samples
                    idx = [len(tasks)]
                    tasks.append(Task(
                        _score_batch, (f.scenario, c, all_cases, objective), runs=cost,
                        cost=cost, label=f"{t.name} {f.name} {c} seeds {list(seeds)}",
                    ))  # fmt: skip
                plan.append((t.name, f, c, cases, idx))
    results = executor.run(tasks, progress=progress, min_cost=_PARALLEL_MIN_RUN_SAMPLES)
    frames = []
    messages = {c: {} for c in names}
    for track, f, c, cases, idx in plan:
        parts = [results[j] for j in idx]
        for part in parts:
            if isinstance(part, tuple):
                for status, why in part[1].items():
                    messages[c].setdefault(status, f"track {track} family {f.name}: {why}")
        costs = pd.concat([p[0] if isinstance(p, tuple) else p for p in parts], ignore_index=True)
        cols = _case_columns(cases, f.runs)
        head = pd.DataFrame(
            {
                "track": track,
                "family": f.name,
                "controller": c,
                "seed": np.repeat(np.array(seeds), f.runs),
                "run": np.tile(np.arange(f.runs), len(seeds)),
                **{k: np.tile(v, (len(seeds),) + (1,) * (v.ndim - 1)) for k, v in cols.items()},
            }
        )
        frames.append(pd.concat([head, costs.reset_index(drop=True)], axis=1))
    runs = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    settings = {
        "seeds": list(seeds),
        "budget": int(budget) if budget is not None else int(suite.tuning.budget),
        "budgets": {c: _budget(suite, c, budget) for c in names},
        "population": pop,
        "tune": bool(tune_gains),
        "bootstrap": int(bootstrap),
        "bootstrap_seed": int(bootstrap_seed),
        "objective": {"kind": suite.objective["kind"], **dataclasses.asdict(objective)},
    }
    scores = score_v2(
        runs, suite, names, seeds, {k: tuple(f.name for f in v) for k, v in scored.items()},
        bootstrap, bootstrap_seed,
    )  # fmt: skip
    wall = time.perf_counter() - start
    return BenchResultV2(
        suite, names, seeds, tuned, runs,
        {k: tuple(f.name for f in v) for k, v in scored.items()}, skipped, settings, scores,
        objective, wall, {"tuning": tuning_time, "scoring": wall - tuning_time}, messages,
    )  # fmt: skip


def _seeds_of(suite, seeds, tune_gains):
    """The optimiser seeds a run uses: the given ones or the suite's; one without tuning."""
    seeds = tuple(seeds if seeds is not None else suite.tuning.seeds)
    return seeds if tune_gains else seeds[:1]


def _work_v2(suite, controllers, seeds, budget, tune_gains):
    """The work of :func:`run_bench_v2`, item by item, in run-samples.

    Yields ``("tuning", track, controller, run_samples)`` for every tuning (all seeds, at its
    cap) and ``("scoring" | "mujoco", track, family, run_samples)`` for every scored family
    (all seeds, one controller: every controller scores it alike); a MuJoCo family is left out
    where MuJoCo is not installed, as the bench leaves it out.
    """
    names = tuple(controllers or suite.controllers)
    seeds = _seeds_of(suite, seeds, tune_gains)
    for t in suite.tracks:
        train = t.training.scenario
        for c in names:
            if tune_gains and parameters(c):
                steps = len(seeds) * _budget(suite, c, budget) * train.montecarlo.runs
                yield "tuning", t, c, steps * train.n_samples
        for f in t.families:
            if f.needs_mujoco and not mujoco_available():
                continue
            kind = "mujoco" if f.needs_mujoco else "scoring"
            yield kind, t, f, len(seeds) * f.runs * f.scenario.n_samples


def total_run_samples_v2(suite, controllers=None, seeds=None, budget=None, tune_gains=True):
    """Run-samples of :func:`run_bench_v2` (tuning, scoring) for a progress bar and estimate.

    Returns
    -------
    tuple of int
        ``(tuning, scoring, mujoco)``: run-samples of the tunings (at their caps), of the
        batch-engine scoring, and of the MuJoCo scoring.
    """
    n_names = len(tuple(controllers or suite.controllers))
    total = {"tuning": 0, "scoring": 0, "mujoco": 0}
    for kind, _, _, steps in _work_v2(suite, controllers, seeds, budget, tune_gains):
        total[kind] += steps if kind == "tuning" else n_names * steps
    return total["tuning"], total["scoring"], total["mujoco"]


#: CPU microseconds per training run-step of a lock-step tuning (5 seeds' generation in one
#: batch, objective v2), per built-in controller: the mean over the two tracks of the full
#: bench run of commit 5c0ad1c on this project's 2-core machine, with one BLAS thread per
#: worker (docs/bench.md, "Where the time goes"; the realistic track costs 1.1-2x the ideal
#: one per run-step for the cheap laws, its actuator and noise, and a tuning that converged
#: before its cap is charged what it took). The LQ laws solve a Riccati schedule per
#: candidate, mpc a QP per sample and run, pure pursuit's distance mode searches a window of
#: the path at every step. A plug-in is charged :data:`DEFAULT_TUNING_US`.
TUNING_US = {
    "fuzzy": 3.0, "backstepping": 1.7, "linear": 1.6, "pure_pursuit": 5.6, "lqr": 12.3,
    "lqi": 24.7, "integral_backstepping": 1.8, "fuzzy_no_ff": 2.2, "backstepping_eq9": 2.0,
    "mpc": 7.6,
}  # fmt: skip
DEFAULT_TUNING_US = 5.0
#: CPU microseconds per scored run-step (a family's runs of every seed in one batch, 80-160
#: runs: numpy's per-operation overhead dominates). Inferred from the same run: its scoring
#: phase's CPU time (446.5 s on 2 workers) less its checks and MuJoCo runs as modelled below.
SCORING_US = 5.4
#: CPU seconds of one sampled-stability check (one class of scored runs: a seed's gains, and on
#: the realistic track each case's own actuator lag): the error map at ~21 samples, each one
#: column solve of the loop (``benchmarks/bench_stability_check.py``: 5.5x faster than the
#: 0.25 s of python-control's per-state linearisation that the committed run paid).
STABILITY_SECONDS = 0.045
#: CPU seconds of one MuJoCo step (the robot of ``plant.model = "mujoco"``, one run a task).
MUJOCO_STEP_SECONDS = 9e-4


def time_model_v2(suite, controllers=None, seeds=None, budget=None, tune_gains=True) -> dict:
    """CPU seconds of :func:`run_bench_v2` by part, from the measured unit costs above.

    Returns
    -------
    dict
        ``tuning`` (``{(track, controller): seconds}`` at the caps: an upper bound, a tuning
        that converges stops before its cap), ``scoring`` (batch-engine simulation),
        ``stability`` (the checks: their number times :data:`STABILITY_SECONDS`), ``checks``
        (their number) and ``mujoco``.
    """
    from ..engines.batch_checks import stability_classes
    from .procedure import family_cases

    names = tuple(controllers or suite.controllers)
    n_seeds = len(_seeds_of(suite, seeds, tune_gains))
    tuning, scoring, checks, mujoco = {}, 0.0, 0, 0.0
    for kind, t, item, steps in _work_v2(suite, names, seeds, budget, tune_gains):
        if kind == "tuning":
            tuning[(t.name, item)] = steps * TUNING_US.get(item, DEFAULT_TUNING_US) * 1e-6
        elif kind == "mujoco":
            mujoco += len(names) * steps * MUJOCO_STEP_SECONDS
        else:
            scoring += len(names) * steps * SCORING_US * 1e-6
            cases = family_cases(item)
            for c in names:
                checks += n_seeds * len(stability_classes(cases, item.runs, c)[0])
    return {"tuning": tuning, "scoring": scoring, "stability": checks * STABILITY_SECONDS,
            "checks": checks, "mujoco": mujoco}  # fmt: skip


def estimate_v2(suite, controllers=None, seeds=None, budget=None, bootstrap=1000,
                tune_gains=True, workers=1):  # fmt: skip
    """The :class:`wmrctl.engines.budget.Estimate` of :func:`run_bench_v2`.

    Run-steps: every tuning at its cap plus every scored run (a MuJoCo run-step counted as
    :data:`MUJOCO_STEP_COST` batch-engine run-steps, what it costs in CPU time). Memory: the
    largest of a tuning generation's batch, a family's scored batch (every seed's runs in one
    batch, six signals kept) per worker, and the bootstrap.
    """
    from ..engines import budget as B

    names = tuple(controllers or suite.controllers)
    seeds = tuple(seeds if seeds is not None else suite.tuning.seeds)
    tuning, scoring, mujoco = total_run_samples_v2(suite, names, seeds, budget, tune_gains)
    pop = suite.tuning.population
    peak = 0.0
    largest = 0
    for t in suite.tracks:
        train = t.training.scenario
        dims = [len(suite.plan(c).tunables or parameters(c)) for c in names]
        # tuning v2's rule (max(10 D, 20)), stated here for a wmrctl without it
        size = max(10 * max(dims, default=1), 20) if pop == "auto" else pop
        runs = int(size) * train.montecarlo.runs
        peak = max(peak, B.batch_estimate("", runs, train.n_samples, 1, 1, len(_RECORD)).bytes
                   * workers)  # fmt: skip
        for f in t.families:
            largest = max(largest, f.runs)
            one = B.batch_estimate(
                "", len(seeds) * f.runs, f.scenario.n_samples, 1, 1, len(_RECORD)
            ).bytes  # fmt: skip
            peak = max(peak, one * workers)
    n_fam = sum(len(t.families) for t in suite.tracks)
    boot = B.bootstrap_bytes(bootstrap, largest * len(seeds), len(names), n_fam)
    what = (f"bench {suite.name}: {len(suite.tracks)} tracks, {len(names)} controllers, "
            f"{len(seeds)} seeds, {n_fam} families, {bootstrap} bootstrap resamples")  # fmt: skip
    return B.Estimate(what, tuning + scoring + MUJOCO_STEP_COST * mujoco, max(peak, boot))
