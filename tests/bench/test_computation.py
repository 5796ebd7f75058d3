"""The bench computes apart from its presentation: typed results, no file, no figure.

``run_bench`` and the claims judged on its result return dataclasses and neither draw nor
write; the bench folder and its text are :mod:`wmrctl.reporting`'s, and no module of
``wmrctl/bench/`` imports the reporting layer or matplotlib (top-level or deferred).
"""

import ast
import builtins
import contextlib
import dataclasses
import io
from pathlib import Path
from unittest import mock

import pytest

from wmrctl.bench import (
    BenchClaims,
    BenchResult,
    BenchSettings,
    Pair,
    Scores,
    Tuned,
    bench_claims,
    load_suite,
    result_claims,
    run_bench,
)
from wmrctl.registry import paper_roles

from .test_bench import TINY

PACKAGE = Path(__file__).resolve().parents[2] / "wmrctl"
FAST = {"budget": 10, "population": 5, "bootstrap": 200}


@contextlib.contextmanager
def _no_file_no_figure():
    """Inside: opening a file to write, or creating a matplotlib figure, raises; yields the
    list of such attempts (recorded too, in case the code under test swallows the error)."""
    from matplotlib.figure import Figure

    attempts = []
    real_open = builtins.open

    def guarded_open(file, mode="r", *args, **kwargs):
        if any(m in mode for m in "wax+"):
            attempts.append(f"open({file!r}, {mode!r})")
            raise PermissionError(f"the computation wrote {file}")
        return real_open(file, mode, *args, **kwargs)

    def no_figure(self, *args, **kwargs):
        attempts.append("Figure()")
        raise RuntimeError("the computation drew a figure")

    with (
        mock.patch.object(builtins, "open", guarded_open),
        mock.patch.object(io, "open", guarded_open),
        mock.patch.object(Figure, "__init__", no_figure),
    ):
        yield attempts


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    """A tiny untuned bench of the paper's two roles, computed inside the guard."""
    folder = tmp_path_factory.mktemp("computed")
    path = folder / "tiny.toml"
    path.write_text(TINY.format(runs=4))
    suite = load_suite(path)
    roles = paper_roles()
    with _no_file_no_figure() as attempts:
        result = run_bench(suite, [roles["proposed"], roles["baseline"]], tune_gains=False, **FAST)
    return result, attempts, folder


def _imports(path):
    """Every module a file imports, top-level or inside a function, relative ones resolved."""
    package = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts[:-1])
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            found.add(name)
            found.update(f"{name}.{a.name}" for a in node.names)
    return found


def test_no_bench_module_imports_the_reporting_layer_or_matplotlib():
    """The layer order puts bench below reporting: no module of wmrctl/bench/ imports
    wmrctl.reporting, wmrctl.cli or matplotlib, at the top or inside a function (the resolver
    is checked on a module known to import the analysis layer)."""
    files = sorted((PACKAGE / "bench").glob("*.py"))
    assert "wmrctl.analysis.montecarlo" in _imports(PACKAGE / "bench" / "procedure.py")
    upward = {
        f"{p.name}: {m}"
        for p in files
        for m in _imports(p)
        if m.split(".")[0] == "matplotlib" or m.startswith(("wmrctl.reporting", "wmrctl.cli"))
    }
    assert not upward, sorted(upward)


def test_run_bench_returns_its_dataclass_and_creates_no_file_or_figure(computed):
    """run_bench returns a BenchResult whose settings, scores, tuned gains and
    indistinguishable pairs are typed, having opened no file to write and created no
    matplotlib figure."""
    result, attempts, folder = computed
    assert attempts == []
    assert sorted(p.name for p in folder.iterdir()) == ["tiny.toml"]
    assert isinstance(result, BenchResult) and dataclasses.is_dataclass(result)
    assert isinstance(result.scores, Scores)
    assert isinstance(result.settings, BenchSettings) and not result.settings.tune
    assert all(isinstance(t, Tuned) for t in result.tuned.values())
    assert set(result.tuned) == set(result.controllers)
    assert all(isinstance(p, Pair) for p in result.scores.indistinguishable())
    assert len(result.runs) == 2 * 2 * 4  # families × controllers × cases


def test_the_claims_are_computed_from_a_result_without_writing(computed, tmp_path):
    """result_claims judges the paper's roles on a BenchResult in memory without writing or
    drawing, and gives the verdicts and numbers bench_claims reads back from the folder
    write_bench makes of the same result (to the CSV files' 12 significant digits)."""
    from wmrctl.reporting.bench import write_bench

    result, _, _ = computed
    with _no_file_no_figure() as attempts:
        judged = result_claims(result)
    assert attempts == []
    assert isinstance(judged, BenchClaims)
    write_bench(result, tmp_path)
    read = bench_claims(tmp_path)
    assert judged.verdict == read.verdict and judged.ranks == read.ranks
    assert judged.overall == pytest.approx(read.overall, rel=1e-9)
    assert list(judged.families["verdict"]) == list(read.families["verdict"])
    for col in ("ratio", "ratio_lo", "ratio_hi", "proposed_score", "baseline_score"):
        assert list(judged.families[col]) == pytest.approx(list(read.families[col]), rel=1e-9)
    assert judged.family_counts == read.family_counts
    assert sum(judged.family_counts.values()) == len(judged.families) == 2
