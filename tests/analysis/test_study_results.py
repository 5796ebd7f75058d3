"""The linearisation studies compute apart from their presentation (issue 19).

Each study function returns its typed result (a frozen dataclass of
:mod:`wmrctl.analysis.studies`) and neither draws a figure nor writes a file;
:mod:`wmrctl.reporting.studies` draws and writes from the results alone.
"""

import dataclasses

import pytest
from matplotlib.figure import Figure

from wmrctl.analysis import studies
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.reporting import studies as written
from wmrctl.scenario import with_overrides


@pytest.fixture(scope="module")
def line():
    return with_overrides(
        load_scenario(), {"reference": {"kind": "line"}, "simulation.duration": 4.0}
    )


@pytest.fixture
def no_output(monkeypatch, tmp_path):
    """Count every matplotlib Figure made, run in an empty working folder, refuse any CSV."""
    made = []
    init = Figure.__init__

    def counting(self, *args, **kwargs):
        made.append(self)
        init(self, *args, **kwargs)

    def no_csv(*args, **kwargs):
        raise AssertionError("a study wrote a CSV")

    monkeypatch.setattr(Figure, "__init__", counting)
    monkeypatch.setattr("pandas.DataFrame.to_csv", no_csv)
    monkeypatch.chdir(tmp_path)
    yield made
    assert list(tmp_path.iterdir()) == [], "a study wrote a file"


def test_every_study_returns_its_dataclass_and_draws_and_writes_nothing(line, no_output):
    """plant_study, error_dynamics_study, closed_loop_study, sampled_data_study and run_all
    return PlantStudy, ErrorDynamicsStudy, ClosedLoopStudy, SampledDataStudy and Studies
    (frozen dataclasses), make no matplotlib figure and create no file in the working folder."""
    names = ["backstepping"]
    result = studies.run_all(line, quick=True, engine="direct", controllers=names)
    assert isinstance(result, studies.Studies)
    for field, cls in (
        ("plant", studies.PlantStudy),
        ("error_dynamics", studies.ErrorDynamicsStudy),
        ("closed_loop", studies.ClosedLoopStudy),
        ("sampled", studies.SampledDataStudy),
    ):
        part = getattr(result, field)
        assert isinstance(part, cls) and dataclasses.is_dataclass(part)
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(part, "kind", "changed")  # noqa: B010 - any field, frozen
    assert isinstance(result.closed_loop.controllers["backstepping"], studies.LoopModes)
    assert result.plant.within_tolerance
    assert no_output == [], f"{len(no_output)} figures made while computing"


def test_the_writer_draws_and_writes_every_file_from_the_results_alone(line, tmp_path):
    """write_studies given the results writes exactly the files of FILES and the README, and
    runs no study (every study function is made to fail after the computation)."""
    result = studies.run_all(line, quick=True, engine="direct", controllers=["backstepping"])
    with pytest.MonkeyPatch.context() as mp:
        for name in ("run_all", "plant_study", "error_dynamics_study", "closed_loop_study",
                     "sampled_data_study", "perturbation_growth"):  # fmt: skip
            mp.setattr(studies, name, _fail)
        written.write_studies(tmp_path / "lin", result)
    expected = {f for files in written.FILES.values() for f in files} | {"README.md"}
    assert {p.name for p in (tmp_path / "lin").iterdir()} == expected
    text = (tmp_path / "lin" / "README.md").read_text(encoding="utf-8")
    assert text.startswith(f"# Linearisation studies: {line.name}")
    assert "### 4. Sampled data" in text


def _fail(*args, **kwargs):
    raise AssertionError("the writer ran a study")
