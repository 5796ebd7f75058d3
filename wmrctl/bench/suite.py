"""Benchmark suites: versioned data, a base scenario, a training family and held-out families.

A suite is one TOML file (the shipped ones are ``wmrctl/data/suites/<name>/suite.toml``)::

    [suite]                       # name, version, description
    [base.<section>] ...          # the scenario every family starts from
    [training]                    # description; its tables: the training scenario
    [family.<name>]               # description; its tables: a held-out scenario (file order)

A family's scenario is the ``[base]`` tables with the family's own tables merged in key by key;
a family table that sets ``kind`` (``[reference]``, ``[disturbance]``) replaces the base's table
as a whole (the keys of another kind would not apply). Its ``[montecarlo]`` gives the cases:
``runs``, ``seed`` and the ranges (:func:`wmrctl.analysis.montecarlo.sample_cases`); the
training family's are the tuning's training set. No held-out family may use the training seed.
A family on the MuJoCo plant (``[plant] model = "mujoco"``) needs the optional ``mujoco`` extra
(:attr:`Family.needs_mujoco`).

:func:`load_suite` reads a suite by name or path and validates every family like a scenario
file (and :func:`wmrctl.engines.checks.preflight`) before anything runs: a bad suite is one
:class:`SuiteError` line naming the file, the family and the key.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ..controllers.scenarios import scenario_from_dict
from ..scenario import ScenarioError

__all__ = [
    "DEFAULT_SUITE",
    "Family",
    "Suite",
    "SuiteError",
    "load_suite",
    "shipped_suites",
    "suite_file",
]

#: The suite ``wmrctl bench`` runs without ``--suite``.
DEFAULT_SUITE = "wmr-track-v1"

SUITES_DIR = Path(__file__).resolve().parents[1] / "data" / "suites"

_SUITE_KEYS = ("name", "version", "description")
_FAMILY_KEYS = ("description",)


class SuiteError(ValueError):
    """A suite that cannot be found, read or validated (one line)."""


@dataclass(frozen=True)
class Family:
    """One family of a suite: a scenario and its Monte Carlo cases.

    Attributes
    ----------
    name : str
        ``training`` or the name of its ``[family.<name>]`` table.
    description : str
    scenario : wmrctl.scenario.Scenario
        Validated; its ``[montecarlo]`` ``runs`` and ``seed`` give the cases.
    """

    name: str
    description: str
    scenario: object

    @property
    def runs(self) -> int:
        """Monte Carlo cases of the family."""
        return int(self.scenario.montecarlo.runs)

    @property
    def seed(self) -> int:
        """Monte Carlo seed of the family's cases."""
        return int(self.scenario.montecarlo.seed)

    @property
    def needs_mujoco(self) -> bool:
        """True for a family on the MuJoCo plant (the optional ``mujoco`` extra)."""
        return self.scenario.plant.model == "mujoco"


@dataclass(frozen=True)
class Suite:
    """A loaded, validated suite.

    Attributes
    ----------
    name, version, description : str
    training : Family
    families : tuple of Family
        The held-out families, in file order.
    text : str
        The suite file as read (written as ``suite.toml`` of a result).
    source : str
        Where it was read from (for messages; never written to a result).
    """

    name: str
    version: str
    description: str
    training: Family
    families: tuple
    text: str
    source: str

    def family(self, name) -> Family:
        """The family called ``name`` (``training`` included).

        Parameters
        ----------
        name : str
            ``training`` or the name of a ``[family.<name>]`` table.

        Returns
        -------
        Family
            The family of that name.

        Raises
        ------
        KeyError
            For a name the suite does not have.
        """
        for f in (self.training, *self.families):
            if f.name == name:
                return f
        raise KeyError(name)


def shipped_suites() -> tuple[str, ...]:
    """Names of the suites shipped in the package."""
    return tuple(sorted(p.parent.name for p in SUITES_DIR.glob("*/suite.toml")))


def suite_file(name_or_path) -> Path:
    """The file of a shipped suite's name, or the path given (a ``.toml`` or an existing file).

    Raises
    ------
    SuiteError
        For a name that is not shipped (listing the shipped ones).
    """
    text = str(name_or_path)
    path = Path(text)
    if text.endswith(".toml") or path.is_file() or "/" in text:
        return path
    if (SUITES_DIR / text / "suite.toml").is_file():
        return SUITES_DIR / text / "suite.toml"
    raise SuiteError(
        f"--suite: unknown suite {text!r} (shipped: {', '.join(shipped_suites())}; "
        "or give the path of a suite TOML file)"
    )


def _merge(base: Mapping, own: Mapping) -> dict:
    """``base`` tables with ``own``'s merged in (an own table with ``kind`` replaces)."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in base.items()}
    for k, v in own.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) and "kind" not in v:
            out[k] = {**out[k], **v}
        else:
            out[k] = dict(v) if isinstance(v, Mapping) else v
    return out


def _family(suite_name, name, table, base, source) -> Family:
    from ..engines.checks import preflight

    where = f"{source} [{'training' if name == 'training' else 'family.' + name}]"
    if not isinstance(table, Mapping):
        raise SuiteError(f"{where}: expected a table")
    description = table.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{where} description: expected a string")
    sections = {k: v for k, v in table.items() if k not in _FAMILY_KEYS}
    for k, v in sections.items():
        if not isinstance(v, Mapping):
            raise SuiteError(
                f"{where} {k}: unknown key (a family has a description and scenario tables)"
            )
    data = _merge(base, sections)
    data["name"] = f"{suite_name}-{name}"
    try:
        scenario = scenario_from_dict(data, source=where)
        preflight(scenario, source=where)
    except ScenarioError as exc:
        raise SuiteError(str(exc)) from None
    return Family(name, description, scenario)


def _string(table, key, where):
    value = table.get(key)
    if not isinstance(value, str) or not value.strip():
        raise SuiteError(f"{where} {key}: expected a non-empty string, got {value!r}")
    return value


def load_suite(name_or_path=DEFAULT_SUITE) -> Suite:
    """Read and validate a suite (every family) without running anything.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A shipped suite's name (:func:`shipped_suites`) or a suite TOML file.

    Returns
    -------
    Suite or wmrctl.bench.suite_v2.SuiteV2
        A :class:`Suite` for a format-1 file (no ``[suite] format``), a
        :class:`~wmrctl.bench.suite_v2.SuiteV2` for ``format = 2``.

    Raises
    ------
    SuiteError
        One line naming the file, the table and the key.
    """
    path = suite_file(name_or_path)
    source = str(name_or_path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SuiteError(f"--suite {source}: cannot read it: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise SuiteError(f"--suite {source}: not UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError(f"{source}: invalid TOML: {exc}") from None
    except RecursionError:
        raise SuiteError(f"{source}: invalid TOML: values nested too deeply") from None
    head = data.get("suite")
    if isinstance(head, Mapping) and "format" in head:
        fmt = head["format"]
        if isinstance(fmt, bool) or fmt not in (1, 2):
            raise SuiteError(f"{source} [suite] format: expected 1 or 2, got {fmt!r}")
        if fmt == 2:
            from .suite_v2 import load_suite_v2

            return load_suite_v2(data, text, source)
        raise SuiteError(f"{source} [suite] format: 1 is written by leaving the key out")
    known = ("suite", "base", "training", "family")
    for k in data:
        if k not in known:
            raise SuiteError(f"{source}: unknown table [{k}] (expected one of: {', '.join(known)})")
    for k in known:
        if not isinstance(data.get(k), Mapping):
            raise SuiteError(f"{source}: missing table [{k}]")
    head = data["suite"]
    for k in head:
        if k not in _SUITE_KEYS:
            raise SuiteError(
                f"{source} [suite] {k}: unknown key (expected one of: {', '.join(_SUITE_KEYS)})"
            )
    name = _string(head, "name", f"{source} [suite]")
    version = _string(head, "version", f"{source} [suite]")
    description = head.get("description", "")
    if not isinstance(description, str):
        raise SuiteError(f"{source} [suite] description: expected a string")
    base = data["base"]
    for k, v in base.items():
        if not isinstance(v, Mapping):
            raise SuiteError(f"{source} [base] {k}: expected a scenario table")
    training = _family(name, "training", data["training"], base, source)
    if not data["family"]:
        raise SuiteError(f"{source}: no held-out family ([family.<name>] tables)")
    families = []
    for fname, table in data["family"].items():
        if fname == "training":
            raise SuiteError(f"{source} [family.training]: the name 'training' is reserved")
        family = _family(name, fname, table, base, source)
        if family.seed == training.seed:
            raise SuiteError(
                f"{source} [family.{fname}.montecarlo] seed: {family.seed} is the training "
                "family's seed; held-out cases must differ from the training cases"
            )
        families.append(family)
    return Suite(name, version, description, training, tuple(families), text, source)
