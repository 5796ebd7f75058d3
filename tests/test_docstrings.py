"""The docstrings: every dotted ``wmrctl.`` name they and the manual cite exists, and the public
API's docstrings pass numpydoc's validator with the checks docs/conf.py sets.

The manual is built with ``nitpicky = True`` under ``-W`` (CI), which catches a broken
cross-reference in a role (``:func:`...```); these tests also catch a stale name written in
plain text or in a type (``results : list of wmrctl.simulate.SimulationResult``), and run
without Sphinx.
"""

import dataclasses
import importlib
import importlib.util
import inspect
import pkgutil
import re
import runpy
import sys
from pathlib import Path

import pytest

import wmrctl

ROOT = Path(__file__).resolve().parents[1]

# A dotted name not preceded by a word character, a dot, a slash or a hyphen (so that neither
# ``out/wmrctl.log`` nor ``my-wmrctl.x`` counts), e.g. ``~wmrctl.core.fuzzy.FLC``.
DOTTED = re.compile(r"(?<![\w./\\-])wmrctl(?:\.[A-Za-z_]\w*)+")

# Where the names are cited: the package (docstrings, comments, messages), the manual as
# committed (autosummary's generated/api pages are built, not written), the README, and the
# scripts a user reads next to them. analyses/ is left out: its text goes into the committed
# reports/, which stay as generated.
SOURCES = ("wmrctl/**/*.py", "docs/*.md", "docs/*.rst", "docs/*.py", "docs/_ext/*.py")
SOURCES += ("docs/generated/*.md", "docs/generated/*.rst", "README.md")
SOURCES += ("examples/*.py", "benchmarks/*.py")


def resolves(name):
    """Whether a dotted ``wmrctl.`` name is a module, or an attribute (a dataclass field
    included) reached from its longest importable module prefix."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        module = ".".join(parts[:i])
        if module == "wmrctl.__main__":  # importing it runs the command line
            return importlib.util.find_spec(module) is not None and i == len(parts)
        try:
            obj = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if not (module + ".").startswith(f"{exc.name}."):
                raise  # a module that exists but lacks an optional dependency
            continue
        for k, attr in enumerate(parts[i:], start=i):
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
            elif dataclasses.is_dataclass(obj) and attr in {
                f.name for f in dataclasses.fields(obj)
            }:
                return k == len(parts) - 1  # a field without a default: no class attribute
            else:
                return False
        return True
    return False


def stale_references(path, text):
    """``(path, line, name)`` of each dotted ``wmrctl.`` name in ``text`` that does not resolve."""
    return [
        (path, n, name)
        for n, line in enumerate(text.splitlines(), 1)
        for name in DOTTED.findall(line)
        if not resolves(name)
    ]


def test_every_dotted_name_resolves():
    """Every ``wmrctl.x.y`` name in the package's source, the manual, the README, the examples
    and the benchmarks names a module or an attribute that exists today."""
    paths = sorted({p for pattern in SOURCES for p in ROOT.glob(pattern)})
    assert len(paths) > 100
    stale = []
    for path in paths:
        rel = path.relative_to(ROOT).as_posix()
        stale += stale_references(rel, path.read_text(encoding="utf-8"))
    assert stale == []


def test_a_stale_name_is_caught():
    """A name that moved (``wmrctl.fuzzy.FLC``, now ``wmrctl.core.fuzzy.FLC``), a missing
    attribute and a missing dataclass field are reported with their line; a module, a function,
    a dataclass field and a path that merely contains ``wmrctl.`` are not."""
    text = (
        "flc : wmrctl.fuzzy.FLC\n"
        ":class:`~wmrctl.core.fuzzy.FLC` and :mod:`wmrctl.core` and wmrctl.simulate.\n"
        "wmrctl.core.fuzzy.NoSuchThing, out/wmrctl.log\n"
        ":attr:`wmrctl.engines.simulate.SimulationResult.metrics`\n"
        ":attr:`wmrctl.engines.simulate.SimulationResult.nothing`\n"
    )
    assert stale_references("planted.md", text) == [
        ("planted.md", 1, "wmrctl.fuzzy.FLC"),
        ("planted.md", 3, "wmrctl.core.fuzzy.NoSuchThing"),
        ("planted.md", 5, "wmrctl.engines.simulate.SimulationResult.nothing"),
    ]


# --------------------------------------------------------------------------------------------------
# numpydoc validation


def _conf():
    """docs/conf.py's settings (one set of checks for the manual and this test)."""
    return runpy.run_path(str(ROOT / "docs" / "conf.py"))


CONF = _conf()
CHECKS = set(CONF["numpydoc_validation_checks"])
# Names the manual does not validate either (constants, third-party names; why: docs/conf.py).
EXCLUDE = re.compile("|".join(CONF["numpydoc_validation_exclude"]))
# The top-level API (wmrctl/__init__.py's _EXPORTS) also documents every parameter and what it
# returns.
TOP_LEVEL_CHECKS = CHECKS | {"PR01", "RT01"}


def _members(cls):
    """The public methods and properties a class defines itself (autodoc's members)."""
    for name, value in vars(cls).items():
        if name.startswith("_"):
            continue
        if inspect.isfunction(value) or isinstance(value, (property, classmethod, staticmethod)):
            yield name


def public_api():
    """Dotted names of the public functions and classes (and their public methods) of every
    module of the package (what docs/api.rst's recursive autosummary documents), and of the
    top-level names."""
    names = set()
    for info in pkgutil.walk_packages(wmrctl.__path__, "wmrctl."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                names.add(f"{info.name}.{name}")
            elif inspect.isclass(obj):
                names.add(f"{info.name}.{name}")
                names.update(f"{info.name}.{name}.{m}" for m in _members(obj))
    return sorted(names)


def _load(name):
    """The object of a dotted name, from its longest prefix in ``sys.modules`` (a package may
    bind a function of the same name as one of its modules, as numpydoc's loader finds too)."""
    parts = name.split(".")
    i = max(i for i in range(1, len(parts) + 1) if ".".join(parts[:i]) in sys.modules)
    obj = sys.modules[".".join(parts[:i])]
    for part in parts[i:]:
        obj = getattr(obj, part)
    return obj


def problems(name, checks):
    """``name: CODE message`` of each of ``checks`` numpydoc's validator flags.

    For a class, PR01 (an undocumented parameter) is satisfied by the Attributes section too:
    the dataclasses document their fields there.
    """
    from numpydoc.docscrape import get_doc_object
    from numpydoc.validate import validate

    if EXCLUDE.search(name):
        return []
    errors = [(code, message) for code, message in validate(name)["errors"] if code in checks]
    obj = _load(name)
    if inspect.isclass(obj) and any(code == "PR01" for code, _ in errors):
        doc = get_doc_object(obj)
        documented = {p.name for p in doc["Parameters"]} | {a.name for a in doc["Attributes"]}
        documented = {d for entry in documented for d in re.split(r",\s*", entry)}
        missing = set(inspect.signature(obj).parameters) - documented - {"self"}
        errors = [(c, m) for c, m in errors if c != "PR01"]
        if missing:
            errors.append(("PR01", f"parameters {sorted(missing)} not documented"))
    return [f"{name}: {code} {message}" for code, message in errors]


def test_the_checks_are_the_stated_set():
    """docs/conf.py's set is read (a renamed variable would silently check nothing), and its
    exclusions leave the package's functions and classes alone."""
    assert {"GL08", "SS01", "PR02", "YD01"} <= CHECKS
    assert "PR01" not in CHECKS
    assert EXCLUDE.search("wmrctl.core.metrics.COLUMNS")
    assert not EXCLUDE.search("wmrctl.engines.simulate.simulate")
    assert not EXCLUDE.search("wmrctl.core.fuzzy.FLC")


def test_public_docstrings_pass_numpydoc_validation():
    """Every public function, class and method of the package passes numpydoc's validator
    with docs/conf.py's checks, and the top-level names also document every parameter (PR01)
    and their return value (RT01)."""
    pytest.importorskip("numpydoc")
    names = public_api()
    assert len(names) > 300
    found = [p for name in names for p in problems(name, CHECKS)]
    found += [
        p for name in sorted(wmrctl._EXPORTS) for p in problems(f"wmrctl.{name}", TOP_LEVEL_CHECKS)
    ]
    assert found == []


def test_a_bad_docstring_is_flagged(monkeypatch):
    """A function with no docstring, one documenting a parameter it does not have, and one with
    a lower-case summary are each flagged with their code."""
    pytest.importorskip("numpydoc")
    module = type(sys)("wmrctl_planted")

    def undocumented(a):
        return a

    def wrong(a):
        """Return a.

        Parameters
        ----------
        b : float
            A number.

        Returns
        -------
        float
            The number.
        """
        return a

    def lower(a):
        """return a."""
        return a

    for f in (undocumented, wrong, lower):
        f.__module__ = module.__name__
        f.__qualname__ = f.__name__
        setattr(module, f.__name__, f)
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setattr(wmrctl, "wmrctl_planted", module, raising=False)
    codes = {
        f: {p.split()[1] for p in problems(f"wmrctl.wmrctl_planted.{f}", TOP_LEVEL_CHECKS)}
        for f in ("undocumented", "wrong", "lower")
    }
    assert "GL08" in codes["undocumented"]
    assert {"PR01", "PR02"} <= codes["wrong"]
    assert "SS02" in codes["lower"]
