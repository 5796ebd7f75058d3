"""Fair tuning (wmrctl.analysis.tuning, ``wmrctl tune``): improvement, reproducibility, budget,
limits, and any registered controller."""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from wmrctl.analysis.objective import Objective
from wmrctl.analysis.tuning import (
    evaluate_cases,
    parameter_cases,
    parameter_values,
    parameters,
    tune,
)
from wmrctl.cli.main import main
from wmrctl.controllers import Command, Controller, Presentation, Tunable
from wmrctl.controllers.scenarios import load_scenario, parse_scenario
from wmrctl.registry import default_controllers, register_controller, unregister_controller
from wmrctl.reporting.tuning import format_tuning
from wmrctl.scenario import with_overrides
from wmrctl.scenario.schema import Pair, Section, ge, key

PAIR = default_controllers()

V_MAX, W_MAX = 1.0, 4.0


@pytest.fixture(scope="module")
def training():
    """The paper scenario with the robot limits of analyses/tuning.toml, cut to 4 s."""
    return with_overrides(
        load_scenario(),
        {"simulation.duration": 4.0, "robot.v_max": V_MAX, "robot.w_max": W_MAX},
    )


@pytest.fixture(scope="module")
def tuned(training):
    """Both controllers tuned on the same tiny budget, training set and seed."""
    return {
        c: tune(training, c, budget=13, seed=3, population=5, training_runs=2, training_seed=7)
        for c in PAIR
    }


@pytest.mark.parametrize("controller", PAIR)
def test_tuning_improves_on_the_starting_gains(tuned, controller):
    """Even 13 candidates find gains with a lower training objective than the scenario's own."""
    result = tuned[controller]
    assert result.best_objective < result.start_objective
    # Candidate 0 is the start: exactly the scenario's gains.
    h = result.history
    start = h.loc[0, [p.name for p in parameters(controller)]].to_numpy(float)
    np.testing.assert_array_equal(start, parameter_values(result.base, controller))
    # The tuned scenario carries the best values and scores the best objective again.
    np.testing.assert_array_equal(parameter_values(result.scenario, controller), result.best)
    assert h["best_so_far"].is_monotonic_decreasing
    assert h["best_so_far"].iloc[-1] == result.best_objective


def test_budget_is_exact_and_equal_for_both(tuned):
    """Budget 13 at population 5: 5 initial + 5 + a partial generation of 3, for both."""
    for result in tuned.values():
        h = result.history
        assert len(h) == 13
        assert h["evaluation"].tolist() == list(range(13))
        assert h["generation"].tolist() == [0] * 5 + [1] * 5 + [2] * 3
        assert result.settings["population"] == 5
    assert len({len(r.history) for r in tuned.values()}) == 1


def test_objective_is_the_sum_of_its_parts(tuned):
    """Every history row: objective = itae + w_effort·effort + w_limit·excess + penalty."""
    w = Objective()
    for result in tuned.values():
        h = result.history
        total = h["itae"] + w.effort_weight * h["effort"] + w.limit_weight * h["excess"]
        np.testing.assert_allclose(h["objective"], total + h["penalty"], rtol=1e-12)
        assert np.isfinite(h["objective"]).all()


def test_parameters_stay_within_their_bounds(tuned):
    """Every evaluated candidate lies inside the documented bounds."""
    for controller, result in tuned.items():
        for p in parameters(controller):
            values = result.history[p.name]
            assert values.min() >= p.lower * (1 - 1e-12)
            assert values.max() <= p.upper * (1 + 1e-12)


@pytest.mark.parametrize("controller", PAIR)
def test_saturation_is_honoured_in_the_simulated_commands(training, controller):
    """High gains ask for more than the limits; the applied v, w stay within them, and on the
    nominal plant (Δ = 0, d = 0) the robot never covers more than v_max·dt per sample."""
    sc = with_overrides(training, {"plant.uncertainty": 0.0, "disturbance": {"kind": "none"}})
    # Every log-scale parameter at its upper search bound, the linear ones (e.g. the
    # feed-forward weights) at the scenario's: far more than the limits allow.
    params = parameters(controller)
    top = [
        p.upper if p.log else v
        for p, v in zip(params, parameter_values(sc, controller), strict=True)
    ]
    cases = parameter_cases(controller, [top], sc)
    batch, costs = evaluate_cases(sc, controller, cases)
    s = batch.signals
    assert np.nanmax(np.abs(s["v_cmd"])) > V_MAX and np.nanmax(np.abs(s["w_cmd"])) > W_MAX
    assert np.nanmax(np.abs(s["v"])) <= V_MAX and np.nanmax(np.abs(s["w"])) <= W_MAX
    step = np.hypot(np.diff(s["x"][:, 0]), np.diff(s["y"][:, 0]))
    assert step.max() <= V_MAX * sc.simulation.dt * (1 + 1e-9)
    assert costs.loc[0, "excess"] > 0 and costs.loc[0, "saturated"] > 0


def test_a_diverged_run_costs_a_large_finite_penalty():
    """A run that blows up (dt = 0.5 s with huge gains) is 'diverged' with a finite cost above
    the ITAE of a run sitting on the divergence bound for the whole run, never NaN."""
    sc = parse_scenario(
        "[simulation]\nduration = 20.0\ndt = 0.5\n"
        "[backstepping]\nkx = 30.0\nky = 400.0\nktheta = 60.0\n"
    )
    _, costs = evaluate_cases(sc, "backstepping", n_runs=1)
    row = costs.iloc[0]
    assert row["status"] == "diverged"
    assert math.isfinite(row["cost"]) and row["cost"] == row["penalty"]
    assert row["cost"] >= 10.0 * 20.0**2 / 2  # bound >= 10 m, T = 20 s
    assert row["itae"] == 0.0 and np.isnan(row["maxabs_pos"])


def _tune_cli(folder, seed, scenario_file):
    args = ["tune", str(scenario_file), "--controller", "backstepping", "--budget", "7"]
    args += ["--population", "5", "--training-runs", "2", "--seed", str(seed)]
    return main([*args, "--out", str(folder)])


@pytest.fixture(scope="module")
def scenario_file(tmp_path_factory, training):
    from wmrctl.scenario import scenario_to_toml

    path = tmp_path_factory.mktemp("tune") / "training.toml"
    path.write_text(scenario_to_toml(with_overrides(training, {"simulation.duration": 2.0})))
    return path


def test_same_seed_gives_the_same_files(tmp_path, scenario_file, capsys):
    """Two runs with one seed write byte-identical history.csv and tuned.toml; another seed
    explores other candidates."""
    outs = [tmp_path / "a", tmp_path / "b", tmp_path / "c"]
    for out, seed in zip(outs, (1, 1, 2), strict=True):
        assert _tune_cli(out, seed, scenario_file) == 0
    # The same code on the same inputs and seed: byte-identical by design.
    for name in ("history.csv", "tuned.toml"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes()
    assert (outs[0] / "history.csv").read_bytes() != (outs[2] / "history.csv").read_bytes()
    assert (outs[0] / "convergence.png").stat().st_size > 0
    history = pd.read_csv(outs[0] / "history.csv")
    assert len(history) == 7
    tuned = parse_scenario((outs[0] / "tuned.toml").read_text())
    best = history.loc[history["objective"].idxmin(), ["kx", "ky", "ktheta"]].to_numpy(float)
    np.testing.assert_allclose(parameter_values(tuned, "backstepping"), best, rtol=1e-11)
    assert "start" in capsys.readouterr().out


BAD_OPTIONS = [
    (["--controller", "pid"], "--controller"),
    ([], "--controller"),
    (["--controller", "fuzzy", "--budget", "10"], "--budget"),  # below the population of 20
    (["--controller", "fuzzy", "--budget", "4", "--population", "4"], "--population"),
    (["--controller", "fuzzy", "--budget", "many"], "--budget"),
    (["--controller", "fuzzy", "--effort-weight", "-1"], "--effort-weight"),
]


@pytest.mark.parametrize(("options", "needle"), BAD_OPTIONS, ids=[str(o) for o, _ in BAD_OPTIONS])
def test_bad_options_are_one_line_and_exit_2(tmp_path, capsys, options, needle):
    """A bad option is one stderr line naming it, exit code 2, and nothing written."""
    out = tmp_path / "o"
    assert main(["tune", *options, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err and "Traceback" not in err
    assert not out.exists()


def test_tune_refuses_bad_options_in_the_api(training):
    """The Python API refuses the same options with a ValueError naming them."""
    with pytest.raises(ValueError, match="budget"):
        tune(training, "fuzzy", budget=4, population=5)
    with pytest.raises(ValueError, match="controller"):
        tune(training, "pid", budget=10, population=5)


def test_a_one_candidate_generation_runs_its_own_gains(training):
    """A batch whose runs all share gains other than the scenario's (the last, partial
    generation of a budget may hold one candidate) simulates those gains, as simulate() does."""
    from wmrctl import simulate
    from wmrctl.engines.batch import run_batch

    sc = with_overrides(training, {"simulation.duration": 2.0})
    batch = run_batch(sc, "backstepping", {"backstepping.kx": [5.0, 5.0]})
    alone = simulate(with_overrides(sc, {"backstepping.kx": 5.0}), "backstepping", engine="direct")
    np.testing.assert_allclose(batch.metrics["iae_err_x"], alone.metrics["iae_err_x"], rtol=1e-9)


@dataclass(frozen=True)
class _LinearConfig(Section):
    """Test law: v = v_r cos e_th + k_x e_x, w = w_r + v_r (k_y e_y + k_th sin e_th)."""

    k: Pair = key((0.2, 1.0), "1/s, 1/m^2", "gains on e_x and e_y", ge(0), components=("x", "y"))
    ktheta: float = key(0.3, "1/m", "gain on sin e_theta, times v_r", ge(0))


def _linear_law(step):
    g, r = step.gains, step.reference
    v = r.v * np.cos(step.e_theta) + g["k_x"] * step.e_x
    w = r.w + r.v * (g["k_y"] * step.e_y + g["ktheta"] * np.sin(step.e_theta))
    return Command(v, w)


@pytest.fixture
def linear_law():
    """A controller defined here, registered through the public path: two tunables, one of them
    one element of an array key (k_y is left alone), deliberately weak default gains."""
    spec = register_controller(
        Controller(
            name="tunemc_linear",
            presentation=Presentation(label="linear test law"),
            config=_LinearConfig,
            law=_linear_law,
            tunables=(
                Tunable("kx", "k", 0.05, 20.0, True, "along-track gain", index=0),
                Tunable("ktheta", "ktheta", 0.05, 50.0, True, "heading gain"),
            ),
        )
    )
    yield spec
    unregister_controller(spec.name)


def test_tune_improves_the_objective_of_any_registered_controller(training, linear_law):
    """A controller unknown to the package when the scenario was made is tuned by the same
    procedure and budget as the paper's pair (13 candidates, 5 per generation, whatever its 2
    dimensions): the objective improves, the columns and units come from its own section
    (``1/s`` is the first element of the key's ``1/s, 1/m^2``), and the element it does not tune
    keeps the scenario's value in the tuned scenario."""
    r = tune(training, linear_law.name, budget=13, seed=3, population=5, training_runs=2,
             training_seed=7)  # fmt: skip
    assert r.best_objective < r.start_objective
    assert [(p.name, p.key, p.index, p.unit) for p in r.parameters] == [
        ("kx", "tunemc_linear.k", 0, "1/s"),
        ("ktheta", "tunemc_linear.ktheta", None, "1/m"),
    ]
    h = r.history
    assert len(h) == 13 and h["generation"].tolist() == [0] * 5 + [1] * 5 + [2] * 3
    assert list(h.columns[3:5]) == ["kx", "ktheta"]
    np.testing.assert_array_equal(h.loc[0, ["kx", "ktheta"]].to_numpy(float), [0.2, 0.3])
    tuned = r.scenario.controller_config(linear_law)
    assert tuned.k == (r.best[0], 1.0) and tuned.ktheta == r.best[1]
    np.testing.assert_array_equal(parameter_values(r.scenario, linear_law.name), r.best)
    summary = format_tuning(r)
    assert "kx" in summary and "1/s" in summary


def test_a_controller_without_tunables_is_a_clear_error(training):
    """Nothing to search is a one-line ValueError naming the controller, not a scipy error."""
    spec = register_controller(
        Controller(name="tunemc_fixed", config=_LinearConfig, law=_linear_law)
    )
    try:
        assert parameters(spec.name) == ()
        with pytest.raises(ValueError, match="'tunemc_fixed' declares no tunable") as err:
            tune(training, spec.name, budget=5, population=5)
        assert "\n" not in str(err.value)
    finally:
        unregister_controller(spec.name)


def test_convergence_figure_is_made_outside_pyplot_and_keeps_the_bests_in_view(tuned):
    """The convergence figure of several tunings is made without pyplot, its legend lies off
    the axes, the evaluation axis has whole-number ticks, and a wild candidate (J = 1e9) does
    not stretch the axis: every best-so-far and start value stays in view and the candidates
    above the axis are counted in the title."""
    import dataclasses

    from tests.figure_checks import legends_clear_of_data, made_outside_pyplot
    from wmrctl.reporting.tuning import convergence_figure

    results = list(tuned.values())
    wild = results[0].history.copy()
    wild.loc[wild.index[-1], "objective"] = 1e9
    results[0] = dataclasses.replace(results[0], history=wild)
    fig = made_outside_pyplot(lambda: convergence_figure(results))
    assert legends_clear_of_data(fig) == 1
    (ax,) = fig.axes
    low, high = ax.get_ylim()
    for r in results:
        values = [r.start_objective, *r.history["best_so_far"]]
        assert low <= min(values) and max(values) <= high
    objectives = np.concatenate([r.history["objective"].to_numpy(float) for r in results])
    above = int(np.sum(objectives > high))
    assert above >= 1 and f"{above} candidate{'s' if above > 1 else ''} above J" in ax.get_title()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks)
