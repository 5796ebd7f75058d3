"""The ``[actuator]`` in every engine: the python-control diagram, the direct loop, the batch
engine, the step API and the MuJoCo loop agree, and ``kind = "none"`` changes nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import wmrctl
from wmrctl.analysis.montecarlo import sample_cases
from wmrctl.core.metrics import COLUMNS as METRIC_COLUMNS
from wmrctl.engines.batch import batch_keys, case_scenario, run_batch
from wmrctl.engines.direct import run_loop
from wmrctl.scenario import ScenarioError, scenario_to_toml, with_overrides
from wmrctl.systems.diagram import closed_loop

LAG = {
    "actuator.kind": "first_order",
    "actuator.time_constant": [0.05, 0.03],
    "actuator.rate_limit": [1.0, 6.0],
}

# Three runs that differ in the actuator (no lag on one channel, lag only, lag and limits),
# the plant's Δ and the initial pose.
CASES = {
    "actuator.time_constant": [[0.0, 0.02], [0.08, 0.04], [0.03, 0.0]],
    "actuator.rate_limit": [[1.5, 8.0], [0.6, 30.0], [2.0, 3.0]],
    "plant.uncertainty": [0.0, 0.1, -0.15],
    "simulation.initial_pose": [[0.0, 0.0, 0.0], [0.1, -0.1, 0.3], [-0.2, 0.1, -0.2]],
}


@pytest.fixture(scope="module")
def lagged():
    """The paper scenario, 3 s, with a first-order actuator with rate limits."""
    return with_overrides(wmrctl.load_scenario(), {"simulation.duration": 3.0, **LAG})


@pytest.mark.usefixtures("numpy_loop")
@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_no_lag_no_limit_is_kind_none_exactly(short, controller):
    """``first_order`` with tau = 0 on both channels and no rate limit gives the numbers of
    ``kind = "none"`` bit for bit on the direct and python-control engines (every shared
    signal, the metrics), and its applied command is the command sent."""
    passthrough = with_overrides(
        short, {"actuator.kind": "first_order", "actuator.time_constant": [0.0, 0.0]}
    )
    for engine in ("direct", "interconnect"):
        base = wmrctl.simulate(short, controller, engine=engine)
        run = wmrctl.simulate(passthrough, controller, engine=engine)
        assert run.status == base.status == "ok"
        for column in base.timeseries.columns:
            np.testing.assert_array_equal(run.timeseries[column], base.timeseries[column], column)
        np.testing.assert_array_equal(run.timeseries["v_applied"], base.timeseries["v"])
        np.testing.assert_array_equal(run.timeseries["w_applied"], base.timeseries["w"])
        for m in METRIC_COLUMNS:
            assert run.metrics[m] == base.metrics[m] or np.isnan(base.metrics[m]), m


def test_kind_none_has_no_block_no_signal_and_no_written_section(paper):
    """``kind = "none"`` (the default) is the loop without an actuator: no ``actuator`` block,
    the plant reads ``v, w``, no ``v_applied`` column and no ``actuator_*`` parameter, and a
    written scenario has no ``[actuator]`` section (so files written beside results keep their
    bytes: reports/scenario.toml is the built-in scenario as written)."""
    assert with_overrides(paper, {"actuator": {"kind": "none"}}) == paper
    loop = closed_loop(paper, "backstepping")
    assert "actuator" not in [s.name for s in loop.syslist]
    plant = next(s for s in loop.syslist if s.name == "plant")
    assert plant.input_labels == ["v", "w"]
    assert "v_applied" not in loop.output_labels
    assert not any(k.startswith("actuator_") for k in loop.params)
    text = scenario_to_toml(paper)
    assert "[actuator]" not in text and "actuator_" not in text
    committed = Path(__file__).parents[2] / "reports" / "scenario.toml"
    assert text == committed.read_text(encoding="utf-8")


@pytest.mark.slow  # a 60 s run of each controller
def test_kind_none_keeps_the_committed_paper_numbers(paper):
    """With the default ``[actuator]`` the paper scenario's metrics on the direct engine are
    reports/comparison.csv's to the 10 digits written there."""
    table = pd.read_csv(Path(__file__).parents[2] / "reports" / "comparison.csv")
    explicit = with_overrides(paper, {"actuator": {"kind": "none"}})
    for row in table.itertuples():
        metrics = wmrctl.simulate(explicit, row.controller, engine="direct", checks=False).metrics
        for column in table.columns[3:]:
            assert metrics[column] == pytest.approx(getattr(row, column), rel=1e-8, abs=1e-12)


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping", "lqr"])
def test_every_engine_agrees_with_the_actuator_on(lagged, controller):
    """With a lag and rate limits, each batch run equals ``control.input_output_response`` of
    the diagram with its ``actuator`` block for that run's scenario (different time constants,
    rate limits, Δ and initial pose): every signal (``v_applied, w_applied`` included) to 1e-9,
    the metrics to a relative 1e-9, the same status, an integration bound no smaller than the
    error simulate measures; and the direct loop of the base scenario equals the diagram."""
    batch = run_batch(lagged, controller, CASES, record="all")
    assert "v_applied" in batch.signals
    for i in range(3):
        ref = wmrctl.simulate(case_scenario(lagged, CASES, i), controller, engine="interconnect")
        assert ref.status == batch.status[i] == "ok"
        for name, values in batch.signals.items():
            np.testing.assert_allclose(
                values[:, i], ref.timeseries[name].to_numpy(), rtol=0, atol=1e-9, err_msg=name
            )
        for m in METRIC_COLUMNS:
            np.testing.assert_allclose(batch.metrics.loc[i, m], ref.metrics[m], rtol=1e-9)
        # The batch's integration check: a bound at least the measured error, or the measure.
        bound = batch.checks.loc[i, "integration_error"]
        assert bound >= ref.checks["integration_error"] * (1 - 1e-9)
    direct = run_loop(lagged, controller)
    ref = wmrctl.simulate(lagged, controller, engine="interconnect").timeseries
    for name, values in direct.signals.items():
        np.testing.assert_allclose(values, ref[name], rtol=0, atol=1e-9, err_msg=name)


def test_the_lag_changes_the_run_and_the_applied_command_obeys_the_limits(lagged):
    """The applied command lags the sent one (they differ), starts at the reference's
    v_r(0), w_r(0), and its change per sample never exceeds rate_limit · dt."""
    ts = wmrctl.simulate(lagged, "fuzzy", engine="direct").timeseries
    v, va, wa = ts["v"].to_numpy(), ts["v_applied"].to_numpy(), ts["w_applied"].to_numpy()
    assert np.max(np.abs(v - va)) > 0.1
    assert va[0] == ts["v_ref"].iloc[0] and wa[0] == ts["w_ref"].iloc[0]
    dt = lagged.simulation.dt
    assert np.max(np.abs(np.diff(va))) <= 1.0 * dt * (1 + 1e-9)
    assert np.max(np.abs(np.diff(wa))) <= 6.0 * dt * (1 + 1e-9)
    base = wmrctl.simulate(with_overrides(lagged, {"actuator": {"kind": "none"}}), "fuzzy")
    assert not np.allclose(ts["x"], base.timeseries["x"])


def test_the_integration_check_follows_the_applied_command(lagged):
    """The plant-integration check re-integrates eq. (1) with the applied command's course: a
    lagged run is accurate (~1e-12 per sample), not flagged for the lag it simulated."""
    run = wmrctl.simulate(lagged, "backstepping", engine="direct")
    assert run.status == "ok"
    assert run.checks["integration_error"] < 1e-8


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_the_step_api_follows_the_actuator_of_a_simulated_run(lagged, controller):
    """Fed the poses of a simulated run, the step object sends the same (v, w) and reports the
    same ``v_applied, w_applied`` as the diagram's actuator block, bit for bit."""
    ts = wmrctl.simulate(lagged, controller, engine="interconnect").timeseries
    ctrl = wmrctl.stepped_controller(lagged, controller)
    sent, applied = [], []
    for t, x, y, theta in ts[["time", "x", "y", "theta"]].itertuples(index=False):
        sent.append(ctrl.step(t, (x, y, theta)))
        applied.append((ctrl.signals["v_applied"], ctrl.signals["w_applied"]))
    np.testing.assert_array_equal(sent, ts[["v", "w"]].to_numpy())
    np.testing.assert_array_equal(applied, ts[["v_applied", "w_applied"]].to_numpy())


def test_the_mujoco_loop_and_diagram_agree_with_the_actuator_on(lagged):
    """On the MuJoCo plant the direct loop (the step API driving MuJoCo) equals the diagram
    with its actuator block bit for bit, and the lag changes the run."""
    pytest.importorskip("mujoco")
    sc = with_overrides(lagged, {"plant.model": "mujoco", "simulation.duration": 1.0})
    a = wmrctl.simulate(sc, "backstepping", engine="interconnect").timeseries
    b = wmrctl.simulate(sc, "backstepping", engine="direct").timeseries
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    none = with_overrides(sc, {"actuator": {"kind": "none"}})
    c = wmrctl.simulate(none, "backstepping", engine="direct").timeseries
    assert np.max(np.abs(a["x"] - c["x"])) > 1e-4


def test_batch_keys_and_monte_carlo_ranges(lagged):
    """``actuator.time_constant`` and ``actuator.rate_limit`` vary per run; the ``[montecarlo]``
    ranges draw them per case within their bounds, after every other draw (the other cases are
    those drawn without the ranges)."""
    assert {"actuator.time_constant", "actuator.rate_limit"} <= set(batch_keys())
    ranges = {
        "montecarlo.runs": 50,
        "montecarlo.actuator_time_constant_min": [0.01, 0.0],
        "montecarlo.actuator_time_constant_max": [0.1, 0.05],
        "montecarlo.actuator_rate_limit_min": [0.5, 2.0],
        "montecarlo.actuator_rate_limit_max": [2.0, 10.0],
    }
    drawn = sample_cases(with_overrides(lagged, ranges))
    tau, rate = drawn["actuator.time_constant"], drawn["actuator.rate_limit"]
    assert tau.shape == rate.shape == (50, 2)
    assert np.all((tau >= [0.01, 0.0]) & (tau <= [0.1, 0.05]))
    assert np.all((rate >= [0.5, 2.0]) & (rate <= [2.0, 10.0]))
    assert np.ptp(tau, axis=0).min() > 0.01
    plain = sample_cases(with_overrides(lagged, {"montecarlo.runs": 50}))
    assert "actuator.time_constant" not in plain
    for key, values in plain.items():
        np.testing.assert_array_equal(drawn[key], values)


@pytest.mark.parametrize(
    ("overrides", "says"),
    [
        ({"actuator.kind": "second_order"}, "[actuator] kind: unknown kind 'second_order'"),
        (
            {"actuator.kind": "first_order", "actuator.time_constant": [-0.1, 0.0]},
            "[actuator] time_constant: every element must be >= 0",
        ),
        (
            {"actuator.kind": "first_order", "actuator.time_constant": [0.1]},
            "[actuator] time_constant: expected an array of 2 numbers, got 1",
        ),
        (
            {"actuator.kind": "first_order", "actuator.rate_limit": [0.0, 1.0]},
            "[actuator] rate_limit: every element must be > 0",
        ),
        (
            {"actuator.kind": "first_order", "actuator.lag": 0.1},
            "[actuator] lag: not a key of kind 'first_order'",
        ),
        (
            {
                "montecarlo.actuator_time_constant_min": [0.0, 0.0],
                "montecarlo.actuator_time_constant_max": [0.1, 0.1],
            },
            "[montecarlo] actuator_time_constant_min: draws an actuator parameter: needs "
            '[actuator] kind = "first_order"',
        ),
        (
            {"actuator.kind": "first_order", "montecarlo.actuator_rate_limit_min": [1.0, 1.0]},
            "[montecarlo] actuator_rate_limit_max: is needed with actuator_rate_limit_min",
        ),
    ],
)
def test_bad_actuator_keys_are_one_line_errors(paper, overrides, says):
    """A bad [actuator] key or Monte Carlo range is refused in one line naming it."""
    with pytest.raises(ScenarioError) as err:
        with_overrides(paper, overrides)
    assert says in str(err.value)
    assert "\n" not in str(err.value)


def test_a_per_run_actuator_key_needs_a_first_order_actuator(short):
    """Varying the time constant per run of a scenario without an actuator is refused in one
    line naming the key and the run."""
    with pytest.raises(ScenarioError, match=r"run 0.*\[actuator\] time_constant"):
        run_batch(short, "backstepping", {"actuator.time_constant": [[0.1, 0.1]]})


def test_the_integration_bound_covers_the_samples_where_a_rate_limit_lets_go():
    """Where a rate limit lets go within a sample the applied command's slope jumps and RK4 is
    second order there: the batch's bound (:func:`integration_bound` with the actuator) is at
    least the error of such samples measured against solve_ivp, for steep limits, with and
    without a lag."""
    from scipy.integrate import solve_ivp

    from wmrctl.core.actuator import Actuator, actuated_step
    from wmrctl.core.plant import unicycle_rhs
    from wmrctl.engines.checks import integration_bound

    dt, substeps = 0.01, 4
    worst = 0.0
    for a_v, a_w, tau in [(1.0, 5.0, 0.0), (5.0, 40.0, 0.0), (2.0, 20.0, 0.01)]:
        act = Actuator(np.array([tau, tau]), np.array([a_v, a_w]))
        q = np.array([0.0, 0.0, 0.3])
        for frac in np.linspace(0.05, 0.95, 5):
            u0 = np.array([0.5, 1.0])
            sent = u0 + np.array([a_v, a_w]) * (frac * dt + tau)  # the knee at frac·dt
            sol = solve_ivp(
                lambda t, y, act=act, u0=u0, sent=sent: unicycle_rhs(y, act.at(u0, sent, t)),
                (0.0, dt), q, method="DOP853", rtol=1e-12, atol=1e-14, max_step=dt / 20,
            )  # fmt: skip
            q1, u1 = actuated_step(0.0, q, u0, sent, dt, act, 0.0, None, substeps)
            err = np.max(np.abs(q1 - sol.y[:, -1]))
            worst = max(worst, err)
            v, w = np.array([sent[0], sent[0]]), np.array([sent[1], sent[1]])
            applied = (np.array([u0[0], u1[0]]), np.array([u0[1], u1[1]]))
            bound = integration_bound(v, w, dt, substeps, 0.0, (0.0, 0.0, 0.0), act, applied)
            assert bound >= err
    assert worst > 1e-7  # kinks the bound must cover (RK4 is ~1e-13 on smooth samples)


def test_the_stability_check_linearises_the_loop_with_its_actuator(short):
    """The sampled-stability check linearises the loop with its actuator block about the
    applied command v_r, w_r: a pass-through actuator gives the verdict of the loop without
    one (its states add eigenvalues 0), and a lag moves the spectral radius."""
    from wmrctl.engines.checks import stability_verdict

    def rho(**actuator):
        sc = short if not actuator else with_overrides(short, {"actuator": actuator})
        return stability_verdict(sc, "backstepping").rho_max

    none = rho()
    assert rho(kind="first_order", time_constant=[0.0, 0.0]) == pytest.approx(none, abs=1e-9)
    assert abs(rho(kind="first_order", time_constant=[0.2, 0.2]) - none) > 1e-5
