"""``wmrctl bench``: suites, the procedure, the scores and their intervals, the files.

Tiny suites (5 s runs at dt = 0.05 s, a few cases, a budget of 10 candidates in generations of
5) keep these fast; the known-answer cases check the intervals against results whose ranking
is known before anything runs.
"""

import importlib.util
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wmrctl.bench import (
    IncomparableError,
    SuiteError,
    compare_manifests,
    load_suite,
    read_manifest,
    run_bench,
    shipped_suites,
)
from wmrctl.bench.bootstrap import draw_indices, ratios_to_best
from wmrctl.bench.procedure import family_cases
from wmrctl.cli.main import main

from ..helpers import one_line_error, plugin_registered

ROOT = Path(__file__).resolve().parents[2]
COPIES = ROOT / "tests" / "plugins" / "bench_copies.py"
EXAMPLE = ROOT / "examples" / "my_controller.py"
HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None

TINY = """
[suite]
name = "tiny"
version = "1"
description = "a tiny suite for the tests"

[base.simulation]
duration = 5.0
dt = 0.05
[base.robot]
v_max = 1.0
w_max = 4.0
[base.montecarlo]
runs = {runs}
seed = 0

[training]
description = "the paper's lemniscate, 5 s"
[training.montecarlo]
runs = 2
seed = 0

[family.line_offset]
description = "a line from 1 m beside it, heading 0.8 rad off"
[family.line_offset.simulation]
initial_pose = [-0.5, 1.0, -0.8]
[family.line_offset.reference]
kind = "line"
speed = 0.3
[family.line_offset.montecarlo]
seed = 1

[family.circle]
description = "a circle"
[family.circle.simulation]
initial_pose = [1.0, 0.0, 1.5707963267948966]
[family.circle.reference]
kind = "circle"
[family.circle.montecarlo]
seed = 2
"""

MUJOCO_FAMILY = """
[family.mujoco]
description = "the MuJoCo robot"
[family.mujoco.plant]
model = "mujoco"
[family.mujoco.montecarlo]
seed = 3
runs = 2
"""

FAST = {"budget": 10, "population": 5, "bootstrap": 200}
CLI_FAST = ["--budget", "10", "--population", "5", "--bootstrap", "200"]


def _suite(tmp_path, text=None, runs=6, name="tiny.toml"):
    path = tmp_path / name
    path.write_text(TINY.format(runs=runs) if text is None else text)
    return path


@pytest.fixture(scope="module")
def copies():
    """The test plug-ins bs_copy and bs_half, registered for the module."""
    with plugin_registered(COPIES):
        yield COPIES


# ----------------------------------------------------------------------------------------------
# Known answers


def test_two_copies_of_one_controller_are_indistinguishable(tmp_path, copies):
    """bs_copy is backstepping's law under another name with the same tunables: the same
    tuning (same budget, seed, training set) finds the same gains and scores the same cost on
    every case, so the pairwise interval of their overall scores is [1, 1], contains 1, and the
    leaderboard lists the pair as not distinguishable."""
    suite = load_suite(_suite(tmp_path))
    result = run_bench(suite, ["backstepping", "bs_copy", "fuzzy"], **FAST)
    runs = result.runs
    a = runs[runs["controller"] == "backstepping"]["cost"].to_numpy()
    b = runs[runs["controller"] == "bs_copy"]["cost"].to_numpy()
    # The same law function on the same cases and seeds (only the name differs): bit-exact.
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(
        result.tuned["backstepping"].values, result.tuned["bs_copy"].values
    )
    pairs = result.scores.pairs
    row = pairs[(pairs["a"] == "backstepping") & (pairs["b"] == "bs_copy")].iloc[0]
    assert row["ratio_lo"] <= 1.0 <= row["ratio_hi"] and not row["distinguishable"]
    same = {frozenset((x, y)) for x, y, _, _ in result.scores.indistinguishable()}
    assert frozenset(("backstepping", "bs_copy")) in same


def test_halved_gains_lose_where_a_large_offset_makes_it_obvious(tmp_path, copies):
    """Untuned, bs_half (backstepping with every gain halved) closes a 1 m offset from a line
    more slowly: its ITAE is larger on every case, so its ratio to the family's best has a
    bootstrap interval wholly above 1 and backstepping wins that family."""
    suite = load_suite(_suite(tmp_path, runs=8))
    result = run_bench(suite, ["backstepping", "bs_half"], tune_gains=False, **FAST)
    fam = result.scores.families.set_index(["family", "controller"])
    half = fam.loc[("line_offset", "bs_half")]
    assert half["ratio_lo"] > 1.0, half
    assert fam.loc[("line_offset", "backstepping"), "best"]
    assert not result.tuned["bs_half"].tuned


# ----------------------------------------------------------------------------------------------
# Scores


def test_a_diverged_run_counts_in_the_score_and_the_failures(tmp_path):
    """A family whose scenario gives backstepping a gain of 1e150 (untuned, no actuator limits
    to saturate it): every run diverges, each costs its divergence penalty (finite, > 0) and
    stays in the family's mean, the diverged fraction is 1, the failures column counts them and
    the family ranks it below the controller that did not diverge."""
    text = TINY.format(runs=4).replace("[base.robot]\nv_max = 1.0\nw_max = 4.0\n", "")
    text += "\n[family.circle.backstepping]\nkx = 1e150\n"
    suite = load_suite(_suite(tmp_path, text))
    result = run_bench(suite, ["backstepping", "linear"], tune_gains=False, **FAST)
    runs = result.runs
    mine = runs[(runs["family"] == "circle") & (runs["controller"] == "backstepping")]
    assert (mine["status"] == "diverged").all()
    assert np.isfinite(mine["cost"]).all() and (mine["cost"] > 0).all()
    np.testing.assert_array_equal(mine["cost"], mine["penalty"])
    fam = result.scores.families.set_index(["family", "controller"])
    row = fam.loc[("circle", "backstepping")]
    assert row["diverged_fraction"] == 1.0 and row["diverged"] == 4
    assert row["score"] == pytest.approx(mine["cost"].mean(), rel=1e-12)
    assert row["ratio"] > 1.0 and fam.loc[("circle", "linear"), "best"]
    board = result.scores.overall.set_index("controller")
    assert board.loc["backstepping", "failures"] == 4
    assert board.loc["linear", "failures"] == 0


def test_bootstrap_interval_contains_the_estimate_and_shrinks_with_more_cases(tmp_path):
    """The percentile interval of a family score contains the mean over the cases (the point
    estimate), and with 16 times the cases of the same distribution it is narrower (the
    standard error of a mean falls as 1 / sqrt(n): about 4 times)."""
    widths = {}
    for runs in (6, 96):
        suite = load_suite(_suite(tmp_path, runs=runs, name=f"s{runs}.toml"))
        result = run_bench(suite, ["backstepping"], tune_gains=False, **FAST)
        fam = result.scores.families.set_index("family")
        for name, row in fam.iterrows():
            assert row["score_lo"] <= row["score"] <= row["score_hi"], (runs, name)
        row = fam.loc["line_offset"]
        widths[runs] = row["score_hi"] - row["score_lo"]
    assert widths[96] < 0.6 * widths[6], widths


def test_paired_bootstrap_uses_the_same_cases_for_every_controller():
    """The resampled indices depend on the seed and the family only; a ratio to the best is 1
    for the best and the score over the best otherwise."""
    a = draw_indices(0, 1, 3, 10, 50)
    np.testing.assert_array_equal(a, draw_indices(0, 1, 3, 10, 50))
    assert not np.array_equal(a, draw_indices(0, 2, 3, 10, 50))
    assert a.min() >= 0 and a.max() < 10
    np.testing.assert_allclose(ratios_to_best(np.array([2.0, 1.0, 4.0])), [2.0, 1.0, 4.0])


# ----------------------------------------------------------------------------------------------
# Files, backends, manifests


def _files(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}  # fmt: skip


def test_same_seed_same_bytes_in_process_pool_and_dask(tmp_path, cluster, copies):
    """Every file of a bench (a plug-in through --plugin, and the MuJoCo family's per-case
    tasks when MuJoCo is installed) is the same bytes in-process (--workers 1), on a local
    pool (--workers 2) and on a Dask LocalCluster: no timing, path or backend in any file."""
    text = TINY.format(runs=4) + (MUJOCO_FAMILY if HAS_MUJOCO else "")
    suite = _suite(tmp_path, text)
    outs = {}
    for label, opts in {
        "one": ["--workers", "1"],
        "two": ["--scheduler", "local", "--workers", "2"],
        "dask": ["--scheduler", cluster.scheduler_address],
    }.items():
        out = tmp_path / label
        argv = ["--plugin", str(COPIES), "bench", "--suite", str(suite), "--controllers",
                "backstepping,bs_copy,linear", *CLI_FAST, *opts, "--out", str(out)]  # fmt: skip
        assert main(argv) == 0, label
        outs[label] = _files(out)
    assert "ranking.png" in outs["one"] and "tuned/bs_copy.toml" in outs["one"]
    # The same code on the same inputs in every process: byte-identical by design.
    assert outs["two"] == outs["one"]
    assert outs["dask"] == outs["one"]
    runs = pd.read_csv(tmp_path / "one" / "runs.csv")
    assert set(runs["family"]) == {"line_offset", "circle"} | ({"mujoco"} if HAS_MUJOCO else set())


def test_output_files_and_manifest(tmp_path):
    """The folder holds every file of the issue; the manifest names the suite version, the
    wmrctl version and every controller's code version; suite.toml is the suite as run and
    loads again; leaderboard.csv ranks by the overall score."""
    suite = _suite(tmp_path)
    out = tmp_path / "out"
    argv = ["bench", "--suite", str(suite), "--controllers", "backstepping,linear", *CLI_FAST,
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    names = {p.name for p in out.iterdir()}
    assert {"leaderboard.md", "leaderboard.csv", "families.csv", "runs.csv", "tuned",
            "ranking.png", "suite.toml", "bench.toml"} <= names  # fmt: skip
    m = read_manifest(out)
    assert m["bench"]["suite"] == "tiny" and m["bench"]["suite_version"] == "1"
    assert m["bench"]["budget"] == 10 and m["controllers"]["linear"]["version"]
    assert (out / "suite.toml").read_text() == suite.read_text()
    load_suite(out / "suite.toml")
    board = pd.read_csv(out / "leaderboard.csv")
    assert list(board["rank"]) == [1, 2] and board["overall"].is_monotonic_increasing
    assert board["overall"].iloc[0] >= 1.0
    fam = pd.read_csv(out / "families.csv")
    assert len(fam) == 4 and (fam.groupby("family")["ratio"].min() == 1.0).all()
    md = (out / "leaderboard.md").read_text()
    assert "budget of **10 candidate evaluations**" in md and "## Versions" in md
    tuned = tomllib.loads((out / "tuned" / "linear.toml").read_text())
    assert "linear" in tuned


def test_manifest_comparison_refuses_a_different_suite_or_controller_version(tmp_path):
    """compare_manifests accepts a result compared with itself (returning the controllers it
    shares) and refuses, in one line, a different suite version or controller code version."""
    suite = _suite(tmp_path)
    out = tmp_path / "out"
    assert main(["bench", "--suite", str(suite), "--controllers", "backstepping", *CLI_FAST,
                 "--out", str(out)]) == 0  # fmt: skip
    m = read_manifest(out)
    assert compare_manifests(out, out) == ("backstepping",)
    other = {**m, "bench": {**m["bench"], "suite_version": "2"}}
    with pytest.raises(IncomparableError, match="version 1 and version 2") as exc:
        compare_manifests(m, other)
    assert len(str(exc.value).splitlines()) == 1
    changed = {**m, "controllers": {"backstepping": {**m["controllers"]["backstepping"],
                                                     "version": "2"}}}  # fmt: skip
    with pytest.raises(IncomparableError, match="controller backstepping"):
        compare_manifests(m, changed)


def test_a_user_plugin_runs_end_to_end_on_the_command_line(tmp_path, capsys):
    """examples/my_controller.py (the Samson controller) through --plugin: tuned, scored and
    ranked beside a built-in, its tuned scenario written."""
    from wmrctl.registry import controller_names, unregister_controller

    before = set(controller_names())
    out = tmp_path / "out"
    argv = ["--plugin", str(EXAMPLE), "bench", "--suite", str(_suite(tmp_path)),
            "--controllers", "samson,backstepping", *CLI_FAST, "--out", str(out)]  # fmt: skip
    try:
        assert main(argv) == 0
    finally:
        for name in set(controller_names()) - before:
            unregister_controller(name)
    printed = capsys.readouterr().out
    assert "samson" in printed and "wall time" in printed
    assert (out / "tuned" / "samson.toml").is_file()
    assert set(pd.read_csv(out / "leaderboard.csv")["controller"]) == {"samson", "backstepping"}


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["--suite", "nope"], ["unknown suite 'nope'", "wmr-track-v1"]),
        (["--controllers", "nope"], ["--controllers", "unknown controller 'nope'"]),
        (["--budget", "3"], ["--budget", "must be >= the population size (20)"]),
        (["--budget", "many"], ["--budget", "expected an integer"]),
        (["--bootstrap", "0"], ["--bootstrap", "must be >= 1"]),
        (["--population", "2"], ["--population", "must be >= 5"]),
    ],
)
def test_bad_input_is_one_line_exit_2_and_no_folder(tmp_path, capsys, argv, needles):
    """An unknown suite or controller, a bad budget, bootstrap or population: one line naming
    the option, exit code 2, no output folder."""
    out = tmp_path / "out"
    assert main(["bench", *argv, "--out", str(out)]) == 2
    one_line_error(capsys, *needles)
    assert not out.exists()


def test_a_bad_suite_is_one_line_naming_the_family_and_key(tmp_path, capsys):
    """A family with a bad value, or a held-out family drawn with the training seed, is one
    line naming the file, the family and the key, before anything runs (exit 2)."""
    bad = TINY.format(runs=4).replace("speed = 0.3", "speed = -1.0")
    path = _suite(tmp_path, bad)
    with pytest.raises(SuiteError, match=r"\[family.line_offset\].*speed"):
        load_suite(path)
    assert main(["bench", "--suite", str(path), "--out", str(tmp_path / "o")]) == 2
    one_line_error(capsys, "family.line_offset", "speed")
    same_seed = TINY.format(runs=4).replace("[family.circle.montecarlo]\nseed = 2",
                                            "[family.circle.montecarlo]\nseed = 0")  # fmt: skip
    with pytest.raises(SuiteError, match="training family's seed"):
        load_suite(_suite(tmp_path, same_seed, name="seed.toml"))
    with pytest.raises(SuiteError, match=r"unknown table \[extra\]"):
        load_suite(_suite(tmp_path, TINY.format(runs=4) + "\n[extra]\n", name="extra.toml"))


def test_the_shipped_suite_loads_and_covers_the_issue():
    """wmr-track-v1 ships in the package (wmrctl/data/suites, declared as package data) and
    validates, every family, without running: a training family and >= 8 held-out families of
    >= 32 cases with their own seeds, covering every reference kind, a path that stops, a cusp,
    the sinusoid / step / noise disturbances, Delta up to +-0.3, dt = 0.05 s, a lab robot's
    limits, pose measurement noise (each case its own noise stream) and a MuJoCo family with a
    low floor friction."""
    assert "wmr-track-v1" in shipped_suites()
    suite = load_suite("wmr-track-v1")
    assert suite.version and suite.training.runs >= 1
    fams = suite.families
    assert len(fams) >= 8 and all(f.runs >= 32 for f in fams)
    seeds = [f.seed for f in fams]
    assert len(set(seeds)) == len(seeds) and suite.training.seed not in seeds
    scen = [f.scenario for f in fams]
    assert {s.reference.kind for s in scen} == {"lemniscate", "circle", "line", "waypoints"}
    assert {"sinusoid", "step", "noise"} <= {s.disturbance.kind for s in scen}
    assert max(s.montecarlo.uncertainty[1] for s in scen) >= 0.3
    assert min(s.montecarlo.uncertainty[0] for s in scen) <= -0.3
    assert any(s.simulation.dt == 0.05 for s in scen)
    assert any(s.robot.v_max == 0.5 and s.robot.w_max == 2.0 for s in scen)
    noisy = [f for f in fams if f.scenario.sensor.kind == "noise"]
    assert noisy and noisy[0].scenario.sensor.position_rms == 0.01
    seeds = family_cases(noisy[0])["sensor.seed"]
    assert len(set(seeds)) == noisy[0].runs  # every case its own noise stream
    mj = [f for f in fams if f.needs_mujoco]
    assert mj and mj[0].scenario.mujoco.floor_friction < 1.0
    cusp = suite.family("cusp").scenario.reference.points
    assert cusp[1] == cusp[3] and cusp[0] == cusp[4]  # out and back: v_r passes through 0
    assert all(20.0 <= s.simulation.duration <= 60.0 for s in scen)
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "data/suites/*/*.toml" in pyproject["tool"]["setuptools"]["package-data"]["wmrctl"]


def test_help_defaults_agree_with_the_library():
    """The defaults --help states without importing the bench are the library's."""
    from wmrctl.analysis.tuning import DEFAULT_POPULATION, MIN_POPULATION
    from wmrctl.bench import DEFAULT_BOOTSTRAP, DEFAULT_BUDGET, DEFAULT_SUITE
    from wmrctl.cli.bench import HELP_DEFAULTS

    assert HELP_DEFAULTS == {
        "suite": DEFAULT_SUITE, "budget": DEFAULT_BUDGET, "bootstrap": DEFAULT_BOOTSTRAP,
        "population": DEFAULT_POPULATION, "min_population": MIN_POPULATION,
    }  # fmt: skip


def test_a_format_1_suite_defaults_to_the_six_controllers_v1_was_published_with():
    """The v1 result stays reproducible by its documented command as controllers are added:
    without ``--controllers``, a format-1 suite benches ``V1_CONTROLLERS`` (the list the
    committed v1 manifest records), not every registered controller (lqi, mpc and the ablations
    are registered now; each would move every v1 ratio to the best of a family)."""
    import tomllib
    from pathlib import Path

    from wmrctl import registry
    from wmrctl.bench.suite import V1_CONTROLLERS

    root = Path(__file__).parents[2]
    folder = "bench-v1" if (root / "reports" / "bench-v1").is_dir() else "bench"
    manifest = tomllib.loads((root / "reports" / folder / "bench.toml").read_text("utf-8"))
    if manifest["bench"]["suite"] == "wmr-track-v1":
        assert list(V1_CONTROLLERS) == manifest["bench"]["controllers"]
    assert set(registry.controller_names()) > set(V1_CONTROLLERS)
