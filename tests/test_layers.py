"""The package's layers: what each layer imports, and a command line without import cycles.

Checked in fresh subprocesses through ``sys.modules`` (an import made by any module on the way
shows up there, however indirect), and in the source with :mod:`ast` (which sees an import
that a lucky import order would hide).
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "wmrctl"
HEAVY = ("control", "scipy.signal", "matplotlib")


def _imported_after(code):
    """Run ``code`` in a fresh interpreter; the heavy modules then in ``sys.modules``."""
    probe = (
        f"{code}\nimport json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _modules(folder):
    return sorted(
        f"wmrctl.{folder}.{p.stem}" for p in (PACKAGE / folder).glob("*.py") if p.stem != "__init__"
    )


def test_numpy_core_scenario_and_controllers_import_neither_control_nor_matplotlib():
    """The NumPy core, the scenario package, the controllers and the registry with its
    built-ins registered (and the built-in scenario loaded) import neither python-control nor
    matplotlib: the physics and the laws are NumPy, the python-control layer sits above them."""
    code = "\n".join(
        [f"import {m}" for m in _modules("core")]
        + [
            "import wmrctl.scenario, wmrctl.controllers, wmrctl.registry",
            "assert len(wmrctl.registry.controller_names()) >= 2",
            "wmrctl.scenario.load_scenario()",
            "import wmrctl",
            "wmrctl.Controller, wmrctl.register_controller, wmrctl.load_scenario",
        ]
    )
    found = _imported_after(code)
    assert "control" not in found and "matplotlib" not in found, found


COMMANDS = (
    "simulate",
    "compare",
    "scenario",
    "report",
    "animate",
    "linearize",
    "montecarlo",
    "tune",
    "sweep",
    "bench",
)
HELP_RUNS = [["--help"], *[[c, "--help"] for c in COMMANDS], ["scenario"]]


@pytest.mark.parametrize("argv", HELP_RUNS, ids=[" ".join(a) for a in HELP_RUNS])
def test_help_and_scenario_import_nothing_heavy(argv):
    """``wmrctl --help``, ``wmrctl COMMAND --help`` for every command and ``wmrctl scenario``
    import neither python-control, SciPy's signal package nor matplotlib (they are what made
    --help take seconds); run as ``python -m wmrctl`` would run them."""
    code = (
        "import runpy, sys, contextlib, io\n"
        f"sys.argv = ['wmrctl', *{argv!r}]\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        runpy.run_module('wmrctl', run_name='__main__')\n"
        "    except SystemExit as exc:\n"
        "        assert exc.code in (0, None), exc.code\n"
    )
    assert _imported_after(code) == []


def test_every_command_is_covered_here():
    """The list of commands above is the parser's (a new command gets its --help checked)."""
    from wmrctl.cli.main import build_parser

    _, runners = build_parser()
    assert tuple(runners) == COMMANDS


def _imports(path):
    """``(module, names)`` of every import statement in ``path``, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    package = parts[:-1] if parts[-1] != "__init__" else parts[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, ()) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            out.append((module, tuple(a.name for a in node.names)))
    return out


def _targets(module, names):
    """The modules an import statement may bind: the module and ``module.name`` for each name."""
    return {module, *(f"{module}.{n}" for n in names)}


def test_command_modules_never_import_main():
    """No module of wmrctl.cli but main imports wmrctl.cli.main (main imports the command
    modules: an import back would be a cycle)."""
    for path in sorted((PACKAGE / "cli").glob("*.py")):
        if path.stem == "main":
            continue
        for module, names in _imports(path):
            assert "wmrctl.cli.main" not in _targets(module, names), f"{path.name}: {module}"


@pytest.mark.parametrize("module", _modules("cli"))
def test_each_cli_module_imports_first(module):
    """Each cli module imports on its own as the first wmrctl module of a fresh interpreter
    (an import cycle would fail on a partly initialised module for some import order)."""
    proc = subprocess.run(
        [sys.executable, "-c", f"import {module}"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr


def test_lower_layers_import_nothing_above_them():
    """The NumPy core imports no other part of wmrctl; the scenario package only the core and
    the registry (a leaf): imports point one way, from the upper layers down."""
    allowed = {
        "core": ("wmrctl.core",),
        "scenario": ("wmrctl.core", "wmrctl.scenario", "wmrctl.registry"),
    }
    for layer, prefixes in allowed.items():
        for path in sorted((PACKAGE / layer).glob("*.py")):
            for module, names in _imports(path):
                if module == "wmrctl":  # from .. import x: the target is wmrctl.x
                    targets = {f"wmrctl.{n}" for n in names}
                elif module.startswith("wmrctl."):
                    targets = {module}
                else:
                    continue
                for target in targets:
                    ok = any(target == p or target.startswith(p + ".") for p in prefixes)
                    assert ok, f"{layer}/{path.name} imports {target}"


def test_cli_sets_no_matplotlib_backend():
    """No module of the command line (nor the package's __init__) calls ``matplotlib.use``:
    choosing a backend is a global side effect on the user's process."""
    paths = [*(PACKAGE / "cli").glob("*.py"), PACKAGE / "__init__.py", PACKAGE / "__main__.py"]
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
                owner = node.func.value
                assert not (
                    node.func.attr == "use"
                    and isinstance(owner, ast.Name)
                    and owner.id in ("matplotlib", "mpl")
                ), f"{path.name}: matplotlib.use"


def test_bench_sits_below_the_command_line_and_loads_suites_light():
    """wmrctl.bench (the benchmark library) imports nothing of wmrctl.cli (the command line sits
    above it), and importing it and validating the shipped suite imports neither
    python-control nor matplotlib (a suite is checked before anything heavy is needed)."""
    for path in sorted((PACKAGE / "bench").glob("*.py")):
        for module, names in _imports(path):
            targets = {f"wmrctl.{n}" for n in names} if module == "wmrctl" else {module}
            assert not any(t.startswith("wmrctl.cli") for t in targets), f"bench/{path.name}"
    found = _imported_after("import wmrctl.bench\nwmrctl.bench.load_suite()")
    assert "control" not in found and "matplotlib" not in found, found
