"""examples/my_controller.py works in every command through --plugin, with no edit to wmrctl.

This is the plug-in a user copies: compare, montecarlo, tune and report must each accept it by
name and write their files, and its gains section must show up in the scenario they write.
"""

from pathlib import Path

import pandas as pd
import pytest

from wmrctl.cli.main import main

PLUGIN = str(Path(__file__).resolve().parents[2] / "examples" / "my_controller.py")
SMALL = 'name = "small"\n[simulation]\nduration = 3.0\n[montecarlo]\nruns = 4\n'


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("scn") / "small.toml"
    path.write_text(SMALL)
    return str(path)


def test_compare_runs_the_example_beside_the_paper_controller(small, tmp_path):
    """compare --controllers fuzzy,samson: one time series each, two rows of metrics."""
    out = tmp_path / "cmp"
    argv = ["--plugin", PLUGIN, "compare", small, "--controllers", "fuzzy,samson"]
    assert main([*argv, "--out", str(out), "--engine", "direct"]) == 0
    table = pd.read_csv(out / "metrics.csv")
    assert list(table["controller"]) == ["fuzzy", "samson"]
    assert (table["status"] == "ok").all()
    series = pd.read_csv(out / "timeseries_samson.csv")
    assert {"v_law", "w_law"} <= set(series.columns)  # its own logged signals
    assert "[samson]" in (out / "scenario.toml").read_text()


def test_montecarlo_tune_and_report_take_the_example(small, tmp_path):
    """The same name works in the batch engine, the tuner and the report."""
    mc = ["montecarlo", small, "--controllers", "samson", "--out", str(tmp_path / "mc")]
    assert main(["--plugin", PLUGIN, *mc]) == 0
    runs = pd.read_csv(tmp_path / "mc" / "runs.csv")
    assert set(runs["controller"]) == {"samson"} and len(runs) == 4

    tune = ["tune", small, "--controller", "samson", "--budget", "6", "--population", "5",
            "--training-runs", "2", "--out", str(tmp_path / "tune")]  # fmt: skip
    assert main(["--plugin", PLUGIN, *tune]) == 0
    history = pd.read_csv(tmp_path / "tune" / "history.csv")
    assert {"k1", "k2", "k3"} <= set(history.columns) and len(history) == 6

    rep = ["report", small, "--quick", "--no-linearization", "--controllers", "samson",
           "--engine", "direct", "--quiet", "--out", str(tmp_path / "rep")]  # fmt: skip
    assert main(["--plugin", PLUGIN, *rep]) == 0
    table = pd.read_csv(tmp_path / "rep" / "comparison.csv")
    assert "samson" in set(table["controller"])
    assert "Samson" in (tmp_path / "rep" / "README.md").read_text()
