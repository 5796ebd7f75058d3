"""Scenario files: TOML in (validated), commented TOML out, and dotted-key overrides."""

from __future__ import annotations

import dataclasses
import importlib.resources
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .model import STATIC_SECTIONS, ControllerCatalogue, Scenario, Sections, _SectionSpec
from .schema import ScenarioError, _choices, _got, _toml_value
from .suggest import suggest

_BUILTIN_FILE = "paper.toml"


def _section_keys(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _build_section(name: str, spec: _SectionSpec, table: Any) -> Any:
    if not isinstance(table, Mapping):
        raise ScenarioError(f"expected a table [{name}], {_got(table)}", key=name)
    table = dict(table)
    cls = spec.cls
    if spec.kinds is not None:
        kind = table.setdefault("kind", spec.default_kind)
        if not isinstance(kind, str):
            raise ScenarioError(f"expected a string, {_got(kind)}", section=name, key="kind")
        if kind not in spec.kinds:
            raise ScenarioError(
                f"unknown kind {kind!r} (expected one of: {', '.join(sorted(spec.kinds))})"
                f"{suggest(kind, spec.kinds)}",
                section=name,
                key="kind",
            )
        cls = spec.kinds[kind]
    keys = _section_keys(cls)
    for k in table:
        if k not in keys:
            listed = ", ".join(keys)
            if spec.kinds is not None:
                problem = f"not a key of kind {table['kind']!r} (keys: {listed})"
            else:
                problem = f"unknown key (keys: {listed})"
            problem += suggest(k, keys)
            raise ScenarioError(problem, section=name, key=str(k))
    try:
        return cls(**table)
    except ScenarioError as err:
        raise err.located(None, name) from None


def _default_name(source: str) -> str:
    stem = Path(source).stem if not source.startswith("<") else ""
    return stem or "unnamed"


def _catalogue(controllers: Any) -> ControllerCatalogue:
    if isinstance(controllers, ControllerCatalogue):
        return controllers
    if isinstance(controllers, Mapping):
        return ControllerCatalogue(controllers)
    raise TypeError(
        "controllers: expected a ControllerCatalogue or a mapping section -> section class, "
        f"got {type(controllers).__name__}"
    )


def scenario_from_dict(
    data: Mapping[str, Any], source: str = "<dict>", *, controllers: Any
) -> Scenario:
    """Build and validate a scenario from the nested dict of a parsed TOML file.

    Parameters
    ----------
    data : mapping
        ``{"name": ..., "simulation": {...}, "reference": {"kind": ..., ...}, ...}``. Every entry
        is optional; a missing `name` becomes the stem of `source` (``"x.toml"`` -> ``"x"``), or
        ``"unnamed"``.
    source : str
        Where the data came from, used in error messages.
    controllers : ControllerCatalogue or mapping
        The controllers whose sections the scenario has (section name -> section class); the
        registered controllers' with :func:`wmrctl.controllers.scenarios.scenario_from_dict`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        On any unknown section or key, wrong type or out-of-domain value.
    """
    catalogue = _catalogue(controllers)
    known = Sections(catalogue)
    try:
        if not isinstance(data, Mapping):
            raise ScenarioError(f"expected a table at the top level, {_got(data)}")
        for k, v in data.items():
            if k != "name" and k not in known:
                expected = ", ".join(known)
                if isinstance(v, Mapping):
                    # A controller's section exists only once its plug-in is loaded.
                    hint = suggest(k, known) or (
                        "; a plug-in controller may define it: load it with --plugin FILE.py"
                    )
                    raise ScenarioError(
                        f"unknown section [{k}] (expected one of: {expected}){hint}"
                    )
                raise ScenarioError(
                    f"unknown top-level key (expected 'name' or a section: {expected})", key=str(k)
                )
        sections = {
            name: _build_section(name, spec, data[name])
            for name, spec in known.items()
            if name in data
        }
        own = {k: v for k, v in sections.items() if k in STATIC_SECTIONS}
        gains = {k: v for k, v in sections.items() if k not in STATIC_SECTIONS}
        name = data.get("name", _default_name(source))
        return Scenario(name=name, gains=gains, controllers=catalogue, **own)
    except ScenarioError as err:
        raise err.located(source) from None


def parse_scenario(text: str, source: str = "<string>", *, controllers: Any) -> Scenario:
    """Parse and validate a scenario from TOML text.

    Parameters
    ----------
    text : str
        TOML document.
    source : str
        Name used in error messages (normally the file name).
    controllers : ControllerCatalogue or mapping
        The controllers whose sections the scenario has (:func:`scenario_from_dict`).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the text is not TOML or the scenario is invalid.
    """
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"invalid TOML: {err}", source=source) from None
    except RecursionError:
        # tomllib parses nested arrays and inline tables recursively.
        raise ScenarioError("invalid TOML: values nested too deeply", source=source) from None
    return scenario_from_dict(data, source, controllers=controllers)


def load_scenario(path: str | Path | None = None, *, controllers: Any) -> Scenario:
    """Load a scenario file, or the built-in paper scenario.

    Parameters
    ----------
    path : str or path-like, optional
        TOML file. When omitted, ``wmrctl/data/paper.toml`` (the paper's lemniscate scenario).
    controllers : ControllerCatalogue or mapping
        The controllers whose sections the scenario has (:func:`scenario_from_dict`); the
        registered controllers' with :func:`wmrctl.load_scenario`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not TOML, or is invalid. The message names the file as
        given (``"paper.toml"`` for the built-in one).
    """
    if path is None:
        resource = importlib.resources.files("wmrctl") / "data" / _BUILTIN_FILE
        source, reader = _BUILTIN_FILE, resource.read_bytes
    else:
        source, reader = str(path), Path(path).read_bytes
    try:
        raw = reader()
    except OSError as err:
        raise ScenarioError(f"cannot read file: {err.strerror or err}", source=source) from None
    try:
        # tomllib requires UTF-8; decoding here gives a clearer message than its own.
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"invalid TOML: not UTF-8 ({err.reason})", source=source) from None
    return parse_scenario(text, source, controllers=controllers)


# --------------------------------------------------------------------------------------------------
# Writing


def _section_to_dict(obj: Any) -> dict[str, Any]:
    return {
        f.name: getattr(obj, f.name)
        for f in dataclasses.fields(obj)
        if getattr(obj, f.name) is not None
    }


#: Sections newer than the committed results: written only when not at their defaults, so that
#: the scenario files written beside results stay byte for byte what they were.
OMITTED_AT_DEFAULT = ("actuator",)

#: Keys of that kind in older sections: ``(section, key)`` left out, not commented out, when
#: not set.
OMITTED_UNSET = frozenset(
    ("montecarlo", f"actuator_{name}_{end}")
    for name in ("time_constant", "rate_limit")
    for end in ("min", "max")
)


def _written(scenario: Scenario) -> list[str]:
    """The sections :func:`scenario_to_dict` and :func:`scenario_to_toml` write, in order."""
    out = []
    for name, spec in scenario.sections.items():
        if name in OMITTED_AT_DEFAULT and getattr(scenario, name) == spec.cls():
            continue
        out.append(name)
    return out


def scenario_to_dict(scenario: Scenario) -> dict[str, Any]:
    """Nested dict of a scenario, as :func:`scenario_from_dict` takes it (None values left out).

    Tuples stay tuples; the dict is a fresh copy that the caller may modify.
    """
    out: dict[str, Any] = {"name": scenario.name}
    for name in _written(scenario):
        out[name] = _section_to_dict(getattr(scenario, name))
    return out


def _comment(f: dataclasses.Field, kinds: Mapping[str, type] | None) -> str:
    meta = f.metadata
    text = meta.get("doc", "")
    if f.name == "kind" and kinds is not None:
        text = f"{text}: {' | '.join(kinds)}"
    constraints = [c.text for c in meta.get("checks", ())]
    choices = _choices(meta)
    if choices:
        constraints.append(" | ".join(choices))
    if constraints:
        text = f"{text} ({', '.join(constraints)})"
    unit = meta.get("unit", "")
    return f"{unit} / {text}" if unit else text


def _first_line(cls: type) -> str:
    return (cls.__doc__ or "").strip().splitlines()[0]


#: First line of a scenario written beside a run's results (the run's own scenario).
AS_RUN_HEADER = "# wmrctl scenario (as run). Units and meanings in the comments."


def scenario_to_toml(scenario: Scenario, header: str = AS_RUN_HEADER) -> str:
    """Write a scenario as commented TOML, every key filled in (None values are left out).

    ``parse_scenario(scenario_to_toml(s)) == s`` holds exactly: floats are written with `repr`.

    Parameters
    ----------
    scenario : Scenario
    header : str, optional
        The first line, a TOML comment (default :data:`AS_RUN_HEADER`: "as run" is true of the
        files written beside results; ``wmrctl scenario`` prints a scenario nothing has run yet).

    Returns
    -------
    str
        TOML text, with a ``# unit / meaning`` comment on each key.
    """
    lines = [
        header,
        f"name = {_toml_value(scenario.name)}  # scenario name",
    ]
    sections = scenario.sections
    for name in _written(scenario):
        spec = sections[name]
        obj = getattr(scenario, name)
        lines += ["", f"# {_first_line(type(obj))}", f"[{name}]"]
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            comment = _comment(f, spec.kinds)
            if value is None and (name, f.name) in OMITTED_UNSET:
                continue
            if value is None:
                # Commented out, with its unit and meaning, so that setting it is one edit.
                lines.append(f"# {f.name} = (not set)  # {comment}")
                continue
            text = _toml_value(value)
            if len(text) > 70 and isinstance(value, tuple):
                # Long arrays (waypoints) one element per line, to stay readable and diffable.
                lines.append(f"{f.name} = [  # {comment}")
                lines += [f"    {_toml_value(v)}," for v in value]
                lines.append("]")
            else:
                lines.append(f"{f.name} = {text}  # {comment}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------------
# Overrides


def _section_key(dotted, sections) -> bool:
    """Whether ``dotted`` is a ``<section>.<key>`` override of a known section."""
    parts = str(dotted).split(".")
    return len(parts) == 2 and parts[0] in sections


def _set_key(tables, name, k, value) -> None:
    """Set ``tables[name][k]``: None removes the key, a new ``kind`` starts the table afresh."""
    if k == "kind" and tables[name].get("kind") != value:
        tables[name] = {}
    if value is None:
        tables[name].pop(k, None)
    else:
        tables[name][k] = value


def _with_keys(scenario: Scenario, ordered, source: str) -> Scenario:
    """:func:`with_overrides` of ``<section>.<key>`` overrides only: the same result, but only
    the sections they touch are rebuilt and validated (the others are immutable and already
    valid). A batch validates every run's scenario this way, so its cost is per run."""
    tables: dict[str, dict[str, Any]] = {}
    for dotted, value in ordered:
        name, k = str(dotted).split(".")
        if name not in tables:
            tables[name] = _section_to_dict(getattr(scenario, name))
        _set_key(tables, name, k, value)
    try:
        sections = scenario.sections
        built = {name: _build_section(name, sections[name], t) for name, t in tables.items()}
        own = {name: built.get(name, getattr(scenario, name)) for name in STATIC_SECTIONS}
        gains = {**scenario.gains, **{k: v for k, v in built.items() if k not in STATIC_SECTIONS}}
        # Scenario() repeats the checks across sections (e.g. [mujoco] timestep against dt).
        return Scenario(name=scenario.name, gains=gains, controllers=scenario.controllers, **own)
    except ScenarioError as err:
        raise err.located(source) from None


def with_overrides(
    scenario: Scenario, overrides: Mapping[str, Any], source: str = "<overrides>"
) -> Scenario:
    """Return a copy of `scenario` with some keys changed, validated like a file.

    Parameters
    ----------
    scenario : Scenario
        Starting point.
    overrides : mapping
        ``{"section.key": value}`` (e.g. ``{"fuzzy.kv": 2.0, "plant.uncertainty": 0.0}``),
        ``{"name": "..."}``, or ``{"section": {...}}`` to replace a whole section. A value of None
        removes the key (its default applies). Changing ``"<section>.kind"`` starts that section
        from the new kind's defaults, so keys of the old kind do not carry over.
    source : str
        Name used in error messages.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If a key is unknown or a value is invalid.
    """
    # Apply kind changes first so that the other keys of that section land on the new kind.
    ordered = sorted(overrides.items(), key=lambda kv: not str(kv[0]).endswith(".kind"))
    known = scenario.sections
    if all(_section_key(dotted, known) for dotted, _ in ordered):
        return _with_keys(scenario, ordered, source)
    data = scenario_to_dict(scenario)
    for dotted, value in ordered:
        parts = str(dotted).split(".")
        if len(parts) == 1:
            name = parts[0]
            if name != "name" and name in known and not isinstance(value, Mapping):
                raise ScenarioError(
                    f"expected a table [{name}], {_got(value)}", source=source, key=name
                )
            data[name] = dict(value) if isinstance(value, Mapping) else value
            continue
        if len(parts) != 2 or parts[0] not in known:
            expected = ", ".join(known)
            raise ScenarioError(
                f"override key must be 'name', '<section>' or '<section>.<key>' with a section "
                f"of: {expected}{suggest(parts[0], known)}",
                source=source,
                key=str(dotted),
            )
        name, k = parts
        data.setdefault(name, {})
        _set_key(data, name, k, value)
    return scenario_from_dict(data, source, controllers=scenario.controllers)
