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
            "import wmrctl.controllers.scenarios",
            "assert len(wmrctl.registry.controller_names()) >= 2",
            "wmrctl.controllers.scenarios.load_scenario()",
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


# --------------------------------------------------------------------------------------------------
# Every internal import, checked against the layer order

#: The layers, bottom to top: a module imports only its own layer or the layers below it.
#: ``wmrctl.output`` and ``wmrctl._version`` are core-level utilities; the registry and the
#: controllers' errors sit with the controllers; the package itself (its lazy ``__init__``) and
#: ``__main__`` are on top.
LAYERS = (
    ("core", ("wmrctl.core", "wmrctl.output", "wmrctl._version")),
    ("scenario", ("wmrctl.scenario",)),
    ("controllers", ("wmrctl.controllers", "wmrctl.registry", "wmrctl.controller_errors")),
    ("compiled", ("wmrctl.compiled",)),
    ("systems", ("wmrctl.systems",)),
    ("engines", ("wmrctl.engines",)),
    ("analysis", ("wmrctl.analysis",)),
    ("bench", ("wmrctl.bench",)),
    ("reporting", ("wmrctl.reporting",)),
    ("cli", ("wmrctl.cli",)),
    ("package", ("wmrctl.__main__", "wmrctl")),
)

#: Upward edges (module -> imported module) allowed for now: none. An entry may be added only
#: with the issue that removes it; a stale entry fails, so the list can only shrink.
ALLOWED_UPWARD: set[tuple[str, str]] = set()

#: Modules whose ``importlib.import_module`` call takes a name that is not a literal, and why
#: the checker may skip it (any other such call fails: the checker must see every import).
DYNAMIC_IMPORTS = {
    "wmrctl": "the lazy _EXPORTS table, read as imports below",
    "wmrctl.registry": "load_plugin imports the user's module, named on the command line",
}


def _module_name(root, path):
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(name, package):
    """The module a (possibly relative) ``name`` imported from ``package`` refers to."""
    level = len(name) - len(name.lstrip("."))
    if not level:
        return name
    pkg = package.split(".")
    rest = name[level:]
    return ".".join([*pkg[: len(pkg) - level + 1], *([rest] if rest else [])])


def _is_module(root, dotted):
    """Whether ``dotted`` names a module or package of the tree at ``root``."""
    rel = Path(*dotted.split(".")[1:]) if "." in dotted else Path()
    where = root / rel
    return dotted.split(".")[0] == root.name and (
        where.with_suffix(".py").is_file() or (where / "__init__.py").is_file()
    )


def _call_name(func):
    if isinstance(func, ast.Attribute):
        return func.attr
    return func.id if isinstance(func, ast.Name) else ""


def import_edges(root):
    """``{module: {imported module, ...}}`` for every module of the package at ``root``.

    Every import statement counts, at the top of a module or deferred inside a function;
    relative imports are resolved; ``from P import n`` is an import of the module ``P.n`` when
    that is a module, else of ``P``; an ``importlib.import_module`` call with a literal name
    counts, and so does the lazy ``_EXPORTS`` table of a package ``__init__`` (public name ->
    relative module). Only modules of the package itself are kept.
    """
    edges = {}
    for path in sorted(root.rglob("*.py")):
        module = _module_name(root, path)
        package = module if path.stem == "__init__" else module.rpartition(".")[0]
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                source = _resolve("." * node.level + (node.module or ""), package)
                for a in node.names:
                    sub = f"{source}.{a.name}"
                    found.add(sub if _is_module(root, sub) else source)
            elif isinstance(node, ast.Call) and _call_name(node.func) == "import_module":
                arg = node.args[0] if node.args else None
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    found.add(_resolve(arg.value, package))
                elif module not in DYNAMIC_IMPORTS:
                    raise AssertionError(
                        f"{module}, line {node.lineno}: import_module of a name that is not a "
                        "literal (the layer check cannot see it)"
                    )
            elif (
                isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == "_EXPORTS" for t in node.targets)
                and isinstance(node.value, ast.Dict)
            ):
                for v in node.value.values:
                    if isinstance(v, ast.Constant) and isinstance(v.value, str):
                        found.add(_resolve(v.value, package))
        edges[module] = {m for m in found if _is_module(root, m) and m != module}
    return edges


def layer_of(module, layers=LAYERS):
    """Index of the layer of ``module`` (the longest matching prefix decides)."""
    best = None
    for i, (_, prefixes) in enumerate(layers):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    if best is None:
        raise AssertionError(f"{module} is in no layer: add it to LAYERS")
    return best[0]


def upward_edges(edges, layers=LAYERS):
    """Sorted ``(module, imported)`` pairs that import a higher layer."""
    return sorted(
        (m, t)
        for m, targets in edges.items()
        for t in targets
        if layer_of(t, layers) > layer_of(m, layers)
    )


def import_cycles(edges):
    """Every import cycle, one per strongly connected component (Tarjan), as a module path
    ``[a, b, ..., a]`` found inside the component."""
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    cycles = []
    for comp in components:
        # The shortest cycle through the component's first module (breadth-first search).
        start = min(comp)
        paths = {start: [start]}
        queue = [start]
        while queue:
            v = queue.pop(0)
            for w in sorted(edges[v] & comp):
                if w == start:
                    cycles.append([*paths[v], start])
                    queue = []
                    break
                if w not in paths:
                    paths[w] = [*paths[v], w]
                    queue.append(w)
    return sorted(cycles)


def layer_problems(root, layers=LAYERS, allowed=frozenset()):
    """Every breach of the layer order in the package at ``root``, one line each."""
    edges = import_edges(root)
    up = upward_edges(edges, layers)
    names = [n for n, _ in layers]
    problems = [
        f"upward import {m} ({names[layer_of(m, layers)]}) -> {t} ({names[layer_of(t, layers)]})"
        for m, t in up
        if (m, t) not in allowed
    ]
    problems += [f"import cycle: {' -> '.join(c)}" for c in import_cycles(edges)]
    problems += [
        f"allow-list entry no longer needed (remove it): {m} -> {t}"
        for m, t in sorted(set(allowed) - set(up))
    ]
    return problems


def test_every_import_follows_the_layer_order():
    """Every internal import of wmrctl (top-level or deferred, relative or absolute, and the
    lazy exports) points to its own layer or one below, no modules import each other in a
    cycle, and every allow-list entry is still needed (the list can only shrink)."""
    problems = layer_problems(PACKAGE, allowed=ALLOWED_UPWARD)
    assert not problems, "\n".join(problems)


def _tree(tmp_path, files):
    root = tmp_path / "wmrctl"
    for name, text in {"__init__.py": "", **files}.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        (path.parent / "__init__.py").touch()
        path.write_text(text, encoding="utf-8")
    return root


def test_checker_catches_an_upward_import_a_cycle_and_a_stale_allowance(tmp_path):
    """On a small planted package the checker reports a deferred upward import, an
    ``import_module`` with a literal name, a three-module cycle inside one layer and an
    allow-list entry nothing needs; a clean tree has no problem."""
    clean = _tree(
        tmp_path / "clean",
        {
            "core/a.py": "import numpy\n",
            "engines/b.py": "from ..core import a\nfrom . import c\n",
            "engines/c.py": "from ..core.a import x\n",
        },
    )
    assert layer_problems(clean) == []
    root = _tree(
        tmp_path / "bad",
        {
            "core/a.py": "def f():\n    from ..engines import b\n",
            "core/lazy.py": "import importlib\nimportlib.import_module('wmrctl.cli.main')\n",
            "cli/main.py": "",
            "engines/b.py": "from .c import x\n",
            "engines/c.py": "from . import d\n",
            "engines/d.py": "import wmrctl.engines.b\n",
        },
    )
    problems = layer_problems(root, allowed={("wmrctl.engines.b", "wmrctl.cli.main")})
    assert problems == [
        "upward import wmrctl.core.a (core) -> wmrctl.engines.b (engines)",
        "upward import wmrctl.core.lazy (core) -> wmrctl.cli.main (cli)",
        "import cycle: wmrctl.engines.b -> wmrctl.engines.c -> wmrctl.engines.d -> "
        "wmrctl.engines.b",
        "allow-list entry no longer needed (remove it): wmrctl.engines.b -> wmrctl.cli.main",
    ], problems
