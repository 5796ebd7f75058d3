"""Benchmark suites of format 2 (``wmr-track-v2``): tracks, tuning seeds, objective, verdicts.

A format-2 suite is one TOML file, ``[suite] format = 2``::

    [suite]                          # name, version, format = 2, description
    [base.<section>] ...             # the scenario every family of every track starts from
    [tuning]                         # seeds (>= 1), population (int or "auto"), budget (cap)
    [tuning.convergence]             # keyword arguments of tuning v2's Convergence
    [objective]                      # kind = "v1" | "v2" and its weights
    [verdicts]                       # thresholds of the report's verdicts
    [controllers]                    # run = [...] (every one must be registered),
                                     # optional = [...] (run where registered)
    [controllers.<name>]             # budget, tunables, [bounds], structural keys
    [track.<track>]                  # description, headline = true|false
    [track.<track>.base.<section>]   # the track's own tables over [base]
    [track.<track>.training]         # the track's training family
    [track.<track>.family.<name>]    # a held-out family of the track

A family's scenario is ``[base]``, then the track's ``base`` tables, then the family's own
tables, merged as in a format-1 suite (:func:`wmrctl.bench.families.merge`: key by key, a table
with ``kind`` replaces). A controller's *structural* keys (every key of ``[controllers.<name>]``
but ``budget``, ``tunables`` and ``bounds``, e.g. pure pursuit's ``lookahead_mode``) are set in
its scenario section of every family, so that every controller runs as its table says on every
family of both tracks and its tuned file carries them. ``bounds`` gives
``{tunable: [lower, upper]}`` in the tunable's unit (:func:`wmrctl.analysis.tuning.tune`'s
``bounds``), ``tunables`` the names tuned (the others keep the suite's values).

:func:`load_suite_v2` validates every family like a scenario file before anything runs; a bad
suite is one :class:`~wmrctl.bench.families.SuiteError` line naming the table and the key. What a
suite needs that this wmrctl does not have (an unregistered controller of ``run``, a scenario
section or key unknown here) is one line naming it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from .families import Family, SuiteError
from .families import family as _family
from .families import merge as _merge
from .families import string as _string

__all__ = [
    "ControllerPlan",
    "SuiteV2",
    "Track",
    "TuningPlan",
    "Verdicts",
    "load_suite_v2",
]

#: Keys of ``[controllers.<name>]`` that are the procedure's, not the controller's section's.
PLAN_KEYS = ("budget", "tunables", "bounds")
_SUITE_KEYS = ("name", "version", "format", "description")
_TOP = ("suite", "base", "tuning", "objective", "verdicts", "controllers", "track")
_TUNING_KEYS = ("seeds", "population", "budget", "convergence")
_VERDICT_KEYS = ("steady_state_floor", "steady_state_zoh", "fair_exclude")
_TRACK_KEYS = ("description", "headline", "base", "training", "family")


@dataclass(frozen=True)
class TuningPlan:
    """The ``[tuning]`` table: the same for every controller unless its table overrides budget.

    Attributes
    ----------
    seeds : tuple of int
        Optimiser seeds; every controller is tuned once per seed on each track.
    population : int or str
        Candidates per generation, or ``"auto"`` (tuning v2: scales with the dimension).
    budget : int
        Cap on the candidate evaluations per tuning (per controller, per seed).
    convergence : dict
        Keyword arguments of tuning v2's ``Convergence`` (empty: no criterion, the
        budget alone stops the search).
    """

    seeds: tuple
    population: object
    budget: int
    convergence: dict = field(default_factory=dict)


@dataclass(frozen=True)
class ControllerPlan:
    """One controller's ``[controllers.<name>]`` table.

    Attributes
    ----------
    name : str
    budget : int or None
        Its own cap (None: ``[tuning] budget``).
    tunables : tuple of str or None
        The tunables searched (None: every declared one).
    bounds : dict
        ``{tunable: (lower, upper)}`` overrides, in the tunable's unit.
    structural : dict
        Keys set in its scenario section on every family.
    """

    name: str
    budget: int | None = None
    tunables: tuple | None = None
    bounds: dict = field(default_factory=dict)
    structural: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Verdicts:
    """The ``[verdicts]`` table: thresholds of the report's claims.

    Attributes
    ----------
    steady_state_floor : float
        [m] "Zero steady-state error" holds below the larger of this and (with
        ``steady_state_zoh``) the zero-order-hold lag bound ``v_r,max·dt/2`` of the family.
    steady_state_zoh : bool
    fair_exclude : tuple of str
        Families the fair comparison leaves out (named in its verdict; empty: none).
    """

    steady_state_floor: float = 1e-3
    steady_state_zoh: bool = True
    fair_exclude: tuple = ()


@dataclass(frozen=True)
class Track:
    """One track of a format-2 suite: a training family and held-out families.

    Attributes
    ----------
    name, description : str
    headline : bool
        The track the report's headline verdict is judged on.
    training : wmrctl.bench.families.Family
    families : tuple of wmrctl.bench.families.Family
    """

    name: str
    description: str
    headline: bool
    training: Family
    families: tuple

    def family(self, name) -> Family:
        """The family called ``name`` (``training`` included); KeyError if absent."""
        for f in (self.training, *self.families):
            if f.name == name:
                return f
        raise KeyError(name)


@dataclass(frozen=True)
class SuiteV2:
    """A loaded, validated format-2 suite.

    Attributes
    ----------
    name, version, description : str
    tracks : tuple of Track
        In file order.
    tuning : TuningPlan
    objective : dict
        The ``[objective]`` table (``kind`` and its weights).
    verdicts : Verdicts
    controllers : tuple of str
        ``[controllers] run`` and the registered ones of ``optional``, in that order.
    plans : dict of str -> ControllerPlan
        Every controller of ``controllers`` (an empty plan where it has no table).
    text, source : str
        The file as read, and where from (for messages).
    """

    name: str
    version: str
    description: str
    tracks: tuple
    tuning: TuningPlan
    objective: dict
    verdicts: Verdicts
    controllers: tuple
    plans: dict
    text: str
    source: str

    format = 2

    def track(self, name) -> Track:
        """The track called ``name``; KeyError if absent."""
        for t in self.tracks:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def headline(self) -> Track:
        """The headline track (``headline = true``, else the last)."""
        for t in self.tracks:
            if t.headline:
                return t
        return self.tracks[-1]

    def plan(self, controller) -> ControllerPlan:
        """The plan of ``controller`` (an empty one if the suite has no table for it)."""
        return self.plans.get(controller, ControllerPlan(controller))


def _int(value, where, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SuiteError(f"{where}: expected an integer >= {minimum}, got {value!r}")
    return value


def _keys(table, allowed, where):
    if not isinstance(table, Mapping):
        raise SuiteError(f"{where}: expected a table")
    for k in table:
        if k not in allowed:
            raise SuiteError(f"{where} {k}: unknown key (expected one of: {', '.join(allowed)})")


def _tuning(table, source) -> TuningPlan:
    where = f"{source} [tuning]"
    _keys(table, _TUNING_KEYS, where)
    seeds = table.get("seeds")
    if not isinstance(seeds, list) or not seeds:
        raise SuiteError(f"{where} seeds: expected a non-empty list of integers, got {seeds!r}")
    seeds = tuple(_int(s, f"{where} seeds", 0) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise SuiteError(f"{where} seeds: {list(seeds)} repeats a seed")
    population = table.get("population", 20)
    if population != "auto":
        population = _int(population, f"{where} population", 5)
    budget = _int(table.get("budget"), f"{where} budget", 5)
    conv = table.get("convergence", {})
    if not isinstance(conv, Mapping):
        raise SuiteError(f"{where} convergence: expected a table")
    return TuningPlan(seeds, population, budget, dict(conv))


def _verdicts(table, source) -> Verdicts:
    where = f"{source} [verdicts]"
    _keys(table, _VERDICT_KEYS, where)
    floor = table.get("steady_state_floor", 1e-3)
    if isinstance(floor, bool) or not isinstance(floor, (int, float)) or not floor > 0:
        raise SuiteError(f"{where} steady_state_floor: expected a length > 0 [m], got {floor!r}")
    zoh = table.get("steady_state_zoh", True)
    if not isinstance(zoh, bool):
        raise SuiteError(f"{where} steady_state_zoh: expected true or false, got {zoh!r}")
    exclude = table.get("fair_exclude", [])
    if not isinstance(exclude, list) or not all(isinstance(x, str) for x in exclude):
        raise SuiteError(f"{where} fair_exclude: expected a list of family names")
    return Verdicts(float(floor), zoh, tuple(exclude))


def _objective(table, source) -> dict:
    where = f"{source} [objective]"
    if not isinstance(table, Mapping):
        raise SuiteError(f"{where}: expected a table")
    kind = table.get("kind")
    if kind not in ("v1", "v2"):
        raise SuiteError(f'{where} kind: expected "v1" or "v2", got {kind!r}')
    for k, v in table.items():
        if k != "kind" and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise SuiteError(f"{where} {k}: expected a number (a weight), got {v!r}")
    return dict(table)


def _plan(name, table, source) -> ControllerPlan:
    where = f"{source} [controllers.{name}]"
    if not isinstance(table, Mapping):
        raise SuiteError(f"{where}: expected a table")
    budget = table.get("budget")
    if budget is not None:
        budget = _int(budget, f"{where} budget", 5)
    tunables = table.get("tunables")
    if tunables is not None:
        if (
            not isinstance(tunables, list)
            or not tunables
            or not all(isinstance(t, str) for t in tunables)
        ):
            raise SuiteError(f"{where} tunables: expected a non-empty list of tunable names")
        tunables = tuple(tunables)
    bounds = {}
    raw = table.get("bounds", {})
    if not isinstance(raw, Mapping):
        raise SuiteError(f"{where} bounds: expected a table {{tunable = [lower, upper]}}")
    for k, v in raw.items():
        ok = isinstance(v, list) and len(v) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v
        )  # fmt: skip
        if not ok or not v[0] < v[1]:
            raise SuiteError(f"{where} bounds {k}: expected [lower, upper] with lower < upper")
        bounds[k] = (float(v[0]), float(v[1]))
    structural = {k: v for k, v in table.items() if k not in PLAN_KEYS}
    return ControllerPlan(name, budget, tunables, bounds, structural)


def _check_tunables(plan, source):
    from ..registry import get_controller

    where = f"{source} [controllers.{plan.name}]"
    declared = {t.name: t for t in get_controller(plan.name).tunables}
    for k in (plan.tunables or ()) + tuple(plan.bounds):
        if k not in declared:
            raise SuiteError(
                f"{where}: {k!r} is not a tunable of {plan.name} (its tunables: "
                f"{', '.join(declared) or 'none'})"
            )
    for k, (lo, _hi) in plan.bounds.items():
        if declared[k].log and lo <= 0:
            raise SuiteError(f"{where} bounds {k}: a log-searched tunable needs lower > 0")


def _controllers(table, source):
    from ..registry import controller_names

    where = f"{source} [controllers]"
    if not isinstance(table, Mapping):
        raise SuiteError(f"{where}: expected a table")
    run = table.get("run")
    optional = table.get("optional", [])
    for key, value in (("run", run), ("optional", optional)):
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise SuiteError(f"{where} {key}: expected a list of controller names")
    if not run:
        raise SuiteError(f"{where} run: expected at least one controller")
    known = controller_names()
    missing = [c for c in run if c not in known]
    if missing:
        raise SuiteError(
            f"{where} run: {', '.join(repr(c) for c in missing)} not registered in this wmrctl "
            f"(registered: {', '.join(known)}); the suite needs them"
        )
    names = tuple(dict.fromkeys([*run, *(c for c in optional if c in known)]))
    plans = {}
    for k, v in table.items():
        if k in ("run", "optional"):
            continue
        if not isinstance(v, Mapping):
            raise SuiteError(f"{where} {k}: unknown key (expected run, optional, or a table)")
        if k not in names:
            if k in optional:
                continue  # an optional controller not registered here: its table is unused
            raise SuiteError(f"{source} [controllers.{k}]: {k!r} is not in run or optional")
        plans[k] = _plan(k, v, source)
        _check_tunables(plans[k], source)
    for c in names:
        plans.setdefault(c, _plan(c, {}, source))
    return names, plans


def _structural(plans) -> dict:
    """``{section: {key: value}}`` of every controller's structural keys."""
    from ..registry import get_controller

    out = {}
    for p in plans.values():
        if p.structural:
            out.setdefault(get_controller(p.name).section, {}).update(p.structural)
    return out


def _track(suite_name, name, table, base, structural, source) -> Track:
    where = f"{source} [track.{name}]"
    _keys(table, _TRACK_KEYS, where)
    description = table.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{where} description: expected a string")
    headline = table.get("headline", False)
    if not isinstance(headline, bool):
        raise SuiteError(f"{where} headline: expected true or false")
    own = table.get("base", {})
    if not isinstance(own, Mapping) or not all(isinstance(v, Mapping) for v in own.values()):
        raise SuiteError(f"{where}.base: expected scenario tables")
    merged = _merge(_merge(base, own), structural)
    prefix = f"{suite_name}-{name}"
    if not isinstance(table.get("training"), Mapping):
        raise SuiteError(f"{where}: missing table [track.{name}.training]")
    training = _family(prefix, "training", table["training"], merged, f"{source} track.{name}")
    fams = table.get("family", {})
    if not isinstance(fams, Mapping) or not fams:
        raise SuiteError(f"{where}: no held-out family ([track.{name}.family.<name>] tables)")
    families = []
    for fname, ftable in fams.items():
        if fname == "training":
            raise SuiteError(
                f"{source} [track.{name}.family.training]: the name 'training' is reserved"
            )
        family = _family(prefix, fname, ftable, merged, f"{source} track.{name}")
        if family.seed == training.seed:
            raise SuiteError(
                f"{source} [track.{name}.family.{fname}.montecarlo] seed: {family.seed} is the "
                "training "
                "family's seed; held-out cases must differ from the training cases"
            )
        families.append(family)
    return Track(name, description, headline, training, tuple(families))


def load_suite_v2(data, text, source) -> SuiteV2:
    """A format-2 suite from its parsed TOML (:func:`wmrctl.bench.suite.load_suite` calls it).

    Parameters
    ----------
    data : dict
        The parsed file.
    text, source : str
        The file as read, and where it was read from.

    Returns
    -------
    SuiteV2

    Raises
    ------
    wmrctl.bench.families.SuiteError
        One line naming the file, the table and the key.
    """
    for k in data:
        if k not in _TOP:
            raise SuiteError(f"{source}: unknown table [{k}] (expected one of: {', '.join(_TOP)})")
    for k in ("suite", "tuning", "objective", "controllers", "track"):
        if not isinstance(data.get(k), Mapping):
            raise SuiteError(f"{source}: missing table [{k}]")
    head = data["suite"]
    _keys(head, _SUITE_KEYS, f"{source} [suite]")
    name = _string(head, "name", f"{source} [suite]")
    version = _string(head, "version", f"{source} [suite]")
    description = head.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{source} [suite] description: expected a string")
    base = data.get("base", {})
    if not isinstance(base, Mapping) or not all(isinstance(v, Mapping) for v in base.values()):
        raise SuiteError(f"{source} [base]: expected scenario tables")
    tuning = _tuning(data["tuning"], source)
    objective = _objective(data["objective"], source)
    verdicts = _verdicts(data.get("verdicts", {}), source)
    controllers, plans = _controllers(data["controllers"], source)
    structural = _structural(plans)
    if not data["track"]:
        raise SuiteError(f"{source}: no track ([track.<name>] tables)")
    tracks = tuple(
        _track(name, t, table, base, structural, source) for t, table in data["track"].items()
    )
    if sum(t.headline for t in tracks) > 1:
        raise SuiteError(f"{source}: more than one track has headline = true")
    names = {f.name for t in tracks for f in t.families}
    unknown = [f for f in verdicts.fair_exclude if f not in names]
    if unknown:
        raise SuiteError(f"{source} [verdicts] fair_exclude: no family {unknown[0]!r}")
    return SuiteV2(
        name, version, description, tracks, tuning, objective, verdicts, controllers, plans,
        text, source,
    )  # fmt: skip
