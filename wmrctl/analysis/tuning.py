"""Fair tuning of any controller: one objective, one optimiser, one budget, one training set.

The paper compares a tuned proposal with a backstepping controller whose gains it never gives,
so its figures cannot tell a better design from a better tuning. :func:`tune` tunes every
registered controller (:mod:`wmrctl.registry`) by exactly the same procedure, whatever its
number of parameters:

* **Training set**: ``training_runs`` cases drawn by
  :func:`wmrctl.analysis.montecarlo.sample_cases` from the scenario's ``[montecarlo]`` ranges
  (Δ, disturbance amplitude and phase, initial-pose offset) with their own seed
  ``training_seed`` (default ``[montecarlo] seed``). Every controller sees the same cases.
* **Objective** (smaller is better): the mean over the training cases of the per-run cost of
  :mod:`wmrctl.analysis.objective` (:func:`~wmrctl.analysis.objective.run_costs`), v1 ::

      J = ITAE + w_effort · U + w_limit · S

  (ITAE of the world-frame position error, effort beyond the reference velocities, squared
  excess of the pre-saturation commands over the ``[robot]`` limits; a diverged run costs a
  large, finite, graded penalty instead), with the weights of
  :class:`~wmrctl.analysis.objective.Objective` (defaults ``w_effort = 1 m·s``,
  ``w_limit = 10 m·s``), or the v2 objective
  :class:`~wmrctl.analysis.objective.ObjectiveV2`, which also charges the heading error, the
  time at and amount beyond every limit (the robot's and the law's own) and the command rate.
  The history reports the four v1 parts separately (means over the training set, a diverged run
  contributing only its penalty), so under v1 ``objective = itae + w_effort·effort +
  w_limit·excess + penalty`` holds in every row.
* **Optimiser**: :func:`scipy.optimize.differential_evolution` (``best1bin``, dithered mutation
  (0.5, 1), recombination 0.7: scipy's defaults), seeded, ``polish=False``,
  ``vectorized=True`` with ``updating="deferred"``: a whole generation × the training set is
  ONE batch of the batch engine. The initial population is an explicit seeded Latin hypercube of
  ``population`` members whose first member is the scenario's own gains (clipped into the
  bounds), so the result is never worse than the start on the training objective. The
  population does NOT grow with the number of parameters (scipy's ``popsize`` would multiply
  it): every controller gets the same number of candidates per generation.
* **Budget**: the number of candidate parameter sets evaluated, counted exactly: the initial
  population, then generations of ``population`` trials; in a last, partial generation only
  the first trials are simulated and the others get ``+inf`` (so DE rejects them). The
  convergence test is disabled (``tol = 0``, ``atol = −inf``): the budget alone ends the search.
* **Search space** (:func:`parameters`): the controller's own ``tunables``
  (:class:`wmrctl.controllers.spec.Tunable`: the key of its section, documented bounds, log10
  where a gain spans decades), resolved from the registry at call time; the dotted scenario key
  is ``section.key`` and the unit that of the key. Seeded: the same scenario, options and seeds
  give the same history, byte for byte.

:func:`tune` returns a :class:`TuningResult` and neither draws nor writes;
:mod:`wmrctl.reporting.tuning` prints it and writes ``tuned.toml`` (the scenario with the tuned
values, as :func:`wmrctl.scenario.scenario_to_toml` writes it, after the comment header of
:func:`header` saying how it was tuned), ``history.csv`` (one row per evaluated candidate) and
``convergence.png``. The command is ``wmrctl tune``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..controllers.spec import gain_keys
from ..core.trajectory import make_reference
from ..engines.batch import case_scenario, normalise_cases, run_batch
from ..engines.direct import divergence_bound
from ..engines.execution import DEFAULT_EXECUTION
from ..registry import check_controller, get_controller
from ..scenario import with_overrides
from .objective import (
    Objective,
    check_objective,
    objective_from_settings,
    objective_settings,
    record_signals,
    run_costs,
)
from .tuning_convergence import Convergence, GenerationLog, auto_population, bound_flags

__all__ = [
    "Convergence",
    "DEFAULT_POPULATION",
    "DEFAULT_TRAINING_RUNS",
    "MIN_POPULATION",
    "Parameter",
    "TuningResult",
    "evaluate_cases",
    "bound_text",
    "header",
    "parameter_cases",
    "parameter_values",
    "parameters",
    "stop_text",
    "tune",
    "tuned_scenario",
]

#: Candidates per generation (the same for every controller). 20 is more than twice the paper's
#: controller's 8 dimensions: small for DE, but a generation then fits a budget of a few hundred.
DEFAULT_POPULATION = 20
#: differential_evolution needs at least 5 members (best1bin draws 2 besides the target).
MIN_POPULATION = 5
#: Training cases drawn from [montecarlo] by default.
DEFAULT_TRAINING_RUNS = 8


@dataclass(frozen=True)
class Parameter:
    """One tuned parameter: where it lives in the scenario, its unit and its search bounds.

    Attributes
    ----------
    name : str
        Column name in ``history.csv``.
    key : str
        Dotted scenario key ``section.key`` (one of :func:`wmrctl.engines.batch.batch_keys`).
    index : int or None
        Element of an array-valued key (``fuzzy.gamma``, ``fuzzy.input_scale``), else None.
    unit : str
        The key's unit (for an array key with one unit per element, the element's).
    lower, upper : float
        Search bounds, in the parameter's unit.
    log : bool
        Search log10 of the value (for gains that span decades).
    doc : str
        What it is and why the bounds are where they are.
    """

    name: str
    key: str
    index: int | None
    unit: str
    lower: float
    upper: float
    log: bool
    doc: str

    def to_search(self, value):
        """Value(s) in the optimiser's coordinate (log10 where ``log``)."""
        value = np.asarray(value, dtype=float)
        return np.log10(value) if self.log else value

    def from_search(self, z):
        """Inverse of :meth:`to_search`."""
        z = np.asarray(z, dtype=float)
        return 10.0**z if self.log else z

    @property
    def search_bounds(self) -> tuple[float, float]:
        """``(lower, upper)`` in the optimiser's coordinate (:meth:`to_search`)."""
        return (float(self.to_search(self.lower)), float(self.to_search(self.upper)))


def _unit(spec, tunable) -> str:
    """Unit of a tunable: its key's, or the element's where an array key lists one per element."""
    unit = spec.key_unit(tunable.key)
    if tunable.index is None:
        return unit
    parts = [u.strip() for u in unit.split(",")]
    n = sum(1 for key, _ in gain_keys(spec.config).values() if key == tunable.key)
    return parts[tunable.index] if len(parts) == n else unit


def parameters(controller, *, tunables=None, bounds=None, scenario=None) -> tuple[Parameter, ...]:
    """The tuned parameters of ``controller``: its ``tunables``, resolved from the registry now.

    Without ``tunables``, those searched by default (``Tunable.by_default``); ``tunables`` may
    name any of them.

    Parameters
    ----------
    controller : str or wmrctl.controllers.Controller
        A registered controller.
    tunables : sequence of str, optional
        Search only these of its tunables (by name); the others keep the scenario's values.
        Default: all of them.
    bounds : mapping of str -> (float, float), optional
        ``{name: (lower, upper)}``: other search bounds for these tunables, in their units.
        Each must satisfy ``lower < upper`` (finite), ``lower > 0`` for a log parameter, and
        both values must be valid for the key (the schema of its section).
    scenario : wmrctl.scenario.Scenario, optional
        The scenario the bounds are checked against (the other keys at its values; an
        element of an array key among the scenario's other elements); default: the defaults.

    Returns
    -------
    tuple of Parameter
        In the order of ``spec.tunables`` (the order of the columns of ``history.csv``).

    Raises
    ------
    wmrctl.registry.UnknownControllerError
    ValueError
        For an unknown or repeated name in ``tunables`` or ``bounds``, a bound for a tunable
        that is not tuned, or bad bounds (one line naming the tunable).
    """
    spec = get_controller(controller)
    params = tuple(
        Parameter(
            t.name,
            f"{spec.section}.{t.key}",
            t.index,
            _unit(spec, t),
            float(t.lower),
            float(t.upper),
            bool(t.log),
            t.doc,
        )
        for t in spec.tunables
    )
    if tunables is None:
        params = tuple(p for p, t in zip(params, spec.tunables, strict=True) if t.by_default)
    if tunables is None and bounds is None:
        return params
    names = [t.name for t in spec.tunables]
    known = ", ".join(names)
    if tunables is not None:
        if isinstance(tunables, str) or not all(isinstance(n, str) for n in tunables):
            raise ValueError(f"tunables: must be a sequence of names ({known}), got {tunables!r}")
        chosen = list(tunables)
        for n in chosen:
            if n not in names:
                raise ValueError(f"tunables: {spec.name} has no tunable {n!r} (it has {known})")
        if len(set(chosen)) != len(chosen) or not chosen:
            raise ValueError(f"tunables: must name each tunable at most once, at least one, "
                             f"got {tunables!r}")  # fmt: skip
        params = tuple(p for p in params if p.name in chosen)
    if bounds:
        params = _with_bounds(spec, params, names, dict(bounds), scenario)
    return params


def _with_bounds(spec, params, names, bounds, scenario):
    """``params`` with the search bounds of ``bounds`` (validated, see :func:`parameters`)."""
    import dataclasses

    from ..scenario.schema import ScenarioError

    tuned = {p.name: p for p in params}
    for name, pair in bounds.items():
        where = f"bounds[{name!r}]"
        if name not in tuned:
            why = "is not tuned (see tunables)" if name in names else "is no tunable"
            raise ValueError(f"{where}: {spec.name}: {name!r} {why} (tuned: {', '.join(tuned)})")
        try:
            lower, upper = (float(x) for x in pair)
        except (TypeError, ValueError):
            raise ValueError(
                f"{where}: must be a pair (lower, upper) of numbers, got {pair!r}"
            ) from None
        p = tuned[name]
        if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
            raise ValueError(
                f"{where}: must be finite with lower < upper, got ({lower!r}, {upper!r})"
            )
        if p.log and lower <= 0:
            raise ValueError(
                f"{where}: {name} is searched in log10: lower must be > 0, got {lower!r}"
            )
        if scenario is None:
            from ..controllers.scenarios import parse_scenario

            scenario = parse_scenario("")
        for value in (lower, upper):
            # The key's own schema decides what is valid (e.g. >= 0), with the other keys as in
            # the scenario: one simulation-free check per bound.
            one = dataclasses.replace(p, lower=-math.inf, upper=math.inf)
            try:
                tuned_scenario(scenario, spec.name, [value], params=(one,))
            except ScenarioError as exc:
                msg = str(exc).split(": ", 1)[-1]
                raise ValueError(f"{where}: {value!r} is not a valid {p.key}: {msg}") from None
        tuned[name] = dataclasses.replace(p, lower=lower, upper=upper)
    return tuple(tuned[p.name] for p in params)


def evaluate_cases(
    scenario,
    controller,
    cases=None,
    objective=Objective(),
    *,
    n_runs=None,
    execution=None,
    checks=True,
):
    """Run a batch and compute every run's tuning cost and its parts.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str
        A registered controller.
    cases : mapping of str -> array_like, optional
        Batch cases (:mod:`wmrctl.engines.batch`), gains included.
    objective : wmrctl.analysis.objective.Objective or ObjectiveV2
    n_runs : int, optional
    execution : wmrctl.engines.execution.Execution, optional
    checks : bool, optional
        As for :func:`wmrctl.engines.batch.run_batches` (``checks``: the statuses
        ``unstable`` and ``inaccurate`` of :mod:`wmrctl.engines.batch_checks`; they do not
        change a run's cost).

    Returns
    -------
    batch : wmrctl.engines.batch.BatchResult
        The batch (its ``metrics`` hold every column of ``metrics.csv``).
    costs : pandas.DataFrame
        One row per run: ``status`` and :data:`~wmrctl.analysis.objective.COST_COLUMNS`:
        ``cost`` (J of the run), its parts ``itae`` [m·s²], ``effort`` (U) [s], ``excess``
        (S) [s], ``penalty`` (divergence cost, 0 for a run that did not diverge; a diverged
        run's other parts are 0), and for reports ``iae_pos`` [m·s], ``maxabs_pos`` [m],
        ``rmse_ss_pos`` [m] (RMS of ‖p_r − p‖ over the final ``[metrics] steady_fraction``)
        and ``saturated``, the fraction of samples at which a pre-saturation command exceeded
        a limit (these four are NaN for a diverged run). For an
        :class:`~wmrctl.analysis.objective.ObjectiveV2`, also ``heading``, ``own_excess``,
        ``limit_time`` and ``rate`` (:data:`~wmrctl.analysis.objective.COST_COLUMNS_V2`).

    Raises
    ------
    TypeError
        For an objective that is neither.
    """
    check_controller(controller)
    record = record_signals(check_objective(objective), controller)
    cases, n = normalise_cases(cases, n_runs)
    batch = run_batch(
        scenario, controller, cases, record=record, execution=execution, checks=checks,
    )  # fmt: skip
    bounds = None
    diverged = np.isfinite(batch.diverged_at)
    if diverged.any():
        # Each diverged run's own bound (its initial pose may differ from the scenario's).
        ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
        ref_xy = {"x_ref": ref.x, "y_ref": ref.y}
        bounds = np.array(
            [
                divergence_bound(case_scenario(scenario, cases, i), ref_xy) if diverged[i] else 0.0
                for i in range(n)
            ]
        )
    table = run_costs(
        scenario, batch.time, batch.signals, batch.diverged_at, objective, bounds=bounds
    )
    table.insert(0, "status", batch.status)
    return batch, table


def parameter_values(scenario, controller, *, params=None) -> np.ndarray:
    """The scenario's current values of the controller's tuned parameters, in their units.

    A key without a value (None: no limit) reads as inf (the start is clipped into the bounds).
    ``params``: these parameters only (as for :func:`parameter_cases`); default all.
    """
    spec = get_controller(controller)
    config = scenario.controller_config(spec)
    out = []
    for p in parameters(spec) if params is None else params:
        value = getattr(config, p.key.split(".", 1)[1])
        if p.index is not None:
            value = value[p.index]
        out.append(math.inf if value is None else float(value))
    return np.array(out)


def parameter_cases(controller, values, scenario=None, *, params=None) -> dict:
    """Batch cases of parameter sets ``values`` (S, P), one set per run (:func:`parameters` order).

    Parameters
    ----------
    controller : str
    values : array_like, shape (S, P) or (P,)
    scenario : wmrctl.scenario.Scenario, optional
        Gives the elements of an array-valued key that are not tuned (a controller may tune
        some elements of a key only); required then.
    params : sequence of Parameter, optional
        The parameters ``values`` are for (e.g. ``TuningResult.parameters`` of a tuning
        with ``tunables``); default: all of the controller's (:func:`parameters`). Keys of
        the others are not in the cases (they keep the scenario's values).

    Raises
    ------
    ValueError
        For values of the wrong width, or a partly tuned key without ``scenario``.
    """
    spec = get_controller(controller)
    params = parameters(spec) if params is None else tuple(params)
    values = np.atleast_2d(np.asarray(values, dtype=float))
    if values.shape[1:] != (len(params),):
        raise ValueError(
            f"{spec.name}: expected {len(params)} values per candidate "
            f"({', '.join(p.name for p in params)}), got shape {values.shape}"
        )
    cases: dict = {}
    for j, p in enumerate(params):
        if p.index is None:
            cases[p.key] = values[:, j]
    widths = {}
    for key, _ in gain_keys(spec.config).values():
        widths[f"{spec.section}.{key}"] = widths.get(f"{spec.section}.{key}", 0) + 1
    for key in dict.fromkeys(p.key for p in params if p.index is not None):
        cols = {p.index: j for j, p in enumerate(params) if p.key == key}
        if len(cols) == widths[key]:
            cases[key] = np.stack([values[:, cols[i]] for i in range(widths[key])], axis=1)
            continue
        if scenario is None:
            raise ValueError(
                f"{spec.name}: {key} is tuned in part only; pass the scenario for the others"
            )
        base = np.asarray(getattr(scenario.controller_config(spec), key.split(".", 1)[1]), float)
        full = np.repeat(base[None, :], len(values), axis=0)
        for i, j in cols.items():
            full[:, i] = values[:, j]
        cases[key] = full
    return cases


def tuned_scenario(scenario, controller, values, name=None, *, params=None):
    """``scenario`` with the controller's tuned parameters set to ``values`` (validated).

    ``params``: the parameters ``values`` are for, as for :func:`parameter_cases` (default all
    of the controller's; pass ``TuningResult.parameters`` for a tuning with ``tunables``).
    """
    cases = parameter_cases(check_controller(controller), values, scenario, params=params)
    overrides = {
        k: (float(v[0]) if v.ndim == 1 else [float(x) for x in v[0]]) for k, v in cases.items()
    }
    if name is not None:
        overrides["name"] = name
    return with_overrides(scenario, overrides, source="<tuned values>")


@dataclass
class TuningResult:
    """A finished tuning run: what :func:`tune` computes, drawn nothing and written nowhere
    (:mod:`wmrctl.reporting.tuning` prints, draws and writes it).

    Attributes
    ----------
    scenario : Scenario
        The tuned scenario (the input scenario with the best values).
    base : Scenario
        The scenario as given.
    controller : str
    parameters : tuple of Parameter
    start : numpy.ndarray
        The starting values (the scenario's, clipped into the bounds): candidate 0.
    best : numpy.ndarray
        The best values found.
    history : pandas.DataFrame
        One row per evaluated candidate (``history.csv``).
    settings : dict
        budget, population, seed, training_runs, training_seed, objective weights, generations
        (planned after the initial population: the budget's); and, always, ``convergence``
        (the :class:`Convergence` or None), ``population_rule`` (``"auto"`` or None),
        ``tunables`` (the names given, or None) and ``bounds`` (the overrides, or None).
    training_cases : dict
        The training set (batch cases).
    status_counts : dict or None
        ``{status: runs}`` of the tuned gains on the training set, for the statuses other
        than ``ok`` (:mod:`wmrctl.engines.batch_checks`); None if not checked (``check``).
    messages : dict or None
        ``{status: why}`` for them.
    generations : pandas.DataFrame
        One row per generation, generation 0 the initial population
        (:data:`wmrctl.analysis.tuning_convergence.GENERATION_COLUMNS`: ``evaluations`` so far,
        the population's ``best`` and ``median`` objective, ``spread`` =
        (median − best)/|best|, the best's relative ``improvement`` over the convergence
        window, ``param_spread``, ``converged``).
    converged : bool
        Whether the :class:`Convergence` rule held before the budget was spent (always False
        without a rule).
    stop_reason : str
        ``"converged"`` or ``"budget"``.
    at_bound : dict of str -> str
        ``{name: "lower" | "upper"}`` for each tuned parameter whose best value lies within
        2 % of its search range (search scale) of a bound
        (:func:`wmrctl.analysis.tuning_convergence.bound_flags`).
    """

    scenario: object
    base: object
    controller: str
    parameters: tuple
    start: np.ndarray
    best: np.ndarray
    history: pd.DataFrame
    settings: dict = field(default_factory=dict)
    training_cases: dict = field(default_factory=dict)
    status_counts: dict = field(default_factory=dict)
    messages: dict = field(default_factory=dict)
    generations: pd.DataFrame = field(default_factory=pd.DataFrame)
    converged: bool = False
    stop_reason: str = "budget"
    at_bound: dict = field(default_factory=dict)

    @property
    def extended(self) -> bool:
        """Whether an option of issue 20 was used (convergence, ``"auto"`` population,
        ``tunables`` or ``bounds``): only then do the header, the printed summary and the
        written files say more than before (the defaults reproduce the earlier bytes)."""
        s = self.settings
        return any(s.get(k) is not None for k in ("convergence", "population_rule", "tunables",
                                                  "bounds"))  # fmt: skip

    @property
    def start_objective(self) -> float:
        """The training objective of the start values (candidate 0)."""
        return float(self.history["objective"].iloc[0])

    @property
    def best_objective(self) -> float:
        """The lowest training objective of every candidate evaluated."""
        return float(self.history["objective"].min())


def _check_options(controller, budget, population, training_runs):
    spec = get_controller(controller)
    if not spec.tunables:
        raise ValueError(f"controller {spec.name!r} declares no tunable parameters (tunables)")
    if isinstance(population, bool) or int(population) != population or population < MIN_POPULATION:
        raise ValueError(f"population: must be an integer >= {MIN_POPULATION}, got {population!r}")
    if isinstance(budget, bool) or int(budget) != budget or budget < population:
        raise ValueError(
            f"budget: must be an integer >= the population size ({population}), got {budget!r}"
        )
    if isinstance(training_runs, bool) or int(training_runs) != training_runs or training_runs < 1:
        raise ValueError(f"training_runs: must be an integer >= 1, got {training_runs!r}")


def _population(population, controller, tunables):
    """The population size: ``population`` itself, or for ``"auto"`` the rule of
    :func:`wmrctl.analysis.tuning_convergence.auto_population` on the tuned dimension."""
    if isinstance(population, str):
        if population != "auto":
            raise ValueError(f"population: must be 'auto' or an integer >= {MIN_POPULATION}, "
                             f"got {population!r}")  # fmt: skip
        if not get_controller(controller).tunables:
            return MIN_POPULATION  # refused by _check_options with its own message
        return auto_population(len(parameters(controller, tunables=tunables)))
    return population


def tune(
    scenario,
    controller,
    budget,
    seed=0,
    *,
    population=DEFAULT_POPULATION,
    training_runs=DEFAULT_TRAINING_RUNS,
    training_seed=None,
    objective=Objective(),
    execution=None,
    progress=None,
    convergence=None,
    tunables=None,
    bounds=None,
    check=True,
    _evaluate=None,
):
    """Tune one controller's parameters by differential evolution (see the module docstring).

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        The training scenario (its reference, time grid, ``[robot]`` limits and
        ``[montecarlo]`` ranges); the controller's current gains are the starting point.
    controller : str
        A registered controller; its ``tunables`` are the search space.
    budget : int
        Candidate parameter sets to evaluate, at least ``population``. With ``convergence``,
        a cap: the search may stop earlier.
    seed : int
        Seed of the initial Latin hypercube and of the optimiser.
    population : int or "auto"
        Candidates per generation (>= 5), or ``"auto"``: ``max(10·D, 20)`` for D tuned
        parameters (:func:`wmrctl.analysis.tuning_convergence.auto_population`).
    training_runs : int
        Training cases.
    training_seed : int, optional
        Seed of the training set; default ``[montecarlo] seed``.
    objective : Objective
    execution : wmrctl.engines.execution.Execution, optional
        Where the batches run (:func:`wmrctl.engines.batch.run_batches`; its ``progress``, if
        any, counts run-samples); default ``Execution()``.
    progress : callable, optional
        ``progress(run_samples, best)`` after each batch piece: run-samples just simulated (out
        of ``budget × training_runs × n_samples``) and the best objective so far (or None).
    convergence : Convergence, optional
        Stop when it holds (:class:`wmrctl.analysis.tuning_convergence.Convergence`: a stalled
        best and a gathered population); default None: the budget alone ends the search.
    tunables : sequence of str, optional
        Search only these of the controller's tunables; the others keep the scenario's values.
    bounds : mapping of str -> (float, float), optional
        Other search bounds ``{name: (lower, upper)}`` (validated, see :func:`parameters`).
    check : bool, optional
        Run the tuned gains on the training set with the checks of ``wmrctl simulate``
        (``status_counts``, ``messages``; ~1 s per training case for a scheduled law's
        stability check). False (the bench, whose scoring checks every run): both None.
    _evaluate : callable, optional
        Internal: ``cases -> costs`` (:func:`evaluate_cases`'s table) in place of simulating
        the generation here; :mod:`wmrctl.analysis.tuning_lockstep` batches several seeds.

    Returns
    -------
    TuningResult

    Raises
    ------
    ValueError
        For a bad option (budget below the population, a controller without tunables, an
        unknown tunable, bad bounds, ...).
    wmrctl.registry.UnknownControllerError
        For an unknown controller (a ValueError too).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    from .montecarlo import sample_cases

    rule = "auto" if isinstance(population, str) and population == "auto" else None
    population = _population(population, controller, tunables)
    _check_options(controller, budget, population, training_runs)
    if convergence is not None and not isinstance(convergence, Convergence):
        raise ValueError(f"convergence: must be a Convergence or None, got {convergence!r}")
    controller = check_controller(controller)
    budget, population, training_runs = int(budget), int(population), int(training_runs)
    params = parameters(controller, tunables=tunables, bounds=bounds, scenario=scenario)
    dim = len(params)
    if training_seed is None:
        training_seed = scenario.montecarlo.seed
    train = sample_cases(scenario, runs=training_runs, seed=training_seed)
    m = training_runs
    lo = np.array([p.search_bounds[0] for p in params])
    hi = np.array([p.search_bounds[1] for p in params])

    # Two independent streams from one seed: the Latin hypercube and DE's own draws.
    lhs_seq, de_seq = np.random.SeedSequence(seed).spawn(2)
    unit = qmc.LatinHypercube(d=dim, rng=np.random.default_rng(lhs_seq)).random(population)
    init = lo + unit * (hi - lo)
    start = np.clip(parameter_values(scenario, controller, params=params),
                    [p.lower for p in params], [p.upper for p in params])  # fmt: skip
    init[0] = np.clip([p.to_search(v) for p, v in zip(params, start, strict=True)], lo, hi)

    rows: list[dict] = []
    state = {"evaluated": 0, "calls": 0, "best": None}
    execution = DEFAULT_EXECUTION if execution is None else execution
    outer = execution.progress
    log = GenerationLog(lo, hi, convergence)

    def objective_fn(z):
        # z: (dim, S) in search coordinates; one batch of S candidates × m training cases.
        z = np.asarray(z, dtype=float).reshape(dim, -1)
        s_all = z.shape[1]
        s = min(s_all, budget - state["evaluated"])
        energies = np.full(s_all, np.inf)
        generation = state["calls"]
        state["calls"] += 1
        if s <= 0:
            return energies
        values = np.stack([p.from_search(z[j, :s]) for j, p in enumerate(params)], axis=1)
        if generation == 0:
            values[0] = start  # exactly the scenario's values, not a log10 round trip
        gains = parameter_cases(controller, values, scenario, params=params)
        cases = {k: np.repeat(v, m, axis=0) for k, v in gains.items()}
        cases.update({k: np.tile(v, (s,) + (1,) * (v.ndim - 1)) for k, v in train.items()})

        def report(n):
            if progress is not None:
                progress(n, state["best"])
            if outer is not None:
                outer(n)

        per_piece = execution.with_progress(report)
        # The candidates are not checked (a stability check per candidate would cost more than
        # its runs); the tuned values are, below.
        if _evaluate is None:
            _, costs = evaluate_cases(
                scenario, controller, cases, objective, execution=per_piece, checks=False,
            )  # fmt: skip
        else:  # lock-step (tuning_lockstep): simulated with other seeds' candidates
            costs = _evaluate(cases)
        per = {
            k: costs[k].to_numpy().reshape(s, m)
            for k in ("cost", "itae", "effort", "excess", "penalty")
        }
        diverged = (costs["status"].to_numpy() == "diverged").reshape(s, m).sum(axis=1)
        j = per["cost"].mean(axis=1)
        for i in range(s):
            best = j[i] if state["best"] is None else min(state["best"], j[i])
            state["best"] = float(best)
            row = {"evaluation": state["evaluated"] + i, "generation": generation, "member": i}
            row.update({p.name: float(values[i, k]) for k, p in enumerate(params)})
            row.update(objective=float(j[i]))
            row.update(
                {k: float(per[k][i].mean()) for k in ("itae", "effort", "excess", "penalty")}
            )
            row.update(diverged=int(diverged[i]), best_so_far=state["best"])
            rows.append(row)
        state["evaluated"] += s
        report(0)
        energies[:s] = j
        if generation == 0:
            # The initial population is all evaluated (budget >= population): generation 0.
            log.add(state["evaluated"], j, z.T)
        return energies

    def after_generation(intermediate_result):
        # scipy calls this after each generation's selection (it reads the state only, so
        # the search is the same with or without it); True stops the search.
        return log.add(
            state["evaluated"],
            intermediate_result.population_energies,
            intermediate_result.population,
        )

    generations = -(-(budget - population) // population)  # after the initial population
    result = differential_evolution(
        objective_fn,
        list(zip(lo, hi, strict=True)),
        maxiter=generations,
        init=init,
        rng=np.random.default_rng(de_seq),
        polish=False,
        vectorized=True,
        updating="deferred",
        # No convergence test of scipy's: the budget ends the search, or our own rule
        # (`Convergence`, through the callback) before it.
        tol=0.0,
        atol=-np.inf,
        callback=after_generation,
    )
    converged = bool(log.rows and log.rows[-1]["converged"])
    expected = log.rows[-1]["evaluations"] if converged else budget
    if state["evaluated"] != expected:  # a guard on the counting above, not a user error
        raise RuntimeError(f"tuning evaluated {state['evaluated']} candidates, budget {budget}")
    history = pd.DataFrame(rows)
    best_row = int(history["objective"].to_numpy().argmin())
    best = history.loc[best_row, [p.name for p in params]].to_numpy(dtype=float)
    if result.fun != history["objective"].iloc[best_row]:
        # DE's best is the minimum over the same evaluations: a guard on the bookkeeping.
        raise RuntimeError(f"DE's best {result.fun!r} is not the history's best")
    tuned = tuned_scenario(scenario, controller, best, name=f"{scenario.name}-{controller}-tuned",
                           params=params)  # fmt: skip
    # The tuned gains on the training set, with the checks of `wmrctl simulate`: a search may
    # prefer gains whose sampled loop is unstable but stays bounded over the training runs.
    checked = None
    if check:
        checked = run_batch(tuned, controller, train, execution=execution.with_progress(None))
    settings = {
        "budget": budget,
        "population": population,
        "generations": generations,
        "seed": int(seed),
        "training_runs": training_runs,
        "training_seed": int(training_seed),
        **objective_settings(objective),
        "convergence": convergence,
        "population_rule": rule,
        "tunables": None if tunables is None else tuple(tunables),
        "bounds": None if not bounds else {k: tuple(map(float, v)) for k, v in bounds.items()},
    }
    return TuningResult(
        tuned, scenario, controller, params, start, best, history, settings, train,
        checked.counts() if checked else None, checked.messages if checked else None,
        log.table, converged,
        "converged" if converged else "budget", bound_flags(params, best),
    )  # fmt: skip


def header(result) -> str:
    """TOML comment lines saying how a tuned scenario was obtained.

    The provenance of a tuned scenario, written before it by
    :func:`wmrctl.reporting.tuning.write_tuning` and by ``wmrctl bench``; here, below both, so
    that the bench (a layer under reporting) writes the same header.

    Parameters
    ----------
    result : TuningResult

    Returns
    -------
    str
        Three ``#`` lines and a line end; for a tuning with an option of issue 20
        (:attr:`TuningResult.extended`) two more: whether the search converged before the
        budget cap, and the parameters at a bound (``TuningResult.at_bound``, a comment:
        a key would not be a valid scenario key).
    """
    s = result.settings
    obj = objective_from_settings(s)
    names = ", ".join(
        f"{p.name} = {v:.6g}" for p, v in zip(result.parameters, result.best, strict=True)
    )
    extended = result.extended
    population = "auto" if s.get("population_rule") == "auto" else s["population"]
    options = ""
    if extended:
        c = s.get("convergence")
        if c is not None:
            options += f" --convergence {c.window},{c.rel_improvement:g},{c.spread:g}"
        if s.get("tunables") is not None:
            options += f" --tunables {','.join(s['tunables'])}"
        for name, (lower, upper) in (s.get("bounds") or {}).items():
            options += f" --bound {name}={lower:g}:{upper:g}"
    lines = [
        f"# Tuned by wmrctl tune --controller {result.controller} --budget {s['budget']} "
        f"--seed {s['seed']} --population {population} "
        f"--training-runs {s['training_runs']} --training-seed {s['training_seed']}{options}",
        f"# from scenario {result.base.name!r}; objective {obj.text()} (wmrctl/analysis/tuning.py)",
        f"# start {result.start_objective:.6g} -> best {result.best_objective:.6g}: {names}",
    ]
    if extended:
        lines += [f"# {stop_text(result)}", f"# {bound_text(result)}"]
    return "\n".join([*lines, ""])


def stop_text(result) -> str:
    """One line: whether the search converged before the budget cap, and when.

    Parameters
    ----------
    result : TuningResult

    Returns
    -------
    str
    """
    s = result.settings
    g = result.generations
    last = g.iloc[-1] if len(g) else None
    done = (
        f"generation {int(last['generation'])}, {int(last['evaluations'])} candidates"
        if last is not None
        else "no generation"
    )
    c = s.get("convergence")
    if result.converged:
        return f"converged at {done} (cap {s['budget']}): {c.text()}"
    if c is None:
        return f"no convergence rule: stopped at the budget cap {s['budget']} ({done})"
    spread = f"spread {last['spread']:.3g}" if last is not None else ""
    return (
        f"NOT converged: stopped at the budget cap {s['budget']} ({done}, {spread}); "
        f"rule: {c.text()}"
    )


def bound_text(result) -> str:
    """One line: the tuned parameters within 2 % of the search range of a bound.

    Parameters
    ----------
    result : TuningResult

    Returns
    -------
    str
    """
    flags = result.at_bound
    if not flags:
        return "at a bound (within 2 % of the search range): none"
    bounds = {p.name: p for p in result.parameters}
    items = ", ".join(
        f"{name} at its {side} bound "
        f"{bounds[name].lower if side == 'lower' else bounds[name].upper:g}"
        for name, side in flags.items()
    )
    return f"at a bound (within 2 % of the search range): {items}"
