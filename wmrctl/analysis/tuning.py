"""Fair tuning of any controller: one objective, one optimiser, one budget, one training set.

The paper compares a tuned proposal with a backstepping controller whose gains it never gives,
so its figures cannot tell a better design from a better tuning. :func:`tune` tunes every
registered controller (:mod:`wmrctl.registry`) by exactly the same procedure, whatever its
number of parameters:

* **Training set**: ``training_runs`` cases drawn by
  :func:`wmrctl.analysis.montecarlo.sample_cases` from the scenario's ``[montecarlo]`` ranges
  (Δ, disturbance amplitude and phase, initial-pose offset) with their own seed
  ``training_seed`` (default ``[montecarlo] seed``). Every controller sees the same cases.
* **Objective** (smaller is better), the mean over the training cases of the per-run cost ::

      J = ITAE + w_effort · U + w_limit · S

  with, on the sample grid t_0 .. t_N (trapezoidal rule, as :mod:`wmrctl.core.metrics`):

  - ``ITAE = ∫ t · ‖p_r(t) − p(t)‖ dt`` [m·s²], the ITAE of the *world-frame position error*
    (the Euclidean distance between the reference point and the robot; rotation invariant,
    unlike ``itae_err_x + itae_err_y``);
  - ``U = ∫ ((v − v_r) / V)² + ((w − w_r) / W)² dt`` [s], the control effort beyond what the
    reference itself requires (the applied, saturated commands v, w against the reference
    velocities v_r, w_r of eqs. 6-7), so that the effort every controller must spend to move
    along the path at all is not penalised;
  - ``S = ∫ (max(0, |v_cmd| − v_max) / V)² + (max(0, |w_cmd| − w_max) / W)² dt`` [s], the
    squared excess of the *pre-saturation* commands over the robot's ``[robot]`` limits (the
    simulation saturates the commands anyway; this term discourages gains that ask for what
    the actuators cannot give). A channel without a limit adds nothing;
  - V, W: the limits ``v_max`` [m/s], ``w_max`` [rad/s], or where a limit is not set the peak
    reference speed max|v_r|, max|w_r|, so that U and S are dimensionless times seconds;
  - a run that diverges (the batch engine's criteria) costs ``b · T² / 2 · (2 − t_d / T)``
    instead, with b its divergence bound [m] (:func:`wmrctl.engines.direct.divergence_bound`), T the
    duration and t_d the divergence time: at least the ITAE of a run that sits on the bound
    all the time, and more the earlier it diverged (large, finite, never NaN, and graded so
    that the optimiser can tell a late divergence from an early one).

  The weights are :class:`Objective` (defaults ``w_effort = 1 m·s``, ``w_limit = 10 m·s``).
  The history reports the four parts separately (means over the training set, a diverged run
  contributing only its penalty), so ``objective = itae + w_effort·effort + w_limit·excess +
  penalty`` holds in every row.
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
from ..core.metrics import trapezoid
from ..core.trajectory import make_reference
from ..engines.batch import case_scenario, normalise_cases, run_batch
from ..engines.direct import divergence_bound
from ..engines.execution import DEFAULT_EXECUTION
from ..registry import check_controller, get_controller
from ..scenario import with_overrides

__all__ = [
    "DEFAULT_POPULATION",
    "DEFAULT_TRAINING_RUNS",
    "MIN_POPULATION",
    "Objective",
    "Parameter",
    "TuningResult",
    "evaluate_cases",
    "header",
    "parameter_cases",
    "parameter_values",
    "parameters",
    "run_costs",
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


def parameters(controller) -> tuple[Parameter, ...]:
    """The tuned parameters of ``controller``: its ``tunables`` (those searched by default,
    ``Tunable.by_default``), resolved from the registry now.

    Parameters
    ----------
    controller : str or wmrctl.controllers.Controller
        A registered controller.

    Returns
    -------
    tuple of Parameter
        In the order of ``spec.tunables`` (the order of the columns of ``history.csv``).

    Raises
    ------
    wmrctl.registry.UnknownControllerError
    """
    spec = get_controller(controller)
    return tuple(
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
        if t.by_default
    )


@dataclass(frozen=True)
class Objective:
    """Weights of the tuning objective ``J = ITAE + w_effort·U + w_limit·S`` (module docstring).

    Attributes
    ----------
    effort_weight : float
        w_effort [m·s]: ITAE [m·s²] per second of normalised effort U.
    limit_weight : float
        w_limit [m·s]: ITAE per second of normalised squared excess S over the limits.
    """

    effort_weight: float = 1.0
    limit_weight: float = 10.0

    def __post_init__(self):
        for name in ("effort_weight", "limit_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Objective.{name}: must be a finite number >= 0, got {value!r}")

    def text(self) -> str:
        """The objective in one line, with its weights."""
        return (
            f"J = mean over the training set of ITAE(|p_r - p|) + {self.effort_weight:g}·U "
            f"+ {self.limit_weight:g}·S"
        )


#: Per-run columns of :func:`evaluate_cases` (besides ``status``) and of :func:`run_costs`.
COST_COLUMNS = (
    "cost", "itae", "effort", "excess", "penalty",
    "iae_pos", "maxabs_pos", "rmse_ss_pos", "saturated",
)  # fmt: skip

_RECORD = ("x", "y", "v_cmd", "w_cmd", "v", "w")


def _scales(scenario):
    """V [m/s], W [rad/s] of the effort terms, and the limits (inf where none)."""
    ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
    rb = scenario.robot
    v_lim = math.inf if rb.v_max is None else rb.v_max
    w_lim = math.inf if rb.w_max is None else rb.w_max
    v_scale = rb.v_max if rb.v_max is not None else float(np.max(np.abs(ref.v)))
    w_scale = rb.w_max if rb.w_max is not None else float(np.max(np.abs(ref.w)))
    # A reference that stands still or never turns has a zero peak: fall back to 1 m/s, 1 rad/s.
    return ref, v_scale if v_scale > 0 else 1.0, w_scale if w_scale > 0 else 1.0, v_lim, w_lim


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
    objective : Objective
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
        One row per run: ``status`` and :data:`COST_COLUMNS`: ``cost`` (J of the run), its parts
        ``itae`` [m·s²], ``effort`` (U) [s], ``excess`` (S) [s], ``penalty`` (divergence cost,
        0 for a run that did not diverge; a diverged run's other parts are 0), and for reports
        ``iae_pos`` [m·s], ``maxabs_pos`` [m], ``rmse_ss_pos`` [m] (RMS of ‖p_r − p‖ over the final
        ``[metrics] steady_fraction``) and ``saturated``, the fraction of samples at which a
        pre-saturation command exceeded a limit (these four are NaN for a diverged run).
    """
    check_controller(controller)
    cases, n = normalise_cases(cases, n_runs)
    batch = run_batch(
        scenario, controller, cases, record=_RECORD, execution=execution, checks=checks,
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


def run_costs(scenario, time, signals, diverged_at, objective=Objective(), *, bounds=None):
    """Every run's tuning cost and its parts, from its recorded signals: THE cost arithmetic.

    :func:`evaluate_cases` applies it to a batch; ``wmrctl bench`` applies it to the MuJoCo
    plant's runs (one at a time), so that both are scored by the same formulas.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        Gives the reference, the ``[robot]`` limits and ``[metrics] steady_fraction``.
    time : numpy.ndarray, shape (K,)
        Sample times [s].
    signals : mapping of str -> numpy.ndarray, shape (K, R)
        At least ``x, y`` [m], ``v_cmd, v`` [m/s], ``w_cmd, w`` [rad/s] (NaN after a
        divergence).
    diverged_at : numpy.ndarray, shape (R,)
        Divergence time [s] of each run, NaN where it did not diverge.
    objective : Objective
    bounds : numpy.ndarray, shape (R,), optional
        Divergence bound [m] of each diverged run (:func:`wmrctl.engines.direct.divergence_bound`
        of the run's scenario); default: the bound of ``scenario`` for every run.

    Returns
    -------
    pandas.DataFrame
        One row per run (index ``run``), :data:`COST_COLUMNS` (see :func:`evaluate_cases`).
    """
    ref, v_scale, w_scale, v_lim, w_lim = _scales(scenario)
    t = np.asarray(time, dtype=float)
    sig = signals
    tt = t[:, None]
    T = float(t[-1] - t[0])
    diverged_at = np.atleast_1d(np.asarray(diverged_at, dtype=float))
    n = diverged_at.size
    with np.errstate(invalid="ignore"):
        err = np.hypot(ref.x[:, None] - sig["x"], ref.y[:, None] - sig["y"])
        itae = trapezoid(tt * err, t)
        iae = trapezoid(err, t)
        effort = trapezoid(
            ((sig["v"] - ref.v[:, None]) / v_scale) ** 2
            + ((sig["w"] - ref.w[:, None]) / w_scale) ** 2,
            t,
        )
        over_v = np.maximum(0.0, np.abs(sig["v_cmd"]) - v_lim)
        over_w = np.maximum(0.0, np.abs(sig["w_cmd"]) - w_lim)
        excess = trapezoid((over_v / v_scale) ** 2 + (over_w / w_scale) ** 2, t)
        saturated = np.mean((over_v > 0) | (over_w > 0), axis=0)
        steady = t >= t[-1] - scenario.metrics.steady_fraction * T
        rmse_ss = np.sqrt(np.mean(err[steady] ** 2, axis=0))
        maxabs = np.max(err, axis=0)
    diverged = np.isfinite(diverged_at)
    ref_xy = {"x_ref": ref.x, "y_ref": ref.y}
    if bounds is None:
        bounds = np.full(n, divergence_bound(scenario, ref_xy) if diverged.any() else 0.0)
    bounds = np.asarray(bounds, dtype=float)
    lost = np.where(diverged, 2.0 - (diverged_at - t[0]) / max(T, 1e-12), 0.0)
    penalty = np.where(diverged, bounds * T**2 / 2.0 * lost, 0.0)
    parts = {"itae": itae, "effort": effort, "excess": excess}
    # A diverged run (or, defensively, any non-finite part) costs the penalty alone.
    bad = diverged | ~np.isfinite(itae + effort + excess)
    if (bad & ~diverged).any():
        bound_all = divergence_bound(scenario, ref_xy)
        penalty = np.where(bad & ~diverged, bound_all * T**2, penalty)
    parts = {k: np.where(bad, 0.0, v) for k, v in parts.items()}
    cost = (
        parts["itae"]
        + objective.effort_weight * parts["effort"]
        + objective.limit_weight * parts["excess"]
        + penalty
    )
    return pd.DataFrame(
        {
            "cost": cost,
            **parts,
            "penalty": penalty,
            "iae_pos": np.where(bad, np.nan, iae),
            "maxabs_pos": np.where(bad, np.nan, maxabs),
            "rmse_ss_pos": np.where(bad, np.nan, rmse_ss),
            "saturated": np.where(bad, np.nan, saturated),
        },
        index=pd.RangeIndex(n, name="run"),
    )


def parameter_values(scenario, controller) -> np.ndarray:
    """The scenario's current values of the controller's tuned parameters, in their units.

    A key without a value (None: no limit) reads as inf (the start is clipped into the bounds).
    """
    spec = get_controller(controller)
    config = scenario.controller_config(spec)
    out = []
    for p in parameters(spec):
        value = getattr(config, p.key.split(".", 1)[1])
        if p.index is not None:
            value = value[p.index]
        out.append(math.inf if value is None else float(value))
    return np.array(out)


def parameter_cases(controller, values, scenario=None) -> dict:
    """Batch cases of parameter sets ``values`` (S, P), one set per run (:func:`parameters` order).

    Parameters
    ----------
    controller : str
    values : array_like, shape (S, P) or (P,)
    scenario : wmrctl.scenario.Scenario, optional
        Gives the elements of an array-valued key that are not tuned (a controller may tune
        some elements of a key only); required then.

    Raises
    ------
    ValueError
        For values of the wrong width, or a partly tuned key without ``scenario``.
    """
    spec = get_controller(controller)
    params = parameters(spec)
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


def tuned_scenario(scenario, controller, values, name=None):
    """``scenario`` with the controller's tuned parameters set to ``values`` (validated)."""
    cases = parameter_cases(check_controller(controller), values, scenario)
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
        budget, population, seed, training_runs, training_seed, objective weights, generations.
    training_cases : dict
        The training set (batch cases).
    status_counts : dict
        ``{status: runs}`` of the tuned gains on the training set, for the statuses other
        than ``ok`` (:mod:`wmrctl.engines.batch_checks`).
    messages : dict
        ``{status: why}`` for them.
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
        Candidate parameter sets to evaluate, at least ``population``.
    seed : int
        Seed of the initial Latin hypercube and of the optimiser.
    population : int
        Candidates per generation (>= 5).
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

    Returns
    -------
    TuningResult

    Raises
    ------
    ValueError
        For a bad option (budget below the population, a controller without tunables, ...).
    wmrctl.registry.UnknownControllerError
        For an unknown controller (a ValueError too).
    """
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    from .montecarlo import sample_cases

    _check_options(controller, budget, population, training_runs)
    controller = check_controller(controller)
    budget, population, training_runs = int(budget), int(population), int(training_runs)
    params = parameters(controller)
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
    start = np.clip(parameter_values(scenario, controller), [p.lower for p in params],
                    [p.upper for p in params])  # fmt: skip
    init[0] = np.clip([p.to_search(v) for p, v in zip(params, start, strict=True)], lo, hi)

    rows: list[dict] = []
    state = {"evaluated": 0, "calls": 0, "best": None}
    execution = DEFAULT_EXECUTION if execution is None else execution
    outer = execution.progress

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
        gains = parameter_cases(controller, values, scenario)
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
        _, costs = evaluate_cases(
            scenario, controller, cases, objective, execution=per_piece, checks=False,
        )  # fmt: skip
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
        return energies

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
        # No convergence stop: the budget alone ends the search (equal for every controller).
        tol=0.0,
        atol=-np.inf,
    )
    if state["evaluated"] != budget:  # a guard on the counting above, not a user error
        raise RuntimeError(f"tuning evaluated {state['evaluated']} candidates, budget {budget}")
    history = pd.DataFrame(rows)
    best_row = int(history["objective"].to_numpy().argmin())
    best = history.loc[best_row, [p.name for p in params]].to_numpy(dtype=float)
    if result.fun != history["objective"].iloc[best_row]:
        # DE's best is the minimum over the same evaluations: a guard on the bookkeeping.
        raise RuntimeError(f"DE's best {result.fun!r} is not the history's best")
    tuned = tuned_scenario(scenario, controller, best, name=f"{scenario.name}-{controller}-tuned")
    # The tuned gains on the training set, with the checks of `wmrctl simulate`: a search may
    # prefer gains whose sampled loop is unstable but stays bounded over the training runs.
    checked = run_batch(tuned, controller, train, execution=execution.with_progress(None))
    settings = {
        "budget": budget,
        "population": population,
        "generations": generations,
        "seed": int(seed),
        "training_runs": training_runs,
        "training_seed": int(training_seed),
        "effort_weight": objective.effort_weight,
        "limit_weight": objective.limit_weight,
    }
    return TuningResult(
        tuned, scenario, controller, params, start, best, history, settings, train,
        checked.counts(), checked.messages,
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
        Three ``#`` lines and a line end.
    """
    s = result.settings
    obj = Objective(s["effort_weight"], s["limit_weight"])
    names = ", ".join(
        f"{p.name} = {v:.6g}" for p, v in zip(result.parameters, result.best, strict=True)
    )
    return "\n".join(
        [
            f"# Tuned by wmrctl tune --controller {result.controller} --budget {s['budget']} "
            f"--seed {s['seed']} --population {s['population']} "
            f"--training-runs {s['training_runs']} --training-seed {s['training_seed']}",
            f"# from scenario {result.base.name!r}; objective {obj.text()} "
            "(wmrctl/analysis/tuning.py)",
            f"# start {result.start_objective:.6g} -> best {result.best_objective:.6g}: {names}",
            "",
        ]
    )
