"""The documentation: the generated scenario reference, the README, the links, the examples.

The manual itself is built by ``sphinx-build -W`` in CI; these tests check what must hold
whatever the build does: every scenario key can be documented (a description, and a unit
where one is needed), the README is short and its links and code run (every relative link
resolving in the repository as committed: tests/test_links.py), the docstring examples pass and
every example script runs.
"""

import dataclasses
import doctest
import importlib
import importlib.util
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wmrctl
from wmrctl.scenario import Section, key

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import wmrctl_reference as ref  # noqa: E402

# The two commands CI runs verbatim from the README.
RUN_COMMAND = (
    "python3 -m venv .venv && . .venv/bin/activate && pip install -e . && "
    "wmrctl compare --out out/compare --force"
)
TEST_COMMAND = (
    "python3 -m venv .venv && . .venv/bin/activate && "
    'pip install -e ".[test,mujoco]" && python -m pytest -q'
)

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _relative_links(path):
    """The relative link targets of a Markdown file (no URLs, no pure anchors)."""
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        yield target.split("#")[0]


# --------------------------------------------------------------------------------------------------
# The scenario reference


def test_every_scenario_key_is_documented():
    """Every key of every section, each registered controller's included, has a description,
    and every real-valued key has a unit unless it is declared dimensionless."""
    assert ref.missing_documentation() == []


def test_an_undocumented_key_is_caught():
    """A key without a description, or a real-valued key without a unit, is reported by name;
    integers and strings need no unit."""

    @dataclasses.dataclass(frozen=True)
    class Bad(Section):
        """A section with holes."""

        gain: float = key(1.0, "", "a gain with no unit")
        width: float = key(1.0, "m", "")
        count: int = key(3, "", "a number of things")

    problems = ref.section_problems("bad", "", Bad)
    assert problems == [
        "[bad] gain: no unit (declare it dimensionless in the docs)",
        "[bad] width: no description",
    ]


def test_reference_page_lists_every_section_and_key():
    """The generated page has a heading per section and a row per key with its unit and
    default, for the scenario's own sections and for every registered controller's."""
    page = ref.scenario_reference()
    for name, kind, cls in ref.sections():
        assert f"## `[{name}]`" in page
        if kind:
            assert f'### `kind = "{kind}"`' in page
        for row in ref.rows(cls):
            unit = row["unit"] or ("–" if row["real"] else "")
            assert f"| `{row['key']}` | {row['type']} | {unit} | `{row['default']}` |" in page
    for name in wmrctl.controller_names():
        assert f"## `[{wmrctl.get_controller(name).section}]`" in page


def test_controller_pages_cover_the_registry():
    """The generated controllers page has a section, a reference and a gain table for each
    registered controller."""
    page = ref.controller_pages()
    for name in wmrctl.controller_names():
        spec = wmrctl.get_controller(name)
        assert f"``{name}``: {spec.label}" in page
        assert spec.presentation.citation in page
    assert page.count(".. list-table:: Gains") == len(wmrctl.controller_names())


def test_escape_bars_keeps_literals_and_tables():
    """Absolute values |x| in docstrings are escaped for reST; literals and table rows are not."""
    assert ref.escape_bars("the largest |e_y| over ``a|b``") == r"the largest \|e_y\| over ``a|b``"
    assert ref.escape_bars("| a | b |") == "| a | b |"
    assert ref.escape_bars("|err| stays within") == r"\|err\| stays within"


# --------------------------------------------------------------------------------------------------
# README and links


def test_readme_is_short_and_keeps_the_ci_commands():
    """The README is under 10 kB and holds the two commands CI runs, each on a line of its own."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.encode("utf-8")) < 10_000
    lines = text.splitlines()
    assert RUN_COMMAND in lines
    assert TEST_COMMAND in lines


def test_readme_links_the_manual_pages():
    """The README links every page of the manual's user guide that is a Markdown file."""
    links = set(_relative_links(ROOT / "README.md"))
    index = (ROOT / "docs" / "index.rst").read_text(encoding="utf-8")
    pages = re.findall(r"^   ([a-z-]+)$", index, flags=re.M)
    markdown = [p for p in pages if (ROOT / "docs" / f"{p}.md").exists()]
    assert markdown
    assert [p for p in markdown if f"docs/{p}.md" not in links] == []


def test_readme_python_example_runs(capsys):
    """The README's Python example runs as written and ends in a working run."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["result"].status == "ok"
    assert namespace["ctrl"].dt == namespace["scenario"].simulation.dt


# --------------------------------------------------------------------------------------------------
# Docstring examples


def test_the_controller_guides_examples_run():
    """The python blocks of docs/adding-a-controller.md, run in order, define working v2
    controllers: each, registered, simulates a short run without a warning."""
    import warnings

    text = (ROOT / "docs" / "adding-a-controller.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    namespace = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exec(compile("\n".join(blocks), "adding-a-controller.md", "exec"), namespace)
    for spec in (namespace["PROPORTIONAL"], namespace["INTEGRAL"]):
        wmrctl.register_controller(spec)
        try:
            sc = wmrctl.with_overrides(wmrctl.load_scenario(), {"simulation.duration": 0.2})
            result = wmrctl.simulate(sc, spec.name, engine="direct", checks=False)
            assert np.all(np.isfinite(result.timeseries["v_cmd"].to_numpy()))
        finally:
            wmrctl.unregister_controller(spec.name)


def test_docstring_examples_pass():
    """Every ``>>>`` example in wmrctl's docstrings runs and prints what it says (and there are
    some: a silent zero would hide a broken collection)."""
    attempted = 0
    failures = []
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    for info in pkgutil.walk_packages(wmrctl.__path__, "wmrctl."):
        if info.name.endswith("__main__"):  # importing it runs the command line
            continue
        module = importlib.import_module(info.name)
        result = doctest.testmod(module, optionflags=flags)
        attempted += result.attempted
        if result.failed:
            failures.append(info.name)
    assert failures == []
    assert attempted > 0


# --------------------------------------------------------------------------------------------------
# Example scripts


EXAMPLES = {
    "quickstart.py": (["--duration", "3"], ["quickstart_paths.png", "quickstart_errors.png"]),
    "custom_scenario.py": (["--duration", "3"], ["custom_scenario_errors.png", "circle.toml"]),
    "linearize_loop.py": (["--quick"], ["linearize_rho.png"]),
    "mujoco_step_api.py": (["--duration", "2"], ["mujoco_paths.png"]),
    "monte_carlo.py": (["--runs", "6", "--duration", "2"], ["monte_carlo.png"]),
    "sweep.py": (
        ["--duration", "2", "--seeds", "2"],
        ["sweep_rmse_ss_pos.png", "sweep_diverged.png"],
    ),
}


def test_every_example_is_tested():
    """Each script in examples/ is either run below or is the plug-in the conformance suite
    loads, so that no example goes stale unseen."""
    scripts = {p.name for p in (ROOT / "examples").glob("*.py")}
    assert scripts == set(EXAMPLES) | {"my_controller.py"}


@pytest.mark.parametrize("script", sorted(EXAMPLES))
def test_example_runs(script, tmp_path):
    """The example runs to the end with short settings and writes its files (a PNG is a PNG)."""
    if script.startswith("mujoco") and importlib.util.find_spec("mujoco") is None:
        pytest.skip("needs the mujoco extra")
    args, files = EXAMPLES[script]
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), "--out", str(out), *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    for name in files:
        path = out / name
        assert path.is_file(), name
        if name.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------------------------------
# Notebooks

# Short settings for each notebook, appended to its "parameters" cell (as papermill does).
NOTEBOOKS = {
    "quickstart.ipynb": "duration = 4.0",
    "paper_figures.ipynb": "duration = 4.0",
    "own_controller.ipynb": "duration = 3.0\nruns = 4\nbudget = 10\npopulation = 5",
}


def test_every_notebook_is_tested_and_has_no_outputs():
    """Each notebook is run below, has a parameters cell, and is committed without outputs."""
    import json

    books = {p.name: p for p in (ROOT / "notebooks").glob("*.ipynb")}
    assert set(books) == set(NOTEBOOKS)
    for path in books.values():
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
        assert any("parameters" in c["metadata"].get("tags", []) for c in cells), path.name
        code = [c for c in cells if c["cell_type"] == "code"]
        assert all(c["outputs"] == [] and c["execution_count"] is None for c in code), path.name


@pytest.mark.parametrize("name", sorted(NOTEBOOKS))
def test_notebook_runs(name, tmp_path):
    """The notebook runs top to bottom with short settings (its own asserts included), and its
    figures display as images."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    book = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    (params,) = [c for c in book.cells if "parameters" in c.metadata.get("tags", [])]
    params.source += "\n" + NOTEBOOKS[name] + "\n"
    client = nbclient.NotebookClient(
        book, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [o for c in book.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)
