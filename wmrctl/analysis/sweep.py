"""Robustness maps: every controller on a grid of two or three scenario keys, with seeds.

A grid is ``KEY=start:stop:count`` (``numpy.linspace``), ``KEY=a,b,c`` (a list) or
``KEY=log:start:stop:count`` (``numpy.geomspace``, both ends > 0). ``KEY`` is a dotted scenario
key (those of :func:`wmrctl.scenario.with_overrides`), or one element of an array-valued key
named by its component or index: ``disturbance.amplitude[x]``, ``simulation.initial_pose[2]``
(components from :func:`wmrctl.engines.batch.components`). Every grid value is validated like a
scenario file before any run (a bad value is a one-line :class:`~wmrctl.scenario.ScenarioError`
naming the key).

With ``seeds`` = N > 1, every grid point is run N times on the cases that
:func:`wmrctl.analysis.montecarlo.sample_cases` draws from the scenario's ``[montecarlo]`` ranges
(seed ``[montecarlo] seed``) for the keys that are not on a grid: the same N cases at every grid
point (common random numbers, so that neighbouring cells differ by the grid values only). With
N = 0 or 1 nothing is sampled: each grid point is the scenario with the grid values.

Keys the batch engine can vary per run (:func:`wmrctl.engines.batch.batch_keys`) are the cases
of one batch; the others (``simulation.dt``, ``simulation.duration``, the reference, ...) are
*structural*: the grid is split into one batch per combination of their values, each run on
``with_overrides(scenario, those values)``. Run ``seed`` of a grid point is
:func:`wmrctl.engines.batch.case_scenario` of its batch, reproducible with
:func:`wmrctl.simulate`.

Metrics (:data:`METRICS`, chosen with ``metrics=``): every column of the batch engine's
``metrics.csv`` (:data:`wmrctl.core.metrics.COLUMNS`), the steady-state RMS position error
``rmse_ss_pos`` = ``hypot(rmse_ss_err_x, rmse_ss_err_y)`` [m] (the RMS of ‖p_r − p‖ over the
final ``[metrics] steady_fraction`` of the run, as :mod:`wmrctl.analysis.tuning` names it), and
``diverged``, the fraction of a cell's runs that diverged. Default: :data:`DEFAULT_METRICS`.

The result is a :class:`Sweep` (its ``points`` and ``summary`` tables); this module neither draws
nor writes. :mod:`wmrctl.reporting.sweep` draws its maps, prints it and writes its files
(:func:`wmrctl.reporting.sweep.write_sweep`): ``points.csv`` (one row per controller × grid point ×
seed: ``controller``, the grid values, ``seed``, ``status``, every metric of ``metrics.csv`` and
``rmse_ss_pos``), ``summary.csv`` (per controller and grid point: ``runs``, ``diverged``,
``diverged_fraction`` and, for every chosen metric, its ``_mean``, ``_p95`` and ``_worst`` (largest)
over the runs that did not diverge, empty where every run diverged), ``map_<metric>.png`` (one
figure per chosen metric: :func:`wmrctl.reporting.sweep.map_figure`) and ``scenario.toml``. The
files depend on the inputs only, not on the executor.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core.metrics import COLUMNS as METRIC_COLUMNS
from ..engines import budget
from ..engines.batch import batch_keys, components, run_batches
from ..scenario import ScenarioError, with_overrides
from .montecarlo import percentile, sample_cases, study_controllers

__all__ = [
    "COUNT_COLUMNS",
    "DEFAULT_METRICS",
    "DERIVED_METRICS",
    "METRICS",
    "STATISTICS",
    "Grid",
    "Sweep",
    "check_grids",
    "check_metrics",
    "estimate",
    "labels_of",
    "n_points",
    "parse_grid",
    "run_sweep",
    "summary_table",
    "total_run_samples",
]

#: Metrics computed here from the batch engine's columns: name -> (description, unit).
DERIVED_METRICS = {
    "rmse_ss_pos": ("steady-state RMS position error ‖p_r − p‖", "m"),
    "diverged": ("diverged fraction of the runs", "-"),
}

#: Every metric a sweep can map: the batch engine's ``metrics.csv`` columns and the derived ones.
METRICS = (*METRIC_COLUMNS, *DERIVED_METRICS)

#: The metrics of ``wmrctl sweep`` without ``--metric``.
DEFAULT_METRICS = ("rmse_ss_pos", "diverged")

#: Columns of ``summary.csv`` after ``controller`` and the grid values, before the statistics.
COUNT_COLUMNS = ("runs", "diverged", "diverged_fraction")

#: Statistics of each chosen metric in ``summary.csv`` (``<metric>_<statistic>``), over the runs
#: of a cell that did not diverge. Every metric is an error, a time or an effort: larger is worse.
STATISTICS = ("mean", "p95", "worst")

_SOURCE = "--grid"
#: Memory of one grid value: in the parsed array, the Grid's tuple and the duplicate check.
_BYTES_PER_VALUE = 100
#: Above this many batches (combinations of the structural values) the samples per batch are
#: bounded, not counted batch by batch (each count validates a scenario).
_COUNTED_BATCHES = 2000
_KEY = re.compile(r"^([A-Za-z_][\w]*\.[A-Za-z_]\w*)(?:\[([^\]]+)\])?$")


@dataclass(frozen=True)
class Grid:
    """One axis of a sweep.

    Attributes
    ----------
    key : str
        The dotted scenario key (``disturbance.amplitude``).
    element : int or None
        The element of an array-valued key on the grid, or None for the whole key.
    label : str
        The key as given, with the element's component name (``disturbance.amplitude[x]``); the
        column name in the CSV files.
    values : tuple of float
    log : bool
        Given as ``log:start:stop:count`` (the maps draw its axis logarithmic).
    """

    key: str
    element: int | None
    label: str
    values: tuple
    log: bool = False


def _number(text, key):
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(f"expected a number, got {text!r}", source=_SOURCE, key=key) from None
    if not np.isfinite(value):
        raise ScenarioError(f"expected a finite number, got {text!r}", source=_SOURCE, key=key)
    return value


def _count(text, key):
    try:
        n = int(text)
    except ValueError:
        raise ScenarioError(
            f"count: expected an integer, got {text!r}", source=_SOURCE, key=key
        ) from None
    if n < 1:
        raise ScenarioError(f"count: must be >= 1, got {n}", source=_SOURCE, key=key)
    try:
        # The values alone (an array, a tuple of floats, a set): refused before they exist.
        budget.check(budget.Estimate(f"{n} values", 0, _BYTES_PER_VALUE * n))
    except budget.BudgetError as exc:
        raise ScenarioError(f"count: {exc}", source=_SOURCE, key=key) from None
    return n


def parse_grid(text: str) -> Grid:
    """Parse ``KEY=start:stop:count``, ``KEY=a,b,c`` or ``KEY=log:start:stop:count``.

    Parameters
    ----------
    text : str

    Returns
    -------
    Grid
        Values in the order given (a list is kept as written, duplicates refused).

    Raises
    ------
    ScenarioError
        One line naming the key for a malformed spec (the values are checked against the
        scenario by :func:`check_grids`).
    """
    key, sep, spec = str(text).partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise ScenarioError(
            f"expected KEY=start:stop:count, KEY=a,b,c or KEY=log:start:stop:count, got {text!r}",
            source=_SOURCE,
        )
    match = _KEY.match(key)
    if match is None:
        raise ScenarioError(
            "expected a dotted key such as plant.uncertainty or disturbance.amplitude[x]",
            source=_SOURCE,
            key=key,
        )
    base, item = match.groups()
    element, label = None, base
    if item is not None:
        names = components(base)
        if item.isdigit():
            element = int(item)
            label = f"{base}[{names[element]}]" if element < len(names) else f"{base}[{element}]"
        elif item in names:
            element, label = names.index(item), f"{base}[{item}]"
        else:
            known = ", ".join(names) if names else "an index 0, 1, ..."
            raise ScenarioError(f"unknown element {item!r} (use {known})", source=_SOURCE, key=key)
    parts = spec.split(":")
    log = False
    if parts[0] == "log":
        if len(parts) != 4:
            raise ScenarioError(
                f"expected log:start:stop:count, got {spec!r}", source=_SOURCE, key=key
            )
        a, b = _number(parts[1], key), _number(parts[2], key)
        if a <= 0 or b <= 0:
            raise ScenarioError("log: start and stop must be > 0", source=_SOURCE, key=key)
        values = np.geomspace(a, b, _count(parts[3], key))
        log = True
    elif len(parts) == 3:
        a, b = _number(parts[0], key), _number(parts[1], key)
        values = np.linspace(a, b, _count(parts[2], key))
    elif len(parts) == 1:
        values = np.array([_number(v.strip(), key) for v in spec.split(",")])
    else:
        raise ScenarioError(
            f"expected start:stop:count, a,b,c or log:start:stop:count, got {spec!r}",
            source=_SOURCE,
            key=key,
        )
    values = tuple(float(v) for v in values)
    if len(set(values)) != len(values):
        raise ScenarioError(f"repeated value in {spec!r}", source=_SOURCE, key=key)
    return Grid(base, element, label, values, log)


def _current(scenario, key):
    section, _, name = key.partition(".")
    try:
        return getattr(getattr(scenario, section), name)
    except AttributeError:
        raise ScenarioError("not a key of this scenario", source=_SOURCE, key=key) from None


def _setting(scenario, grid, value):
    """The value of ``grid.key`` with the grid's ``value`` (in its element, for an element)."""
    if grid.element is None:
        return value
    current = _current(scenario, grid.key)
    try:
        out = [float(v) for v in current]
        out[grid.element] = value
    except (TypeError, IndexError):
        raise ScenarioError(
            f"has no element {grid.element} (value {current!r})", source=_SOURCE, key=grid.label
        ) from None
    return out


def check_grids(scenario, grids, controllers=None):
    """Check that the grids can be swept on ``scenario``.

    Two or three grids on different keys (an array key may have several of its elements on
    grids, not the whole key as well), every value valid for the scenario.

    Raises
    ------
    ScenarioError
        One line naming the key.
    """
    if not 2 <= len(grids) <= 3:
        raise ScenarioError(f"a sweep needs two or three grids, got {len(grids)}", source=_SOURCE)
    seen = {}
    for g in grids:
        if (
            (g.key, g.element) in seen
            or (g.key, None) in seen
            or (g.element is None and any(k == g.key for k, _ in seen))
        ):
            raise ScenarioError("on two grids", source=_SOURCE, key=g.label)
        seen[(g.key, g.element)] = g
    for g in grids:
        for v in g.values:
            with_overrides(
                scenario, {g.key: _setting(scenario, g, v)}, source=f"{_SOURCE} {g.label}"
            )


@dataclass
class Sweep:
    """A finished sweep: what :func:`run_sweep` computes, drawn nothing and written nowhere
    (:mod:`wmrctl.reporting.sweep` draws its maps, prints and writes it).

    Attributes
    ----------
    scenario : Scenario
        The base scenario.
    grids : tuple of Grid
    controllers : tuple of str
    seeds : int
        Runs per grid point (1 when nothing was sampled).
    sampled : tuple of str
        The keys sampled from ``[montecarlo]`` per seed (empty when ``seeds`` <= 1).
    batches : int
        Number of batches (one per combination of the structural grid values).
    metrics : tuple of str
        The chosen metrics (names of :data:`METRICS`).
    points : pandas.DataFrame
        ``points.csv``.
    summary : pandas.DataFrame
        ``summary.csv``.
    wall_time : float
        Seconds of simulation (in no file).
    messages : dict
        ``{controller: {status: why}}`` for the statuses other than ``ok``: the first batch's
        reason, prefixed with that batch's structural grid values.
    """

    scenario: object
    grids: tuple
    controllers: tuple
    seeds: int
    sampled: tuple
    batches: int
    metrics: tuple
    points: pd.DataFrame
    summary: pd.DataFrame
    wall_time: float
    messages: dict = dataclasses.field(default_factory=dict)

    @property
    def status_counts(self) -> dict:
        """``{controller: {status: runs}}`` for the statuses other than ``ok``."""
        r = self.points
        out = {}
        for c in self.controllers:
            values, n = np.unique(r.loc[r.controller == c, "status"].astype(str),
                                  return_counts=True)  # fmt: skip
            out[c] = {str(v): int(k) for v, k in zip(values, n, strict=True) if v != "ok"}
        return out

    @property
    def n_diverged(self) -> dict:
        """Diverged runs per controller."""
        r = self.points
        return {
            c: int(((r.controller == c) & (r.status == "diverged")).sum()) for c in self.controllers
        }


def check_metrics(metrics=None) -> tuple:
    """The chosen metrics, checked: names of :data:`METRICS`, each once.

    Parameters
    ----------
    metrics : sequence of str, or str, optional
        Names, or one comma list; default :data:`DEFAULT_METRICS`.

    Raises
    ------
    ScenarioError
        One line (``--metric: ...``) naming the unknown metric and listing the valid ones.
    """
    if metrics is None:
        return DEFAULT_METRICS
    if isinstance(metrics, str):
        metrics = [metrics]
    names = [m.strip() for text in metrics for m in str(text).split(",") if m.strip()]
    if not names:
        raise ScenarioError("no metric given", source="--metric")
    for m in names:
        if m not in METRICS:
            raise ScenarioError(
                f"unknown metric {m!r}; valid: {', '.join(METRICS)}", source="--metric"
            )
    if len(set(names)) != len(names):
        raise ScenarioError(f"a metric listed twice in {', '.join(names)}", source="--metric")
    return tuple(names)


def run_sweep(
    scenario, grids, *, controllers=None, seeds=0, metrics=None, execution=None, checks=True,
    kernel="numpy",
):  # fmt: skip
    """Run every controller on every grid point (× seeds).

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    grids : sequence of Grid or str
        Two or three grids (strings are parsed with :func:`parse_grid`).
    controllers : sequence of str, or str, optional
        Registered names or a comma list / ``"all"``; default the paper's pair.
    seeds : int
        Runs per grid point on cases sampled from ``[montecarlo]``; 0 or 1: none sampled.
    metrics : sequence of str, optional
        The metrics of ``summary.csv`` and of the maps (:func:`check_metrics`); default
        :data:`DEFAULT_METRICS`. ``points.csv`` holds every metric whatever is chosen.
    execution : wmrctl.engines.execution.Execution, optional
    checks : bool, optional
        As for :func:`wmrctl.engines.batch.run_batches` (``execution.progress`` counts run-samples;
        ``checks``: every run's status is the one ``wmrctl.simulate`` gives it).
    kernel : {"numpy", "auto", "numba"}, optional
        The loop of the runs, as for :func:`wmrctl.engines.batch.run_batches` (default NumPy).

    Returns
    -------
    Sweep

    Raises
    ------
    ScenarioError
        For a bad grid, grid value or metric.
    wmrctl.registry.UnknownControllerError
        For an unknown controller.
    """
    grids = tuple(parse_grid(g) if isinstance(g, str) else g for g in grids)
    controllers = study_controllers(controllers)
    metrics = check_metrics(metrics)
    seeds = int(seeds)
    if seeds < 0:
        raise ScenarioError(f"seeds: must be >= 0, got {seeds}", source="--seeds")
    check_grids(scenario, grids, controllers)
    per_run = set(batch_keys(controllers))
    structural = [i for i, g in enumerate(grids) if g.key not in per_run]
    varied = [i for i, g in enumerate(grids) if g.key in per_run]
    n_seeds = max(seeds, 1)
    sampled = {}
    if seeds > 1:
        sampled = sample_cases(scenario, runs=seeds)
        on_grid = {g.key for g in grids if g.element is None}
        sampled = {k: v for k, v in sampled.items() if k not in on_grid}
    points = list(itertools.product(*(g.values for g in grids)))
    groups = {}
    for p, point in enumerate(points):
        groups.setdefault(tuple(point[i] for i in structural), []).append(p)
    frames = []
    messages = {c: {} for c in controllers}
    start = time.perf_counter()
    for svalues, members in groups.items():
        base = scenario
        if structural:
            overrides = {}
            for i, v in zip(structural, svalues, strict=True):
                g = grids[i]
                overrides[g.key] = _setting(_with(overrides, scenario), g, v)
            base = with_overrides(scenario, overrides, source=_SOURCE)
        cases = {k: np.repeat(v[None], len(members), axis=0).reshape(-1, *v.shape[1:])
                 for k, v in sampled.items()}  # fmt: skip
        # Point-major, seed-minor: run r is point members[r // n_seeds], seed r % n_seeds.
        for i in varied:
            g = grids[i]
            col = np.repeat([points[p][i] for p in members], n_seeds)
            if g.element is None:
                cases[g.key] = col
                continue
            if g.key not in cases:
                row = np.asarray(_current(base, g.key), dtype=float)
                cases[g.key] = np.repeat(row[None], col.size, axis=0)
            cases[g.key] = cases[g.key].copy()
            cases[g.key][:, g.element] = col
        n = len(members) * n_seeds
        results = run_batches(
            base, controllers, cases, n_runs=n, execution=execution, checks=checks, kernel=kernel,
        )  # fmt: skip
        head = pd.DataFrame({
            "point": np.repeat(members, n_seeds),
            "seed": np.tile(np.arange(n_seeds), len(members)),
        })  # fmt: skip
        for c in controllers:
            for status, why in results[c].messages.items():
                # The first batch's reason per status; its run number is the batch's own.
                where = "".join(
                    f"{label} = {v:g}, "
                    for label, v in zip(labels_of(grids, structural), svalues, strict=True)
                )
                messages[c].setdefault(status, where + why)
            body = results[c].metrics.reset_index(drop=True)
            frames.append(pd.concat([head.assign(controller=c), body], axis=1))
    wall = time.perf_counter() - start
    table = pd.concat(frames, ignore_index=True)
    order = {c: k for k, c in enumerate(controllers)}
    table = table.assign(_c=table["controller"].map(order))
    table = table.sort_values(["_c", "point", "seed"], kind="stable").reset_index(drop=True)
    for i, g in enumerate(grids):
        table[g.label] = [points[p][i] for p in table["point"]]
    labels = [g.label for g in grids]
    table["rmse_ss_pos"] = np.hypot(
        table["rmse_ss_err_x"].to_numpy(float), table["rmse_ss_err_y"].to_numpy(float)
    )
    columns = [*METRIC_COLUMNS, "rmse_ss_pos"]
    point_table = table[["controller", *labels, "seed", "status", *columns]]
    names = []
    for k in sampled:
        elements = [g.label[len(k) :] for g in grids if g.key == k]
        names.append(f"{k} (but {', '.join(elements)})" if elements else k)
    return Sweep(
        scenario, grids, controllers, n_seeds, tuple(names), len(groups), metrics, point_table,
        summary_table(point_table, labels, metrics), wall, messages,
    )  # fmt: skip


def labels_of(grids, indices):
    """The labels of ``grids[i]`` for i in ``indices``."""
    return [grids[i].label for i in indices]


def _with(overrides, scenario):
    return with_overrides(scenario, overrides, source=_SOURCE) if overrides else scenario


def summary_table(points: pd.DataFrame, labels, metrics=DEFAULT_METRICS) -> pd.DataFrame:
    """Per controller and grid point: :data:`COUNT_COLUMNS`, then for every chosen metric but
    ``diverged`` its :data:`STATISTICS` over the runs that did not diverge (NaN where all did).

    A diverged run has no metrics to average (they are NaN in ``points.csv``): it is counted,
    never folded into the statistics.
    """
    stats = [m for m in metrics if m != "diverged"]
    columns = ["controller", *labels, *COUNT_COLUMNS,
               *(f"{m}_{s}" for m in stats for s in STATISTICS)]  # fmt: skip
    rows = []
    for key, group in points.groupby(["controller", *labels], sort=False):
        ok = group[group["status"] != "diverged"]
        n, d = len(group), len(group) - len(ok)
        row = [*key, n, d, d / n]
        for m in stats:
            v = ok[m].to_numpy(float)
            if v.size == 0:
                row += [np.nan] * len(STATISTICS)
            else:
                row += [float(np.mean(v)), percentile(v, 95.0), float(np.max(v))]
        rows.append(row)
    return pd.DataFrame(rows, columns=columns)


def n_points(grids) -> int:
    """Grid points of a sweep (the product of the grids' lengths, as an exact integer)."""
    return math.prod(len(g.values) for g in grids)


def estimate(scenario, grids, controllers, seeds, workers=1):
    """The :class:`wmrctl.engines.budget.Estimate` of a sweep, before any point exists.

    Every run of every point is counted as one batch (true without a structural grid; an
    upper bound of memory with one), its samples those of :func:`total_run_samples`.
    """
    runs = n_points(grids) * max(int(seeds), 1)
    steps = total_run_samples(scenario, grids, controllers, seeds)
    samples = steps / max(1, runs * len(controllers))
    what = (f"sweep: {len(controllers)} controllers x {n_points(grids)} points x "
            f"{max(int(seeds), 1)} seeds x {samples:.0f} samples")  # fmt: skip
    return budget.batch_estimate(what, runs, samples, len(controllers), workers)


def total_run_samples(scenario, grids, controllers, seeds) -> int:
    """Run-samples of a sweep (the total of its ``progress`` calls): per batch, the runs × its
    scenario's samples, times the controllers.

    With more than ``_COUNTED_BATCHES`` structural combinations, an upper bound: every batch
    at the largest duration over the smallest dt on the grids.
    """
    per_run = set(batch_keys(controllers))
    structural = [g for g in grids if g.key not in per_run]
    n_varied = math.prod(len(g.values) for g in grids if g.key in per_run)
    combos = math.prod(len(g.values) for g in structural)
    if combos > _COUNTED_BATCHES:
        sim = scenario.simulation
        on = {g.key: g.values for g in structural}
        dt = min([sim.dt, *on.get("simulation.dt", ())])
        duration = max([sim.duration, *on.get("simulation.duration", ())])
        samples = int(duration / dt) + 2
        return combos * samples * n_varied * max(seeds, 1) * len(controllers)
    total = 0
    for svalues in itertools.product(*(g.values for g in structural)):
        overrides = {}
        for g, v in zip(structural, svalues, strict=True):
            overrides[g.key] = _setting(_with(overrides, scenario), g, v)
        total += _with(overrides, scenario).n_samples * n_varied * max(seeds, 1)
    return total * len(controllers)
