"""The scenario schema machinery: typed, unit-documented keys, validated sections, one-line errors.

A section is a frozen dataclass deriving from :class:`Section` whose fields are made with
:func:`key`: each key carries a unit, a one-line description and its domain checks. Constructing
a section validates it (as reading a file does), and :class:`ScenarioError` names the file,
section and key of a problem in one line. The controllers declare their gains with the same
machinery (:mod:`wmrctl.controllers.spec`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Pair = tuple[float, float]
Triple = tuple[float, float, float]
Quad = tuple[float, float, float, float]

# --------------------------------------------------------------------------------------------------
# Errors


class ScenarioError(ValueError):
    """A scenario that cannot be read or is invalid.

    ``str(error)`` is one line, ``"<source>: [<section>] <key>: <problem>"``, with the parts that do
    not apply left out, e.g. ``"paper.toml: [simulation] dt: must be > 0, got -0.01"``.

    Parameters
    ----------
    problem : str
        What is wrong.
    source : str, optional
        The file (or ``"<string>"``, ``"<overrides>"``) the scenario came from.
    section : str, optional
        The TOML section, without brackets.
    key : str, optional
        The key inside the section (or at the top level when `section` is None).
    owner : str, optional
        The class name, used only when the error was raised by constructing a dataclass directly
        (no file, no section): the message then reads ``"Simulation.dt: ..."``.
    """

    def __init__(
        self,
        problem: str,
        *,
        source: str | None = None,
        section: str | None = None,
        key: str | None = None,
        owner: str | None = None,
    ) -> None:
        self.problem = problem
        self.source = source
        self.section = section
        self.key = key
        self.owner = owner
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.source is not None:
            where.append(f"{self.source}:")
        if self.section is not None:
            where.append(f"[{self.section}]")
            if self.key is not None:
                where.append(f"{self.key}:")
            else:
                where[-1] += ":"
        elif self.key is not None:
            where.append(f"{self.owner}.{self.key}:" if self.owner else f"{self.key}:")
        # One line always: TOML parser messages and string values may hold newlines.
        return " ".join([*where, self.problem]).replace("\r", " ").replace("\n", " ")

    def located(self, source: str | None, section: str | None = None) -> ScenarioError:
        """Return a copy that names `source` and `section` (where not already known)."""
        return ScenarioError(
            self.problem,
            source=self.source if self.source is not None else source,
            section=self.section if self.section is not None else section,
            key=self.key,
            owner=None if section is not None else self.owner,
        )


class NoDesignError(ScenarioError):
    """A controller has no design at these settings, e.g. no stabilising LQR gain at this dt.

    A finding about the settings (the sampled design model is not stabilisable there), not a
    failure of the code: the linearisation studies record it at that dt, and a run at the
    scenario's own dt is refused in one line like any other invalid scenario (it is a
    :class:`ScenarioError`). ``dt`` is the sample time [s] it was found at.
    """

    def __init__(self, message: str, dt: float = float("nan")) -> None:
        super().__init__(message)
        self.dt = float(dt)

    def __reduce__(self):
        # Through a worker process's pickle: the message and the dt, not the formatted text.
        return (type(self), (self.problem, self.dt))


# --------------------------------------------------------------------------------------------------
# Field schema: units, descriptions, domain checks


@dataclass(frozen=True)
class Check:
    """A domain constraint on a key's value: ``text`` is shown in errors and in TOML comments.

    Make one with :func:`gt`, :func:`ge`, :func:`le` or :func:`between` and give it to
    :func:`key`; it applies to the value, or to every element of an array key.
    """

    text: str
    ok: Callable[[Any], bool]


def gt(bound: float) -> Check:
    """The value must be ``> bound`` (e.g. a time constant that is divided by)."""
    return Check(f"> {bound:g}", lambda v: v > bound)


def ge(bound: float) -> Check:
    """The value must be ``>= bound`` (e.g. a gain that may be zero)."""
    return Check(f">= {bound:g}", lambda v: v >= bound)


def le(bound: float) -> Check:
    """The value must be ``<= bound``."""
    return Check(f"<= {bound:g}", lambda v: v <= bound)


def between(lo: float, hi: float) -> Check:
    """The value must lie in the closed interval ``[lo, hi]``."""
    return Check(f"within [{lo:g}, {hi:g}]", lambda v: lo <= v <= hi)


def _open(lo: float, hi: float) -> Check:
    return Check(f"in ({lo:g}, {hi:g})", lambda v: lo < v < hi)


def key(
    default: Any,
    unit: str = "",
    doc: str = "",
    *checks: Check,
    choices: Callable[[], tuple[str, ...]] | tuple[str, ...] | None = None,
    components: tuple[str, ...] | None = None,
    per_run: bool = True,
) -> Any:
    """Declare a scenario key: a dataclass field with its unit, description and checks.

    Parameters
    ----------
    default : object
        Default value (immutable: numbers, strings, tuples, None).
    unit : str
        Physical unit, e.g. ``"m/s"``; empty when dimensionless.
    doc : str
        One-line description, written as a TOML comment by :func:`scenario_to_toml`.
    *checks : Check
        Domain constraints (:func:`gt`, :func:`ge`, :func:`le`, :func:`between`), applied to
        the value (or to every element of a tuple).
    choices : tuple of str or callable, optional
        Allowed strings (a callable is evaluated at validation time, so that a registry such as
        :data:`PLANT_MODELS` can grow after this module is imported).
    components : tuple of str, optional
        Names of the elements of an array key (``("v", "w")``): they name its block parameters
        (``fuzzy_gamma_v``) and its table columns (``fuzzy.gamma[v]``).
    per_run : bool
        For a controller's numeric key: True (default) if it is a gain that may vary per run of
        a batch and be overridden per run; False for a structural setting that the controller's
        ``setup`` reads once (a table's resolution, a fuzzy set width).
    """
    meta = {"unit": unit, "doc": doc, "checks": checks, "choices": choices}
    meta.update(components=components, per_run=per_run)
    return field(default=default, metadata=meta)


def section(cls: type, *, kinds: Mapping[str, type] | None = None, default_kind: str = "") -> Any:
    """Declare a field of :class:`Scenario` that holds one TOML section.

    Parameters
    ----------
    cls : type
        The section's dataclass (for a kinded section, the class of `default_kind`).
    kinds : mapping of str to type, optional
        For sections with a ``kind`` key (reference, disturbance): kind name -> class.
    default_kind : str
        Kind used when the file leaves ``kind`` out.
    """
    meta = {"section": cls, "kinds": kinds, "default_kind": default_kind}
    return field(default_factory=cls, metadata=meta)


def _choices(meta: Mapping[str, Any]) -> tuple[str, ...] | None:
    choices = meta.get("choices")
    return choices() if callable(choices) else choices


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _type_name(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return "boolean"
    if isinstance(value, numbers.Integral):
        return "integer"
    if isinstance(value, numbers.Real):
        return "float"
    if isinstance(value, str):
        return "string"
    if isinstance(value, Mapping):
        return "table"
    if isinstance(value, list | tuple | np.ndarray):
        return "array"
    return type(value).__name__


def _show(value: Any) -> str:
    """Format a value for an error message: TOML-like, one line, bounded length."""
    try:
        text = _toml_value(value)
    except (TypeError, ValueError):
        text = repr(value)
    text = text.replace("\n", " ")
    return text if len(text) <= 80 else text[:77] + "..."


def _got(value: Any) -> str:
    return f"got {_type_name(value)} {_show(value)}"


def _coerce(value: Any, hint: Any) -> Any:
    """Convert `value` to the annotated type `hint`, or raise ScenarioError (no key set yet).

    Accepted: an integer for a float (converted, so that ``dt = 1`` equals ``dt = 1.0``); a list,
    tuple or 1-D array for a tuple of the right length. Rejected: a boolean where a number is
    expected (Python's bool is an int, TOML's is not), a string for a number, nan and inf.
    """
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is float:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            raise ScenarioError(f"expected a number, {_got(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(f"must be a finite number, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
            raise ScenarioError(f"expected an integer, {_got(value)}")
        return int(value)
    if hint is bool:
        if not isinstance(value, bool | np.bool_):
            raise ScenarioError(f"expected true or false, {_got(value)}")
        return bool(value)
    if hint is str:
        if not isinstance(value, str):
            raise ScenarioError(f"expected a string, {_got(value)}")
        return value
    if origin is Literal:
        if not isinstance(value, str) or value not in args:
            raise ScenarioError(f"must be {' or '.join(map(repr, args))}, {_got(value)}")
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (inner,) = (a for a in args if a is not type(None))
        return _coerce(value, inner)
    if origin is tuple:
        if not isinstance(value, list | tuple | np.ndarray) or (
            isinstance(value, np.ndarray) and value.ndim == 0
        ):
            raise ScenarioError(f"expected an array, {_got(value)}")
        items = list(value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce_item(v, args[0], i) for i, v in enumerate(items))
        if len(items) != len(args):
            raise ScenarioError(f"expected an array of {len(args)} numbers, got {len(items)}")
        return tuple(
            _coerce_item(v, a, i) for i, (v, a) in enumerate(zip(items, args, strict=True))
        )
    raise TypeError(f"scenario: unsupported field type {hint!r}")  # a bug in a dataclass


def _coerce_item(value: Any, hint: Any, index: int) -> Any:
    try:
        return _coerce(value, hint)
    except ScenarioError as err:
        raise ScenarioError(f"element {index}: {err.problem}") from None


def _leaves(value: Any) -> list[Any]:
    if isinstance(value, tuple):
        return [leaf for v in value for leaf in _leaves(v)]
    return [value]


class Section:
    """Base of every section dataclass: converts and validates the fields on construction.

    Constructing a section directly (``Simulation(dt=0.02)``) validates exactly as reading a file
    does, and so does :func:`dataclasses.replace`. Subclasses add cross-field checks in
    :meth:`_validate`.
    """

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            try:
                value = _coerce(getattr(self, f.name), hints[f.name])
                self._check_field(f, value)
            except ScenarioError as err:
                raise ScenarioError(err.problem, key=f.name, owner=type(self).__name__) from None
            # frozen: the converted value (float for int, tuple for list) replaces the given one.
            object.__setattr__(self, f.name, value)
        self._validate()

    @staticmethod
    def _check_field(f: dataclasses.Field, value: Any) -> None:
        if value is None:
            return
        choices = _choices(f.metadata)
        if choices is not None and value not in choices:
            raise ScenarioError(f"must be one of: {', '.join(choices)}, got {_show(value)}")
        for check in f.metadata.get("checks", ()):
            if not all(check.ok(v) for v in _leaves(value)):
                every = "every element " if isinstance(value, tuple) else ""
                raise ScenarioError(f"{every}must be {check.text}, got {_show(value)}")

    def _validate(self) -> None:
        """Cross-field checks; raise ``self._error(key, problem)``."""

    def _error(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(problem, key=key, owner=type(self).__name__)


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f"}
_TOML_ESCAPES["\r"] = "\\r"


def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        if ch in _TOML_ESCAPES:
            out.append(_TOML_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        # repr is the shortest string that reads back to the same float, and is valid TOML
        # ("1e-05", "60.0"); non-finite values never reach the emitter (validation rejects them).
        # float() first: repr(np.float64) is "np.float64(...)".
        return repr(float(value))
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")
