"""Tuning, sweep and Monte Carlo compute apart from presentation (issue 19): each computation
returns its dataclass and neither draws, writes nor imports the reporting layer; the writers of
:mod:`wmrctl.reporting` given that result write the files of the command, byte for byte."""

import ast
import builtins
import io
import pathlib
from contextlib import redirect_stdout
from pathlib import Path

import matplotlib.figure
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from wmrctl import with_overrides
from wmrctl.analysis import montecarlo, sweep, tuning
from wmrctl.cli import main as cli
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.engines.execution import Execution
from wmrctl.reporting import montecarlo as mc_report
from wmrctl.reporting import sweep as sw_report
from wmrctl.reporting import tuning as tu_report
from wmrctl.scenario import scenario_to_toml

ONE = Execution(workers=1)  # in-process: the checks see every file and figure

PACKAGE = Path(__file__).resolve().parents[2] / "wmrctl"
COMPUTATIONS = ("montecarlo", "sweep", "tuning")

GRIDS = ("plant.uncertainty=-0.2,0.2", "disturbance.amplitude[x]=0,0.1")


@pytest.fixture(scope="module")
def tiny():
    """The paper scenario cut to 1 s at dt = 0.02 s: every computation here takes a second."""
    return with_overrides(load_scenario(), {"simulation.duration": 1.0, "simulation.dt": 0.02})


@pytest.fixture(scope="module")
def tiny_file(tiny, tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "tiny.toml"
    path.write_text(scenario_to_toml(tiny), encoding="utf-8")
    return path


def _imports(tree):
    """Every module an ``import`` or ``from ... import`` names, at any depth of the tree."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            yield base
            yield from (f"{base}.{a.name}" for a in node.names)


@pytest.mark.parametrize("name", COMPUTATIONS)
def test_the_computation_modules_import_neither_reporting_nor_matplotlib(name):
    """wmrctl/analysis/{montecarlo,sweep,tuning}.py import neither wmrctl.reporting nor
    matplotlib, at module level or inside a function (the layer order: analysis is below
    reporting)."""
    tree = ast.parse((PACKAGE / "analysis" / f"{name}.py").read_text(encoding="utf-8"))
    bad = [
        m
        for m in _imports(tree)
        if m.startswith(("matplotlib", "..reporting", "wmrctl.reporting", ".reporting"))
    ]
    assert bad == [], bad


@pytest.fixture
def nothing_drawn_or_written(monkeypatch, tmp_path):
    """Make every figure and every file written a test failure while the test runs (in an
    empty working folder, which must stay empty)."""

    def no_figure(*args, **kwargs):
        pytest.fail("the computation made a matplotlib figure")

    real_open = builtins.open

    def read_only_open(file, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+"):
            pytest.fail(f"the computation opened {file!r} to write")
        return real_open(file, mode, *args, **kwargs)

    def no_write(*args, **kwargs):
        pytest.fail("the computation wrote a file")

    monkeypatch.setattr(matplotlib.figure.Figure, "__init__", no_figure)
    monkeypatch.setattr(builtins, "open", read_only_open)
    monkeypatch.setattr(pathlib.Path, "write_text", no_write)
    monkeypatch.setattr(pathlib.Path, "write_bytes", no_write)
    monkeypatch.setattr(pd.DataFrame, "to_csv", no_write)
    monkeypatch.chdir(tmp_path)
    yield
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


def test_run_study_returns_a_study_and_draws_and_writes_nothing(tiny, nothing_drawn_or_written):
    """run_study returns a montecarlo.Study (with its tables) and makes no figure and no file."""
    study = montecarlo.run_study(tiny, runs=2, seed=1, execution=ONE)
    assert isinstance(study, montecarlo.Study)
    assert len(study.runs) == 2 * 2 and not study.summary.empty


def test_run_sweep_returns_a_sweep_and_draws_and_writes_nothing(tiny, nothing_drawn_or_written):
    """run_sweep returns a sweep.Sweep (with its tables) and makes no figure and no file."""
    result = sweep.run_sweep(tiny, GRIDS, controllers=["fuzzy"], execution=ONE)
    assert isinstance(result, sweep.Sweep)
    assert len(result.points) == 4 and len(result.summary) == 4


def test_tune_returns_a_tuning_result_and_draws_and_writes_nothing(tiny, nothing_drawn_or_written):
    """tune returns a tuning.TuningResult (with its history) and makes no figure and no file."""
    result = tuning.tune(tiny, "backstepping", 5, population=5, training_runs=1, execution=ONE)
    assert isinstance(result, tuning.TuningResult)
    assert len(result.history) == 5


def _same_files(a, b):
    """Text files byte for byte and PNGs pixel for pixel (the folder's own marker aside)."""
    names = sorted(p.name for p in a.iterdir() if not p.name.startswith("."))
    assert names == sorted(p.name for p in b.iterdir() if not p.name.startswith("."))
    for n in names:
        if n.endswith(".png"):
            x, y = (np.asarray(Image.open(f / n)) for f in (a, b))
            assert x.shape == y.shape and np.array_equal(x, y), n
        else:
            assert (a / n).read_bytes() == (b / n).read_bytes(), n
    return names


def _command(argv):
    out = io.StringIO()
    with redirect_stdout(out):
        code = cli.main(argv)
    return code, out.getvalue()


def test_write_study_of_a_result_writes_the_files_of_the_command(tiny, tiny_file, tmp_path):
    """write_study given run_study's result writes the files of ``wmrctl montecarlo`` on the
    same inputs, and format_summary of it is what the command prints."""
    code, printed = _command([
        "montecarlo", str(tiny_file), "--runs", "3", "--seed", "2", "--workers", "1",
        "--out", str(tmp_path / "cli"),
    ])  # fmt: skip
    assert code == 0
    study = montecarlo.run_study(tiny, runs=3, seed=2, execution=ONE)
    (tmp_path / "lib").mkdir()
    mc_report.write_study(study, tmp_path / "lib")
    names = _same_files(tmp_path / "cli", tmp_path / "lib")
    assert names == ["distributions.png", "runs.csv", "scenario.toml", "summary.csv"]
    assert mc_report.format_summary(study) in printed


def test_write_sweep_of_a_result_writes_the_files_of_the_command(tiny, tiny_file, tmp_path):
    """write_sweep given run_sweep's result writes the files of ``wmrctl sweep`` on the same
    inputs, and format_sweep of it is what the command prints."""
    grids = [a for g in GRIDS for a in ("--grid", g)]
    code, printed = _command([
        "sweep", str(tiny_file), *grids, "--seeds", "2", "--controllers", "fuzzy",
        "--metric", "rmse_ss_pos", "--metric", "diverged", "--workers", "1",
        "--out", str(tmp_path / "cli"),
    ])  # fmt: skip
    assert code == 0
    result = sweep.run_sweep(
        tiny,
        GRIDS,
        controllers=["fuzzy"],
        seeds=2,
        metrics=["rmse_ss_pos", "diverged"],
        execution=ONE,
    )
    (tmp_path / "lib").mkdir()
    sw_report.write_sweep(result, tmp_path / "lib")
    names = _same_files(tmp_path / "cli", tmp_path / "lib")
    assert "map_rmse_ss_pos.png" in names and "points.csv" in names
    assert sw_report.format_sweep(result) in printed


def test_write_tuning_of_a_result_writes_the_files_of_the_command(tiny, tiny_file, tmp_path):
    """write_tuning given tune's result writes the files of ``wmrctl tune`` on the same
    inputs, and format_tuning of it is what the command prints."""
    code, printed = _command([
        "tune", str(tiny_file), "--controller", "backstepping", "--budget", "6",
        "--population", "5", "--training-runs", "1", "--seed", "3", "--workers", "1",
        "--out", str(tmp_path / "cli"),
    ])  # fmt: skip
    assert code == 0
    result = tuning.tune(tiny, "backstepping", 6, 3, population=5, training_runs=1, execution=ONE)
    (tmp_path / "lib").mkdir()
    tu_report.write_tuning(result, tmp_path / "lib")
    names = _same_files(tmp_path / "cli", tmp_path / "lib")
    assert names == ["convergence.png", "history.csv", "tuned.toml"]
    assert tu_report.format_tuning(result) in printed
