"""``wmrctl sweep``: grid specs, runs equal to the batch engine's one by one, structural keys in
batches of their own, byte-identical files on every executor, and the command line."""

import numpy as np
import pandas as pd
import pytest

from wmrctl import simulate, with_overrides
from wmrctl.analysis.montecarlo import sample_cases
from wmrctl.analysis.sweep import (
    COUNT_COLUMNS,
    METRICS,
    STATISTICS,
    Grid,
    check_metrics,
    parse_grid,
    run_sweep,
)
from wmrctl.cli import main as cli
from wmrctl.core.metrics import COLUMNS as METRIC_COLUMNS
from wmrctl.engines.batch import case_scenario
from wmrctl.scenario import ScenarioError, scenario_to_toml

FILES = ("points.csv", "summary.csv", "map_rmse_ss_pos.png", "map_diverged.png", "scenario.toml")


@pytest.fixture(scope="module")
def tiny(paper):
    """The paper scenario cut to 1.5 s: a small sweep takes well under a second."""
    return with_overrides(paper, {"simulation.duration": 1.5})


@pytest.fixture(scope="module")
def tiny_file(tiny, tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "tiny.toml"
    path.write_text(scenario_to_toml(tiny), encoding="utf-8")
    return path


def run_cli(args, capsys):
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    ("text", "grid"),
    [
        ("plant.uncertainty=-0.2:0.2:3", Grid("plant.uncertainty", None, "plant.uncertainty",
                                               (-0.2, 0.0, 0.2))),
        ("simulation.dt=0.01,0.02", Grid("simulation.dt", None, "simulation.dt", (0.01, 0.02))),
        ("fuzzy.kv=log:1:100:3", Grid("fuzzy.kv", None, "fuzzy.kv", (1.0, 10.0, 100.0), True)),
        ("disturbance.amplitude[x]=0,0.1", Grid("disturbance.amplitude", 0,
                                                "disturbance.amplitude[x]", (0.0, 0.1))),
        ("simulation.initial_pose[2]=0.5", Grid("simulation.initial_pose", 2,
                                                "simulation.initial_pose[theta]", (0.5,))),
    ],
)  # fmt: skip
def test_grid_forms_parse(text, grid):
    """Each grid form (linear range, list, log range, an element by name or index) gives the
    key, the element, the column label and the values."""
    got = parse_grid(text)
    assert (got.key, got.element, got.label, got.log) == (grid.key, grid.element, grid.label,
                                                          grid.log)  # fmt: skip
    np.testing.assert_allclose(got.values, grid.values, rtol=1e-12)


@pytest.mark.parametrize(
    "text",
    [
        "plant.uncertainty",
        "plant.uncertainty=-0.2:0.2",
        "plant.uncertainty=a,b",
        "plant.uncertainty=0:1:0",
        "plant.uncertainty=0:1:x",
        "fuzzy.kv=log:0:1:3",
        "plant.uncertainty=0,0",
        "disturbance.amplitude[q]=0,1",
        "uncertainty=0,1",
    ],
)
def test_bad_grid_is_one_line(text):
    """A malformed grid spec is a ScenarioError of one line that names the option."""
    with pytest.raises(ScenarioError) as info:
        parse_grid(text)
    assert "\n" not in str(info.value)
    assert "--grid" in str(info.value)


def test_bad_grid_value_names_the_key(tiny):
    """A value out of the key's domain is refused before any run, naming the key."""
    with pytest.raises(ScenarioError, match="plant.uncertainty") as info:
        run_sweep(tiny, ["plant.uncertainty=-3,0", "simulation.dt=0.01,0.02"])
    assert "\n" not in str(info.value)


def test_two_d_sweep_equals_simulating_each_run(tiny):
    """Every row of a 2-D sweep with seeds is the run of the scenario with the seed's sampled
    case and the grid values, simulated on its own (metrics to 1e-9)."""
    sweep = run_sweep(
        tiny, ["plant.uncertainty=-0.2,0.2", "disturbance.amplitude[y]=0,0.06"], seeds=2
    )
    assert len(sweep.points) == 2 * 2 * 2 * 2
    assert sweep.batches == 1
    cases = sample_cases(tiny, runs=2)
    for _, row in sweep.points.iterrows():
        sc = case_scenario(tiny, cases, int(row["seed"]))
        amplitude = list(sc.disturbance.amplitude)
        amplitude[1] = row["disturbance.amplitude[y]"]
        sc = with_overrides(
            sc,
            {"plant.uncertainty": row["plant.uncertainty"], "disturbance.amplitude": amplitude},
        )
        ref = simulate(sc, row["controller"], engine="direct")
        assert ref.status == row["status"] == "ok"
        for m in METRIC_COLUMNS:
            np.testing.assert_allclose(row[m], ref.metrics[m], rtol=1e-9, err_msg=m)
        # The derived position error is the RMS of |p_r - p| over the steady-state window.
        np.testing.assert_allclose(
            row["rmse_ss_pos"],
            np.hypot(ref.metrics["rmse_ss_err_x"], ref.metrics["rmse_ss_err_y"]),
            rtol=1e-12,
        )


def test_summary_statistics_are_those_of_the_points(tiny):
    """summary.csv is computed from points.csv: per cell the mean, the 95th percentile and the
    largest value of each chosen metric over the seeds, one row per controller and grid point."""
    sweep = run_sweep(
        tiny, ["plant.uncertainty=-0.2,0.2", "disturbance.amplitude[x]=0,0.06"], seeds=4,
        metrics=["rmse_ss_pos", "itae_e_y"],
    )  # fmt: skip
    labels = ["plant.uncertainty", "disturbance.amplitude[x]"]
    s = sweep.summary
    assert list(s.columns) == ["controller", *labels, *COUNT_COLUMNS, *(
        f"{m}_{st}" for m in ("rmse_ss_pos", "itae_e_y") for st in STATISTICS)]  # fmt: skip
    assert len(s) == 2 * 4 and (s["runs"] == 4).all()
    for _, row in s.iterrows():
        cell = sweep.points[
            (sweep.points.controller == row.controller)
            & (sweep.points[labels[0]] == row[labels[0]])
            & (sweep.points[labels[1]] == row[labels[1]])
        ]
        for m in ("rmse_ss_pos", "itae_e_y"):
            v = cell[m].to_numpy(float)
            assert row[f"{m}_mean"] == pytest.approx(v.mean(), rel=1e-12)
            assert row[f"{m}_worst"] == v.max()
            assert v.min() <= row[f"{m}_p95"] <= v.max()
    # The seeds differ (sampled initial poses, phases), so the statistics are not all equal.
    assert (s["rmse_ss_pos_worst"] > s["rmse_ss_pos_mean"]).all()


@pytest.mark.parametrize("bad", ["nope", "rmse_ss", "diverged,nope"])
def test_unknown_metric_is_one_line_listing_the_valid_ones(bad):
    """An unknown metric is refused in one line that names it and lists every valid metric."""
    with pytest.raises(ScenarioError) as info:
        check_metrics([bad])
    msg = str(info.value)
    assert "\n" not in msg and "--metric" in msg and "rmse_ss_pos" in msg and "effort_w" in msg
    assert all(m in msg for m in METRICS)


def test_structural_key_runs_in_batches_of_its_own(tiny):
    """A key the batch engine cannot vary per run (dt) splits the grid into one batch per value,
    and each run is the scenario with that dt; without seeds nothing is sampled."""
    sweep = run_sweep(
        tiny, ["simulation.dt=0.01,0.02", "backstepping.kx=1,3"], controllers="backstepping"
    )
    assert sweep.batches == 2
    assert sweep.sampled == ()
    assert list(sweep.points["seed"]) == [0] * 4
    for _, row in sweep.points.iterrows():
        sc = with_overrides(
            tiny, {"simulation.dt": row["simulation.dt"], "backstepping.kx": row["backstepping.kx"]}
        )
        ref = simulate(sc, "backstepping", engine="direct")
        for m in METRIC_COLUMNS:
            np.testing.assert_allclose(row[m], ref.metrics[m], rtol=1e-9, err_msg=m)


def test_summary_counts_diverged_runs(tiny):
    """A diverging cell is counted in summary.csv (diverged fraction 1, no statistics), never
    folded silently into the means; the others have every statistic."""
    sweep = run_sweep(
        tiny, ["simulation.dt=0.01,0.1", "backstepping.kx=1,500"], controllers="backstepping"
    )
    m = sweep.summary.set_index(["simulation.dt", "backstepping.kx"])
    stats = [f"rmse_ss_pos_{st}" for st in STATISTICS]
    assert list(sweep.summary.columns[-len(COUNT_COLUMNS) - 3 :]) == [*COUNT_COLUMNS, *stats]
    bad = m.loc[(0.1, 500.0)]
    assert bad["diverged"] == bad["runs"] == 1 and bad["diverged_fraction"] == 1.0
    assert np.isnan(bad[stats].to_numpy(float)).all()
    good = m.loc[(0.01, 1.0)]
    assert good["diverged"] == 0 and np.isfinite(good[stats].to_numpy(float)).all()
    assert sweep.n_diverged["backstepping"] == int(m["diverged"].sum()) >= 1


@pytest.mark.slow  # the quick suite's heaviest (issue 22: README command <= 5 min); CI runs -m slow
def test_maps_of_three_grids_and_six_controllers(tiny, tmp_path):
    """One figure per metric: a panel per controller and a row per value of the third grid,
    one colour bar, axes in the grids' units (log for a log grid); diverged cells exist."""
    from wmrctl.controllers.builtin import BUILTINS
    from wmrctl.reporting.sweep import map_panels, write_sweep

    # Six of wmrctl's built-ins (the first six registered; lqi, mpc and the ablations follow).
    own = [c.name for c in BUILTINS[:6]]
    sweep = run_sweep(
        tiny, ["simulation.dt=0.01,0.1", "backstepping.kx=log:1:500:3", "plant.uncertainty=0,0.2"],
        controllers=own, metrics=["rmse_ss_pos", "diverged"],
    )  # fmt: skip
    fig, axes = map_panels(sweep, "rmse_ss_pos")
    assert axes.shape == (2, len(sweep.controllers)) == (2, 6)
    assert axes[0, 0].get_yscale() == "log" and axes[0, 0].get_xscale() == "linear"
    assert axes[-1, 0].get_xlabel() == "simulation.dt [s]"
    assert axes[0, 0].get_ylabel() == "backstepping.kx [1/s]"
    assert len(fig.axes) == 2 * 6 + 1  # the panels and one colour bar
    assert "paper-lemniscate" in fig.get_suptitle() and "mean over" not in fig.get_suptitle()
    write_sweep(sweep, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "map_diverged.png",
        "map_rmse_ss_pos.png",
        "points.csv",
        "scenario.toml",
        "summary.csv",
    ]
    assert sweep.n_diverged["backstepping"] >= 1


GRIDS = ["--grid", "plant.uncertainty=-0.2:0.2:3", "--grid", "simulation.dt=0.01,0.02",
         "--grid", "disturbance.amplitude[x]=0,0.05"]  # fmt: skip


def test_cli_end_to_end_and_byte_identical_on_two_workers(tiny_file, tmp_path, capsys):
    """``wmrctl sweep`` writes its files, one row per controller × point × seed; in-process and
    with two worker processes the files are byte-identical."""
    args = ["sweep", str(tiny_file), *GRIDS, "--seeds", "2"]
    code, out, err = run_cli([*args, "--out", str(tmp_path / "a"), "--workers", "1"], capsys)
    assert code == 0, err
    assert "2 batch(es)" in out
    code, _, err = run_cli([*args, "--out", str(tmp_path / "b"), "--workers", "2"], capsys)
    assert code == 0, err
    # The same code on the same inputs in every process: byte-identical by design.
    for f in FILES:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    points = pd.read_csv(tmp_path / "a" / "points.csv")
    assert len(points) == 2 * 12 * 2
    assert list(points.columns[:6]) == [
        "controller", "plant.uncertainty", "simulation.dt", "disturbance.amplitude[x]", "seed",
        "status",
    ]  # fmt: skip
    assert points.columns[-1] == "rmse_ss_pos"
    assert len(pd.read_csv(tmp_path / "a" / "summary.csv")) == 2 * 12
    assert (tmp_path / "a" / "map_rmse_ss_pos.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_metric_option_chooses_the_maps(tiny_file, tmp_path, capsys):
    """``--metric`` (repeatable) chooses the summary columns and the maps, one PNG each."""
    args = ["sweep", str(tiny_file), *GRIDS[:4], "--metric", "maxabs_e_y", "--metric",
            "effort_w", "--controllers", "backstepping", "--out", str(tmp_path / "m")]  # fmt: skip
    code, _, err = run_cli(args, capsys)
    assert code == 0, err
    names = sorted(p.name for p in (tmp_path / "m").iterdir() if not p.name.startswith("."))
    assert names == ["map_effort_w.png", "map_maxabs_e_y.png", "points.csv", "scenario.toml",
                     "summary.csv"]  # fmt: skip
    summary = pd.read_csv(tmp_path / "m" / "summary.csv")
    assert [c for c in summary.columns if c.endswith("_mean")] == ["maxabs_e_y_mean",
                                                                   "effort_w_mean"]  # fmt: skip


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--controllers", "nope"], "--controllers"),
        (["--grid", "plant.uncertainty=1:2"], "--grid"),
        (["--seeds", "-1"], "--seeds"),
        (["--metric", "rmse_pos"], "--metric"),
    ],
)
def test_cli_bad_input_exit_2(tiny_file, tmp_path, capsys, extra, needle):
    """An unknown controller, a bad grid or a bad seed count is one line, exit 2, no folder."""
    grids = GRIDS[:4] if extra[0] != "--grid" else GRIDS[:2]
    code, _, err = run_cli(
        ["sweep", str(tiny_file), *grids, *extra, "--out", str(tmp_path / "x")], capsys
    )
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_cli_needs_two_grids(tiny_file, tmp_path, capsys):
    """One grid is not a map: one line, exit 2."""
    code, _, err = run_cli(
        ["sweep", str(tiny_file), *GRIDS[:2], "--out", str(tmp_path / "x")], capsys
    )
    assert code == 2 and "two or three grids" in err


def test_cli_files_byte_identical_on_a_dask_cluster(tiny_file, tmp_path, capsys):
    """The same sweep (a structural dt grid, so several batches, and seeds) writes the same
    bytes in-process and on a Dask LocalCluster of two process workers started by wmrctl."""
    pytest.importorskip("distributed")
    args = ["sweep", str(tiny_file), *GRIDS, "--seeds", "2"]
    code, _, err = run_cli([*args, "--out", str(tmp_path / "a"), "--workers", "1"], capsys)
    assert code == 0, err
    code, _, err = run_cli(
        [*args, "--out", str(tmp_path / "d"), "--scheduler", "dask", "--workers", "2"], capsys
    )
    assert code == 0, err
    # The same code on the same inputs in every process: byte-identical by design.
    for f in FILES:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "d" / f).read_bytes(), f
