"""Pose measurement noise (``[sensor] kind = "noise"``, wmrctl.core.sensor) on every engine.

The plant moves on its true pose; the controller reads q + n_k with n_k a function of
(seed, sample index, channel) only. The tests check the generator's statistics and its
independence of how it is asked, that every engine applies the same noise in the same place,
that ``kind = "none"`` changes nothing, and the physics: noise alone does not move the robot,
and the tracking error it causes grows in proportion to its RMS.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pandas as pd
import pytest

import wmrctl
from wmrctl.analysis.montecarlo import run_study, sample_cases
from wmrctl.cli.main import main
from wmrctl.controllers.scenarios import parse_scenario
from wmrctl.core.sensor import PoseNoise, make_sensor, standard_normal
from wmrctl.engines.batch import batch_keys, case_scenario, run_batch
from wmrctl.engines.execution import Execution
from wmrctl.scenario import (
    NoSensorConfig,
    PoseNoiseConfig,
    ScenarioError,
    scenario_to_toml,
    with_overrides,
)
from wmrctl.systems.diagram import closed_loop, initial_state
from wmrctl.systems.stability import sampled_stability

from ..conftest import nominal, on_reference

NOISE = {"kind": "noise", "position_rms": 0.02, "heading_rms": 0.03, "seed": 7}


def noisy(scenario, **keys):
    """``scenario`` with pose noise (the NOISE section, keys overridden)."""
    return with_overrides(scenario, {"sensor": {**NOISE, **keys}})


@pytest.fixture(scope="module")
def short_noisy(paper):
    """The paper scenario, 3 s, with 2 cm / 0.03 rad pose noise."""
    return noisy(with_overrides(paper, {"simulation.duration": 3.0}))


# --------------------------------------------------------------------------------------------------
# The generator


def test_noise_is_white_gaussian_with_the_configured_rms():
    """Over N = 200 000 samples each channel has zero mean, standard deviation = its RMS, the
    kurtosis of a Gaussian (3), and no correlation between channels, between consecutive
    samples or between two seeds at the same sample. Tolerances are 5 standard errors of each
    statistic for independent Gaussian samples: mean 5 σ/√N, σ 5 σ/√(2N), kurtosis 5 √(24/N),
    correlations 5/√N (a false alarm about once in 10⁶ per statistic)."""
    n = 200_000
    rms = np.array([0.01, 0.01, 0.02])
    k = np.arange(n)
    samples = PoseNoise(rms, 3, 0.01).at(k)
    assert samples.shape == (n, 3)
    for c in range(3):
        x = samples[:, c]
        assert abs(x.mean()) < 5 * rms[c] / math.sqrt(n)
        assert abs(x.std() / rms[c] - 1.0) < 5 / math.sqrt(2 * n)
        kurtosis = np.mean((x - x.mean()) ** 4) / x.var() ** 2
        assert abs(kurtosis - 3.0) < 5 * math.sqrt(24 / n)
        lag1 = np.corrcoef(x[:-1], x[1:])[0, 1]
        assert abs(lag1) < 5 / math.sqrt(n)
    corr = np.corrcoef(samples.T)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 5 / math.sqrt(n))
    other = PoseNoise(rms, 4, 0.01).at(k)
    assert abs(np.corrcoef(samples[:, 0], other[:, 0])[0, 1]) < 5 / math.sqrt(n)


def test_noise_at_a_sample_depends_only_on_seed_sample_and_channel():
    """Time-determinism: the noise at sample k is the same whether asked for alone, in any
    order, in chunks, by time t = k dt, or inside a batch of other seeds (run i of a batch of
    seeds equals that seed alone)."""
    dt = 0.01
    rms = np.array([0.01, 0.01, 0.05])
    ks = np.arange(500)
    whole = PoseNoise(rms, 11, dt).at(ks)
    one_by_one = np.array([PoseNoise(rms, 11, dt).at(k) for k in ks])
    np.testing.assert_array_equal(whole, one_by_one)
    order = np.random.default_rng(0).permutation(ks)
    np.testing.assert_array_equal(PoseNoise(rms, 11, dt).at(order), whole[order])
    chunks = np.concatenate([PoseNoise(rms, 11, dt).at(ks[i : i + 37]) for i in range(0, 500, 37)])
    np.testing.assert_array_equal(chunks, whole)
    np.testing.assert_array_equal(PoseNoise(rms, 11, dt)(ks * dt), whole)
    seeds = np.array([5, 11, 0, 2**53])
    batch = PoseNoise(rms, seeds, dt).at(ks)
    assert batch.shape == (500, 4, 3)
    for i, s in enumerate(seeds):
        np.testing.assert_array_equal(batch[:, i], PoseNoise(rms, s, dt).at(ks))
    # Per-run RMS scales the same unit noise.
    scaled = PoseNoise(rms * np.array([[1.0], [2.0]]), 11, dt).at(ks)
    np.testing.assert_array_equal(scaled[:, 1], 2.0 * scaled[:, 0])
    np.testing.assert_array_equal(scaled[:, 0], whole)


def test_standard_normal_refuses_negative_or_fractional_counters():
    """The counters are non-negative integers: anything else is a ValueError, not a wrap."""
    with pytest.raises(ValueError, match="seed"):
        standard_normal(-1, 0, 0)
    with pytest.raises(ValueError, match="whole numbers"):
        standard_normal(1.5, 0, 0)


# --------------------------------------------------------------------------------------------------
# The scenario section


def test_sensor_section_defaults_round_trip_and_template(paper, capsys):
    """No [sensor] means kind = "none"; a noise section survives the TOML round trip; the
    ``wmrctl scenario --sensor noise`` template is the noise kind at its defaults (1 cm,
    0.01 rad, seed 0) with units in the comments."""
    assert paper.sensor == NoSensorConfig()
    sc = noisy(paper)
    assert sc.sensor == PoseNoiseConfig(position_rms=0.02, heading_rms=0.03, seed=7)
    assert parse_scenario(scenario_to_toml(sc)) == sc
    assert main(["scenario", "--sensor", "noise"]) == 0
    text = capsys.readouterr().out
    assert parse_scenario(text).sensor == PoseNoiseConfig()
    body = text.split("\n[sensor]\n", 1)[1].split("\n[", 1)[0]
    assert "position_rms = 0.01  # m / " in body and "heading_rms = 0.01  # rad / " in body


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"kind": "noise", "position_rms": -0.01}, "[sensor] position_rms: must be >= 0"),
        ({"kind": "noise", "heading_rms": 4.0}, "[sensor] heading_rms: must be <= pi"),
        (
            {"kind": "noise", "position_rms": float("nan")},
            "[sensor] position_rms: must be a finite",
        ),
        ({"kind": "noise", "seed": -1}, "[sensor] seed: must be >= 0"),
        ({"kind": "noise", "seed": 1.5}, "[sensor] seed: expected an integer"),
        ({"kind": "noise", "seed": 2**53 + 1}, "[sensor] seed: must be <= 2**53"),
        ({"kind": "noise", "rms": 0.1}, "[sensor] rms: not a key of kind 'noise'"),
        ({"position_rms": 0.1}, "[sensor] position_rms: not a key of kind 'none'"),
        ({"kind": "gauss"}, "[sensor] kind: unknown kind 'gauss'"),
    ],
)
def test_bad_sensor_values_are_one_line_naming_the_key(paper, table, message):
    """Every bad [sensor] value is one ScenarioError line naming the section and key."""
    with pytest.raises(ScenarioError) as err:
        with_overrides(paper, {"sensor": table})
    assert message in str(err.value) and "\n" not in str(err.value)


def test_bad_per_run_seed_names_the_key_and_the_run(paper):
    """A fractional seed in a batch's cases is the scenario's error, naming key and run."""
    sc = noisy(with_overrides(paper, {"simulation.duration": 0.1}))
    with pytest.raises(ScenarioError, match=r"run 1: \[sensor\] seed: expected an integer"):
        run_batch(sc, "backstepping", {"sensor.seed": [1, 2.5]})


# --------------------------------------------------------------------------------------------------
# Engines


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping", "lqr"])
def test_engines_agree_with_noise_on(short_noisy, controller):
    """python-control's interconnection with the sensor block equals the direct loop (1e-9),
    and the noise changes the run (the controller did read the measured pose)."""
    a = wmrctl.simulate(short_noisy, controller, engine="interconnect", checks=False).timeseries
    b = wmrctl.simulate(short_noisy, controller, engine="direct", checks=False).timeseries
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=0, atol=1e-9)
    clean = with_overrides(short_noisy, {"sensor": {"kind": "none"}})
    c = wmrctl.simulate(clean, controller, engine="direct", checks=False).timeseries
    assert np.abs(b["v"] - c["v"]).max() > 1e-4


def test_logged_pose_and_error_are_the_true_ones(short_noisy):
    """With noise the logged x, y, theta is the plant's pose and e_x, e_y, e_theta the true
    posture error of eq. (4) (so err_x = x_ref - x and the metrics measure tracking, not the
    sensor); the commands are the law's response to the measured pose, reproduced by the step
    API fed with x + n_k."""
    from wmrctl.core.posture import posture_error

    ts = wmrctl.simulate(short_noisy, "fuzzy", engine="interconnect", checks=False).timeseries
    q = ts[["x", "y", "theta"]].to_numpy()
    e = posture_error(ts[["x_ref", "y_ref", "theta_ref"]].to_numpy(), q)
    np.testing.assert_allclose(ts[["e_x", "e_y", "e_theta"]].to_numpy(), e, atol=1e-12)
    noise = make_sensor(short_noisy.sensor, short_noisy.simulation.dt)
    ctrl = wmrctl.stepped_controller(short_noisy, "fuzzy")
    v = [ctrl.step(t, q[k] + noise.at(k))[0] for k, t in enumerate(ts["time"])]
    np.testing.assert_allclose(v, ts["v"], atol=1e-9)


def test_batch_of_sensor_seeds_equals_the_runs_one_by_one(short_noisy):
    """Run i of a batch over sensor.seed and sensor.position_rms is case_scenario(i) simulated
    on its own (1e-9), chunking changes nothing (1e-12), and different seeds give different
    runs."""
    cases = {"sensor.seed": [3, 4, 3], "sensor.position_rms": [0.01, 0.01, 0.03]}
    assert {"sensor.seed", "sensor.position_rms", "sensor.heading_rms"} <= set(batch_keys())
    res = run_batch(short_noisy, "backstepping", cases, record=["x", "y", "v"])
    chunked = run_batch(
        short_noisy, "backstepping", cases, record=["x"], execution=Execution(chunk_size=2)
    )
    # Chunks of other sizes take other SIMD paths through NumPy (ulps, as without a sensor);
    # the noise itself is bit-identical (test_noise_at_a_sample_depends_only_on_...).
    np.testing.assert_allclose(res.signals["x"], chunked.signals["x"], rtol=0, atol=1e-12)
    for i in range(3):
        sc = case_scenario(short_noisy, cases, i)
        assert sc.sensor.seed == cases["sensor.seed"][i]
        one = wmrctl.simulate(sc, "backstepping", engine="interconnect", checks=False)
        for name in ("x", "y", "v"):
            np.testing.assert_allclose(res.signals[name][:, i], one.timeseries[name], atol=1e-9)
    assert np.abs(res.signals["v"][:, 0] - res.signals["v"][:, 1]).max() > 1e-4


@pytest.mark.usefixtures("numpy_loop")
def test_zero_rms_is_no_sensor_bit_for_bit(short_noisy):
    """A noise of zero RMS gives exactly the run without a sensor, on both engines."""
    zero = noisy(short_noisy, position_rms=0.0, heading_rms=0.0)
    clean = with_overrides(short_noisy, {"sensor": {"kind": "none"}})
    for engine in ("direct", "interconnect"):
        a = wmrctl.simulate(zero, "fuzzy", engine=engine, checks=False).timeseries
        b = wmrctl.simulate(clean, "fuzzy", engine=engine, checks=False).timeseries
        pd.testing.assert_frame_equal(a, b, check_exact=True)


@pytest.mark.slow  # the quick suite's heaviest (issue 22: README command <= 5 min); CI runs -m slow
def test_kind_none_keeps_the_built_in_numbers(paper):
    """``[sensor] kind = "none"`` written out is the built-in scenario, and its metrics on the
    direct engine are reports/comparison.csv's to the 10 digits written there (the loop
    without a sensor is unchanged: no block, no extra arithmetic)."""
    from pathlib import Path

    explicit = with_overrides(paper, {"sensor": {"kind": "none"}})
    assert explicit == paper
    names = [s.name for s in closed_loop(paper, "backstepping").syslist]
    assert "sensor" not in names and "tracking_error" not in names
    table = pd.read_csv(Path(__file__).parents[2] / "reports" / "comparison.csv")
    for row in table.itertuples():
        metrics = wmrctl.simulate(explicit, row.controller, engine="direct", checks=False).metrics
        for column in table.columns[3:]:
            assert metrics[column] == pytest.approx(getattr(row, column), rel=1e-8, abs=1e-12)


@pytest.mark.parametrize("controller", ["backstepping", "fuzzy"])
def test_noise_does_not_move_the_robot_and_its_error_grows_with_its_rms(paper, controller):
    """On a circle, nominal plant, robot starting on the reference: with zero noise the error
    stays zero (< 1e-12 m); with noise the steady-state RMS position error is not zero and
    grows in proportion to the noise RMS (the loop is linear about perfect tracking: doubling
    the RMS doubles it within 20 %)."""
    sc = nominal(with_overrides(paper, {"simulation.duration": 20.0}), reference={"kind": "circle"})
    sc = on_reference(sc)

    def steady(rms):
        run = noisy(sc, position_rms=rms, heading_rms=rms)
        m = wmrctl.simulate(run, controller, engine="direct", checks=False).metrics
        return math.hypot(m["rmse_ss_err_x"], m["rmse_ss_err_y"])

    e0, e1, e2 = steady(0.0), steady(0.01), steady(0.02)
    assert e0 < 1e-12
    assert e1 > 1e-4
    assert 1.6 < e2 / e1 < 2.4


def test_linearisation_ignores_the_sensor_and_the_sensor_loop_still_linearises(short_noisy):
    """The stability check linearises the nominal loop, without the sensor (the noise is an
    input, like d(t)), so its verdict is the one without noise; control.linearize of the loop
    with the sensor block works too (the noise is a function of time only) and, at zero RMS,
    gives the Jacobian of the loop without it."""
    clean = with_overrides(short_noisy, {"sensor": {"kind": "none"}})
    a, b = sampled_stability(short_noisy, "fuzzy"), sampled_stability(clean, "fuzzy")
    np.testing.assert_array_equal(a.rho, b.rho)
    zero = noisy(clean, position_rms=0.0, heading_rms=0.0)
    loops = [closed_loop(s, "backstepping") for s in (zero, clean)]
    x0s = [
        initial_state(s, "backstepping", loop) for s, loop in zip((zero, clean), loops, strict=True)
    ]
    A = [ct.linearize(loop, x0, [], t=0.5).A for loop, x0 in zip(loops, x0s, strict=True)]
    np.testing.assert_allclose(A[0], A[1], atol=1e-9)
    noisy_loop = closed_loop(short_noisy, "backstepping")
    x0 = initial_state(short_noisy, "backstepping", noisy_loop)
    assert np.isfinite(ct.linearize(noisy_loop, x0, [], t=0.5).A).all()


# --------------------------------------------------------------------------------------------------
# Monte Carlo


def test_monte_carlo_gives_every_case_its_own_sensor_seed(paper):
    """With a sensor, case i has sensor seed ``[sensor] seed + i`` and everything else is what
    sample_cases draws without one (the noise takes nothing from the sampling's generator);
    without a sensor the cases have no sensor key. Cases with different seeds differ."""
    base = with_overrides(paper, {"simulation.duration": 2.0})
    clean = sample_cases(base, 6, 1)
    cases = sample_cases(noisy(base), 6, 1)
    assert "sensor.seed" not in clean
    np.testing.assert_array_equal(cases.pop("sensor.seed"), 7 + np.arange(6))
    assert cases.keys() == clean.keys()
    for key in clean:
        np.testing.assert_array_equal(cases[key], clean[key])
    study = run_study(noisy(base, seed=100), runs=3, seed=1, controllers=["backstepping"])
    metric = study.runs["rmse_e_y"].to_numpy()
    assert len(set(metric)) == 3


# --------------------------------------------------------------------------------------------------
# MuJoCo


def test_mujoco_loop_with_noise_equals_its_interconnection(paper):
    """On the MuJoCo plant the noise goes on MuJoCo's pose before the step API: the direct
    MuJoCo loop and the python-control loop with the sensor block give the same time series,
    whose logged pose is MuJoCo's (the true one)."""
    pytest.importorskip("mujoco")
    sc = noisy(with_overrides(paper, {"simulation.duration": 1.0, "plant.model": "mujoco"}))
    a = wmrctl.simulate(sc, "backstepping", engine="direct", checks=False).timeseries
    b = wmrctl.simulate(sc, "backstepping", engine="interconnect", checks=False).timeseries
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=0, atol=1e-9)
    clean = with_overrides(sc, {"sensor": {"kind": "none"}})
    c = wmrctl.simulate(clean, "backstepping", engine="direct", checks=False).timeseries
    assert np.abs(a["v"] - c["v"]).max() > 1e-4
