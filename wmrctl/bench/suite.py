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

from .families import Family, SuiteError
from .families import family as _family
from .families import string as _string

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

#: The controllers of a format-1 suite's bench when ``--controllers`` is not given: the six that
#: wmr-track-v1 was published with (``reports/bench-v1``). Not "every registered controller":
#: each controller's overall score is relative to the best of each family, so a newly
#: registered one would move every other controller's v1 numbers (format 2 lists its own).
V1_CONTROLLERS = ("fuzzy", "backstepping", "linear", "pure_pursuit", "lqr", "integral_backstepping")

SUITES_DIR = Path(__file__).resolve().parents[1] / "data" / "suites"

_SUITE_KEYS = ("name", "version", "description")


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
