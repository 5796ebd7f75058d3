"""The Monte Carlo study: [montecarlo] ranges, sampling, statistics, any registered controller, and
``wmrctl montecarlo``."""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from wmrctl import with_overrides
from wmrctl.analysis.montecarlo import (
    STATISTICS,
    percentile,
    run_study,
    sample_cases,
    summary_table,
)
from wmrctl.cli import main as cli
from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.controllers.scenarios import parse_scenario
from wmrctl.core.metrics import COLUMNS as METRIC_COLUMNS
from wmrctl.engines.execution import Execution
from wmrctl.registry import register_controller, unregister_controller
from wmrctl.reporting.montecarlo import metric_title, metric_unit
from wmrctl.scenario import MonteCarlo, ScenarioError, scenario_to_toml
from wmrctl.scenario.schema import Section, ge, key

FILES = ("runs.csv", "summary.csv", "distributions.png", "scenario.toml")


@pytest.fixture(scope="module")
def tiny(paper):
    """The paper scenario cut to 2 s: a study of a few cases takes a second or two."""
    return with_overrides(paper, {"simulation.duration": 2.0})


@pytest.fixture(scope="module")
def tiny_file(tiny, tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "tiny.toml"
    path.write_text(scenario_to_toml(tiny), encoding="utf-8")
    return path


def run_cli(args, capsys):
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_builtin_section_and_round_trip(paper):
    """The built-in scenario carries the [montecarlo] section of the docs, and it survives a
    TOML round trip."""
    mc = paper.montecarlo
    assert (mc.runs, mc.seed, mc.uncertainty) == (1000, 0, (-0.2, 0.2))
    assert mc.phase_max == (2 * math.pi,) * 3
    assert parse_scenario(scenario_to_toml(paper)) == paper


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"uncertainty": [0.3, 0.1]}, r"\[montecarlo\] uncertainty: needs min <= max"),
        ({"uncertainty": [-1.5, 0.1]}, r"\[montecarlo\] uncertainty: every element must be > -1"),
        ({"amplitude_max": [0.04, 0.0, 0.1], "amplitude_min": [0.0, 0.01, 0.0]}, "amplitude_max"),
        ({"runs": 0}, r"\[montecarlo\] runs: must be >= 1"),
        ({"pose_offset": [0.1, -0.1, 0.0]}, r"pose_offset: every element must be >= 0"),
    ],
)
def test_bad_ranges_are_one_line_errors(paper, overrides, message):
    """Ranges with min > max, Δ <= -1, a negative half-width or no runs are refused, naming the
    key in one line."""
    with pytest.raises(ScenarioError, match=message) as err:
        with_overrides(paper, {f"montecarlo.{k}": v for k, v in overrides.items()})
    assert "\n" not in str(err.value)


def test_sampling_stays_in_the_ranges_and_follows_the_seed(paper):
    """Every sampled value lies in its range; the same seed draws the same cases, another
    seed different ones; a fixed range (min = max) gives that value."""
    sc = with_overrides(paper, {"montecarlo.uncertainty": [0.1, 0.1]})
    a = sample_cases(sc, runs=200, seed=5)
    b = sample_cases(sc, runs=200, seed=5)
    c = sample_cases(sc, runs=200, seed=6)
    mc = sc.montecarlo
    assert set(a) == {
        "plant.uncertainty",
        "disturbance.amplitude",
        "disturbance.phase",
        "simulation.initial_pose",
    }
    assert (a["plant.uncertainty"] == 0.1).all()
    amp = a["disturbance.amplitude"]
    assert amp.shape == (200, 3)
    assert ((amp >= mc.amplitude_min) & (amp <= mc.amplitude_max)).all()
    assert ((a["disturbance.phase"] >= 0) & (a["disturbance.phase"] <= 2 * math.pi)).all()
    offset = a["simulation.initial_pose"] - np.asarray(sc.simulation.initial_pose)
    assert (np.abs(offset) <= mc.pose_offset).all()
    assert all(np.array_equal(a[k], b[k]) for k in a)
    assert not np.array_equal(a["simulation.initial_pose"], c["simulation.initial_pose"])


def test_sampled_quantities_follow_the_disturbance_kind(paper):
    """Phases exist only for a sinusoid, amplitudes for sinusoid, step and noise; Δ and the
    initial poses are the same draws whatever the kind."""
    sin = sample_cases(paper, runs=10, seed=1)
    noise = sample_cases(with_overrides(paper, {"disturbance": {"kind": "noise"}}), 10, 1)
    none = sample_cases(with_overrides(paper, {"disturbance": {"kind": "none"}}), 10, 1)
    assert "disturbance.phase" not in noise and "disturbance.amplitude" in noise
    assert set(none) == {"plant.uncertainty", "simulation.initial_pose"}
    for k in none:
        assert np.array_equal(sin[k], none[k]) and np.array_equal(sin[k], noise[k])


def test_percentile_is_numpys_and_inf_aware():
    """Linear-interpolation percentiles as np.percentile; next to inf (never settled) inf."""
    v = np.random.default_rng(0).normal(size=37)
    for q in (5.0, 50.0, 95.0):
        assert percentile(v, q) == pytest.approx(np.percentile(v, q), abs=1e-12)
    assert percentile([1.0, 2.0, math.inf, math.inf], 95.0) == math.inf
    assert percentile([1.0, 2.0, 3.0, math.inf], 50.0) == 2.5


def test_summary_statistics_over_the_runs_that_did_not_diverge():
    """mean, std (ddof 1), percentiles and worst are over the ok runs; diverged runs counted."""
    runs = pd.DataFrame(
        {
            "controller": ["a"] * 4,
            "status": ["ok", "ok", "ok", "diverged"],
            **{m: [1.0, 2.0, 4.0, np.nan] for m in METRIC_COLUMNS},
        }
    )
    row = summary_table(runs).set_index("metric").loc["rmse_err_x"]
    assert (row["runs"], row["diverged"], row["mean"], row["worst"]) == (3, 1, 7 / 3, 4.0)
    assert row["std"] == pytest.approx(np.std([1.0, 2.0, 4.0], ddof=1))
    assert row["p50"] == 2.0


def test_every_metric_has_a_unit_and_a_title():
    """The figure and the printed table label every metric column with a unit."""
    for m in METRIC_COLUMNS:
        assert metric_unit(m) and metric_title(m)
    assert metric_unit("itae_e_theta") == "rad·s²" and metric_unit("settle_err_x") == "s"


def test_command_writes_the_study(tiny_file, tmp_path, capsys):
    """``wmrctl montecarlo`` writes runs.csv (one row per case and controller: the sampled
    values, status, every metric of metrics.csv), summary.csv (per controller and metric),
    the figure and the scenario as run, prints the table, and nothing on stderr."""
    out = tmp_path / "mc"
    code, stdout, stderr = run_cli(
        ["montecarlo", str(tiny_file), "--runs", "3", "--seed", "4", "--out", str(out)], capsys
    )
    assert code == 0, stderr
    assert stderr == ""
    # (plus the hidden marker of wmrctl.output that lets --force replace the folder)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(FILES)
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 6 and list(runs["controller"].unique()) == ["fuzzy", "backstepping"]
    assert list(runs.columns[:3]) == ["run", "controller", "plant.uncertainty"]
    assert "disturbance.phase[theta]" in runs.columns
    assert list(runs.columns[-len(METRIC_COLUMNS) - 1 :]) == ["status", *METRIC_COLUMNS]
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary.columns) == ["controller", "metric", *STATISTICS]
    assert len(summary) == 2 * len(METRIC_COLUMNS)
    assert "rmse_err_x [m]" in stdout and "3 cases (seed 4)" in stdout
    written = parse_scenario((out / "scenario.toml").read_text(encoding="utf-8"))
    assert (written.montecarlo.runs, written.montecarlo.seed) == (3, 4)


def test_same_seed_same_files_byte_for_byte(tiny_file, tmp_path, capsys):
    """Two studies with the same scenario and seed write identical files, byte for byte (another
    seed draws other cases: test_sampling_stays_in_the_ranges_and_follows_the_seed)."""
    args = ["montecarlo", str(tiny_file), "--runs", "3", "--seed", "9"]
    for name in ("a", "b"):
        code, _, err = run_cli([*args, "--out", str(tmp_path / name)], capsys)
        assert code == 0, err
    # The same code on the same inputs: byte-identical by design.
    for f in FILES:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_bad_options_write_nothing(tiny_file, tmp_path, capsys):
    """--runs 0 and --workers 0 are one-line errors with exit code 2, and no folder appears."""
    for extra, message in (
        (["--runs", "0"], "[montecarlo] runs"),
        (["--workers", "0"], "--workers"),
    ):
        out = tmp_path / "never"
        code, stdout, stderr = run_cli(
            ["montecarlo", str(tiny_file), *extra, "--out", str(out)], capsys
        )
        assert code == cli.EXIT_BAD_INPUT
        assert message in stderr and stderr.count("\n") == 1
        assert not out.exists()


def test_diverging_runs_are_reported_and_written(tiny, tmp_path, capsys):
    """With the feed-forward weights far above 1/Δ (γΔ = 5: eq. (9)'s recursion grows) every
    fuzzy case diverges: the files are still written with status diverged and empty metrics,
    backstepping's runs are fine, and the exit code is 3. ([fuzzy] kv < 0, positive feedback,
    is refused at load.)"""
    path = tmp_path / "unstable.toml"
    unstable = with_overrides(tiny, {"fuzzy.gamma": [50.0, 50.0]})
    path.write_text(scenario_to_toml(unstable), encoding="utf-8")
    out = tmp_path / "mc"
    code, _, stderr = run_cli(["montecarlo", str(path), "--runs", "2", "--out", str(out)], capsys)
    assert code == cli.EXIT_DIVERGED
    assert "fuzzy: 2 of 2 runs diverged" in stderr
    runs = pd.read_csv(out / "runs.csv")
    fuzzy = runs[runs["controller"] == "fuzzy"]
    assert (fuzzy["status"] == "diverged").all() and fuzzy["rmse_err_x"].isna().all()
    assert (runs[runs["controller"] == "backstepping"]["status"] == "ok").all()


def test_study_api_matches_the_batch_runs(tiny):
    """run_study gives both controllers the same cases, and its table is theirs."""
    study = run_study(tiny, runs=3, seed=2)
    assert isinstance(tiny.montecarlo, MonteCarlo)
    assert study.scenario.montecarlo.runs == 3
    table = study.runs
    f, b = (table[table["controller"] == c] for c in ("fuzzy", "backstepping"))
    assert np.array_equal(f["plant.uncertainty"].to_numpy(), b["plant.uncertainty"].to_numpy())
    assert np.array_equal(f["plant.uncertainty"].to_numpy(), study.cases["plant.uncertainty"])
    assert study.n_diverged == {"fuzzy": 0, "backstepping": 0}


@dataclass(frozen=True)
class _ProportionalConfig(Section):
    """Test law: the reference velocities plus proportional feedback on the posture error."""

    kx: float = key(1.0, "1/s", "gain on e_x", ge(0))
    ky: float = key(4.0, "rad/(m*s)", "gain on e_y", ge(0))
    ktheta: float = key(2.0, "1/s", "gain on e_theta", ge(0))


def _proportional_law(step):
    g, r = step.gains, step.reference
    v = r.v + g["kx"] * step.e_x
    w = r.w + g["ky"] * step.e_y + g["ktheta"] * step.e_theta
    return Command(v, w)


@pytest.fixture
def proportional():
    """A controller defined here, registered after wmrctl.analysis.montecarlo was imported."""
    spec = register_controller(
        Controller(
            name="tunemc_proportional",
            config=_ProportionalConfig,
            law=_proportional_law,
            presentation=Presentation(label="proportional test law", style={"color": "tab:green"}),
        )
    )
    yield spec
    unregister_controller(spec.name)


def test_a_study_runs_any_registered_controllers_on_the_same_cases(tiny, proportional, tmp_path):
    """Controllers are resolved when the study runs: a plug-in registered after import runs beside
    a built-in on the very same cases, each controller's rows equal its own batch on those
    cases, and the figure and files are written with its label."""
    from wmrctl.engines.batch import run_batch
    from wmrctl.reporting.montecarlo import write_study

    study = run_study(tiny, runs=3, seed=2, controllers=[proportional.name, "backstepping"])
    assert list(study.results) == [proportional.name, "backstepping"]
    table = study.runs
    mine = table[table["controller"] == proportional.name]
    assert np.array_equal(mine["plant.uncertainty"].to_numpy(), study.cases["plant.uncertainty"])
    alone = run_batch(study.scenario, proportional.name, study.cases)
    # The same batch engine on the same cases (same shapes): bit-exact.
    np.testing.assert_array_equal(
        mine[list(METRIC_COLUMNS)].to_numpy(float), alone.metrics[list(METRIC_COLUMNS)]
    )
    assert (mine["status"] == "ok").all() and (mine["rmse_err_x"] > 0).all()
    write_study(study, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(FILES)
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert summary["controller"].unique().tolist() == [proportional.name, "backstepping"]


def test_study_controllers_default_to_the_paper_pair_and_refuse_unknown_names(proportional):
    """Default: the paper's pair; a comma list or "all" resolves through the registry; an unknown
    name is one line naming the registered controllers (a ValueError)."""
    from wmrctl.analysis.montecarlo import study_controllers
    from wmrctl.registry import UnknownControllerError, controller_names, default_controllers

    assert study_controllers() == default_controllers() == ("fuzzy", "backstepping")
    assert study_controllers(f"backstepping,{proportional.name}") == (
        "backstepping",
        proportional.name,
    )
    assert study_controllers("all") == controller_names()
    assert proportional.name in study_controllers("all")
    for bad in (["fuzzy", "pid"], "fuzzy,pid"):
        with pytest.raises(UnknownControllerError, match="unknown controller 'pid'") as err:
            study_controllers(bad)
        assert "\n" not in str(err.value) and proportional.name in str(err.value)
    with pytest.raises(ValueError, match="listed twice"):
        study_controllers(["fuzzy", "fuzzy"])


def test_distribution_figure_of_every_controller_is_readable(tiny):
    """With every registered controller the box-plot figure is made without pyplot, its legend
    lies off the panels, each box is labelled with its controller's registered name (never a
    role such as "proposed") and no two tick labels of a panel overlap; runs that never settle
    are counted over their box ("n never settled"), as many as the runs table has."""
    from tests.figure_checks import legends_clear_of_data, made_outside_pyplot
    from wmrctl.registry import controller_names
    from wmrctl.reporting.montecarlo import distribution_figure

    study = run_study(tiny, runs=2, seed=1, controllers="all", execution=Execution(workers=1))
    fig = made_outside_pyplot(lambda: distribution_figure(study))
    assert legends_clear_of_data(fig) == 1
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_visible()]
    for ax in panels:
        assert [t.get_text() for t in ax.get_xticklabels()] == list(controller_names())
        labels = ax.get_xticklabels()
        angle = np.radians(labels[0].get_rotation())
        if angle == 0:
            boxes = [t.get_window_extent(renderer) for t in labels]
            assert not any(a.overlaps(b) for a, b in zip(boxes, boxes[1:], strict=False))
        else:
            # Slanted labels are parallel: neighbours are apart by the tick spacing times
            # sin(angle) across the text direction, which must exceed the text's height.
            _, height, _ = renderer.get_text_width_height_descent(
                "Ag", labels[0].get_fontproperties(), ismath=False
            )
            ticks = ax.transData.transform([(x, 0) for x in ax.get_xticks()])[:, 0]
            assert np.min(np.diff(ticks)) * np.sin(angle) > height
    settle = next(ax for ax in panels if ax.get_ylabel().startswith("settle_err_y"))
    runs = study.runs
    for i, c in enumerate(controller_names(), start=1):
        mine = runs[(runs["controller"] == c) & (runs["status"] == "ok")]
        never = int(np.isinf(mine["settle_err_y"]).sum())
        notes = [t.get_text() for t in settle.texts if t.get_position()[0] == i]
        assert notes == ([f"{never} never\nsettled"] if never else [])
