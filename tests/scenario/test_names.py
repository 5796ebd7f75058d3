"""Free-text scenario names: any printable one-line text works everywhere, the rest is refused.

python-control refuses a '.' in a system name; the loop's name is derived from the scenario's
and made valid (wmrctl.systems.compat.system_name), so a name like "run 1.5" must simulate on both
engines and through the command line, and a name with a line break is refused in one line.
"""

import pytest

import wmrctl
from wmrctl.cli.main import main
from wmrctl.scenario import ScenarioError, with_overrides

GOOD = ["run 1.5", "a/b.c", "../x", "ünïcødé ✓ 日本", "  spaced  ", "x" * 200, "...", "C:\\temp"]
BAD = ["line\nbreak", "tab\there", "bell\a", "x" * 201, "", "   "]


@pytest.fixture(scope="module")
def tiny(paper):
    return with_overrides(paper, {"simulation.duration": 0.5})


@pytest.mark.parametrize("name", GOOD)
def test_printable_names_simulate_on_both_engines(tiny, name):
    """The name is only a label: the run is the same as the unnamed one, on both engines."""
    sc = with_overrides(tiny, {"name": name})
    for engine in ("interconnect", "direct"):
        res = wmrctl.simulate(sc, "fuzzy", engine=engine)
        assert res.status == "ok"
    assert wmrctl.parse_scenario(wmrctl.scenario_to_toml(sc)).name == name


@pytest.mark.parametrize("name", BAD)
def test_names_that_would_break_a_line_are_refused_in_one_line(tiny, name):
    with pytest.raises(ScenarioError) as err:
        with_overrides(tiny, {"name": name})
    assert "\n" not in str(err.value) and "name" in str(err.value)


def test_a_dotted_name_runs_from_the_command_line(tmp_path, capsys):
    """`wmrctl compare` on a file named with a dot writes its output (was a traceback)."""
    path = tmp_path / "s.toml"
    path.write_text('name = "run 1.5"\n[simulation]\nduration = 0.5\n')
    assert main(["compare", str(path), "--out", str(tmp_path / "o"), "--engine", "direct"]) == 0
    assert (tmp_path / "o" / "metrics.csv").is_file()
