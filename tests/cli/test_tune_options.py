"""``wmrctl tune``'s options of issue 20: --population auto, --converge / --convergence,
--tunables, --bound and --seeds; bad values refused in one line."""

import pandas as pd
import pytest

from wmrctl.cli.main import main
from wmrctl.controllers.scenarios import load_scenario, parse_scenario
from wmrctl.scenario import scenario_to_toml, with_overrides


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory):
    """The paper scenario with the robot limits of analyses/tuning.toml, cut to 2 s."""
    sc = with_overrides(
        load_scenario(), {"simulation.duration": 2.0, "robot.v_max": 1.0, "robot.w_max": 4.0}
    )
    path = tmp_path_factory.mktemp("tune_options") / "training.toml"
    path.write_text(scenario_to_toml(sc))
    return path


def _tune(scenario_file, out, *options):
    base = ["tune", str(scenario_file), "--controller", "backstepping", "--training-runs", "2"]
    return main([*base, *options, "--out", str(out)])


def test_converge_tunables_and_bound_reach_the_files(tmp_path, scenario_file, capsys):
    """--population auto --converge --tunables kx,ktheta --bound kx=0.5:0.9: the search is 2-D
    with 20 per generation, stops before its cap of 300 with "converged", writes
    generations.csv, and tuned.toml's header states the options (the command to reproduce it),
    the stop and the bound flags."""
    out = tmp_path / "o"
    code = _tune(scenario_file, out, "--budget", "300", "--population", "auto", "--converge",
                 "--tunables", "kx,ktheta", "--bound", "kx=0.5:0.9")  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "converged at generation" in printed and "generations.csv" in printed
    history = pd.read_csv(out / "history.csv")
    assert len(history) < 300 and "ky" not in history.columns
    assert history["kx"].between(0.5, 0.9).all()
    generations = pd.read_csv(out / "generations.csv")
    assert generations["evaluations"].iloc[-1] == len(history)
    assert generations["converged"].iloc[-1]
    text = (out / "tuned.toml").read_text()
    first = text.splitlines()[0]
    assert "--population auto" in first and "--convergence 5,0.001,0.05" in first
    assert "--tunables kx,ktheta" in first and "--bound kx=0.5:0.9" in first
    assert "# at a bound" in text
    parse_scenario(text)


def test_seeds_write_one_folder_each_and_a_summary(tmp_path, scenario_file, capsys):
    """--seeds 0,1 tunes twice on one training set: seed_0/, seed_1/ and seeds.csv with each
    seed's best, and the printed seed-to-seed spread."""
    out = tmp_path / "o"
    assert _tune(scenario_file, out, "--budget", "10", "--population", "5", "--seeds", "0,1") == 0
    seeds = pd.read_csv(out / "seeds.csv")
    assert seeds["seed"].tolist() == [0, 1]
    for seed in (0, 1):
        history = pd.read_csv(out / f"seed_{seed}" / "history.csv")
        assert seeds.loc[seed, "best"] == pytest.approx(history["objective"].min(), rel=1e-11)
    assert "best J over 2 optimiser seeds" in capsys.readouterr().out


BAD = [
    (["--population", "lots"], "--population"),
    (["--convergence", "5,1e-3"], "--convergence"),
    (["--convergence", "5,0,0.05"], "--convergence"),
    (["--convergence", "0,1e-3,0.05"], "--convergence"),
    (["--tunables", "kx,kv"], "--tunables"),
    (["--tunables", "kx,"], "--tunables"),
    (["--bound", "kx=3:1"], "--bound"),
    (["--bound", "kx=0:1"], "--bound"),
    (["--bound", "kv=1:2"], "--bound"),
    (["--bound", "kx"], "--bound"),
    (["--seeds", "1,1"], "--seeds"),
    (["--seeds", "a"], "--seeds"),
    (["--seed", "1", "--seeds", "2,3"], "--seeds"),
]


@pytest.mark.parametrize(("options", "needle"), BAD, ids=[" ".join(o) for o, _ in BAD])
def test_bad_values_are_one_line_and_exit_2(tmp_path, scenario_file, capsys, options, needle):
    """A bad value of a new option is one stderr line naming it, exit code 2, nothing written."""
    out = tmp_path / "o"
    assert _tune(scenario_file, out, "--budget", "20", "--population", "5", *options) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not out.exists()


def test_without_the_new_options_the_files_are_those_of_before(tmp_path, scenario_file, capsys):
    """A plain `wmrctl tune` writes the three files of before (no generations.csv), the
    history columns of before and the three-line header of before, and prints no convergence
    or bound line (the new lines appear only with a new option)."""
    out = tmp_path / "o"
    assert _tune(scenario_file, out, "--budget", "7", "--population", "5") == 0
    # (.wmrctl-output: the staged folder's own marker, written by every command)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "convergence.png", "history.csv", "tuned.toml",
    ]  # fmt: skip
    columns = pd.read_csv(out / "history.csv").columns.tolist()
    assert columns == [
        "evaluation", "generation", "member", "kx", "ky", "ktheta", "objective", "itae",
        "effort", "excess", "penalty", "diverged", "best_so_far",
    ]  # fmt: skip
    lines = (out / "tuned.toml").read_text().splitlines()
    assert [line.startswith("# ") for line in lines[:4]] == [True] * 4
    assert lines[3].startswith("# wmrctl scenario")  # the scenario's own first comment
    printed = capsys.readouterr().out
    assert "converged" not in printed and "at a bound" not in printed
    assert "(tuned.toml, history.csv, convergence.png)" in printed
