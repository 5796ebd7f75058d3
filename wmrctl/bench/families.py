"""The parts of a suite both formats share: its error, a family, and how a family is built.

:func:`family` validates one family's scenario (the base tables with the family's own merged in,
:func:`merge`) like a scenario file and :func:`wmrctl.engines.checks.preflight`; the format-1
reader (:mod:`wmrctl.bench.suite`) and the format-2 reader (:mod:`wmrctl.bench.suite_v2`) both
use it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..controllers.scenarios import scenario_from_dict
from ..scenario import ScenarioError

__all__ = ["Family", "SuiteError", "family", "merge", "string"]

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


def merge(base: Mapping, own: Mapping) -> dict:
    """``base`` tables with ``own``'s merged in (an own table with ``kind`` replaces)."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in base.items()}
    for k, v in own.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) and "kind" not in v:
            out[k] = {**out[k], **v}
        else:
            out[k] = dict(v) if isinstance(v, Mapping) else v
    return out


def family(suite_name, name, table, base, source) -> Family:
    """The family ``name`` of a suite: its table merged into ``base``, validated as a scenario."""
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
    data = merge(base, sections)
    data["name"] = f"{suite_name}-{name}"
    try:
        scenario = scenario_from_dict(data, source=where)
        preflight(scenario, source=where)
    except ScenarioError as exc:
        raise SuiteError(str(exc)) from None
    return Family(name, description, scenario)


def string(table, key, where):
    """``table[key]``, a non-empty string, or a one-line :class:`SuiteError` naming it."""
    value = table.get(key)
    if not isinstance(value, str) or not value.strip():
        raise SuiteError(f"{where} {key}: expected a non-empty string, got {value!r}")
    return value
