"""Hard trajectories: many laps, a reference that stops, sharp corners, a cusp, very long runs.

The closed-loop runs use the direct engine (the same block functions as the python-control loop;
``tests/systems/test_diagram.py`` checks both agree) and short grids, so the module stays fast. The
1-hour run is marked ``slow``: ``pytest -m slow`` runs it (see ``tests/README.md``).
"""

import os
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pandas as pd
import pytest

import wmrctl
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.core.trajectory import make_reference
from wmrctl.engines.checks import INTEGRATION_TOLERANCE
from wmrctl.scenario import with_overrides

NOMINAL = {"plant.uncertainty": 0.0, "disturbance": {"kind": "none"}}


def _scenario(**overrides):
    return with_overrides(load_scenario(), overrides)


def _run(scenario, controller):
    result = wmrctl.simulate(scenario, controller, engine="direct")
    assert not result.timeseries.drop(columns=["time"]).isna().any().any(), result.message
    return result


# --------------------------------------------------------------------------------------------------
# Many laps: θ crosses ±π again and again


@pytest.mark.parametrize("clockwise", [False, True])
def test_circle_heading_is_continuous_over_a_thousand_laps(clockwise):
    """θ_ref of a circle is the unwrapped polar angle ± π/2: over 1000 laps it advances by
    exactly ω·dt per sample, never by a 2π jump."""
    period, laps, dt = 2.0, 1000, 0.01
    ref = make_reference(
        _scenario(reference={"kind": "circle", "period": period, "clockwise": clockwise}).reference,
        period * laps,
    )
    t = np.arange(round(period * laps / dt) + 1) * dt
    theta = ref(t).theta
    omega = (-1 if clockwise else 1) * 2 * np.pi / period
    assert np.abs(np.diff(theta) - omega * dt).max() < 1e-9
    assert theta[-1] - theta[0] == pytest.approx(omega * period * laps, rel=1e-12)


def test_lemniscate_heading_is_continuous_over_many_laps():
    """The lemniscate's θ_ref (unwrapped through the heading table) changes per sample by no more
    than |w_ref|·dt allows, over 200 laps: no 2π jump anywhere."""
    period, laps, dt = 10.0, 200, 0.01
    ref = make_reference(_scenario(reference={"period": period}).reference, period * laps)
    sample = ref(np.arange(round(period * laps / dt) + 1) * dt)
    step = np.abs(np.diff(sample.theta))
    assert step.max() <= 1.01 * np.abs(sample.w).max() * dt + 1e-9
    # The figure-eight turns one way, then the other: the heading comes back every lap.
    assert abs(sample.theta[-1] - sample.theta[0]) < 2 * np.pi


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_closed_loop_over_thirty_circle_laps_has_no_heading_jumps(controller):
    """Tracking a circle for 30 laps (with the paper's disturbance and Δ): the robot's unwrapped
    heading follows the reference's through ~30·2π without jumps, e_θ stays in (−π, π] and changes
    per sample by far less than π (no wrap-around jump), and tracking stays good to the end."""
    scenario = _scenario(
        **{"simulation.duration": 60.0, "simulation.dt": 0.02},
        reference={"kind": "circle", "radius": 1.0, "period": 2.0},
    )
    result = _run(scenario, controller)
    assert result.status == "ok", result.message
    ts = result.timeseries
    assert ts["theta_ref"].iloc[-1] - ts["theta_ref"].iloc[0] == pytest.approx(60 * np.pi)
    assert abs(ts["theta"].iloc[-1] - ts["theta_ref"].iloc[-1]) < 0.3
    e_theta = ts["e_theta"].to_numpy()
    assert np.all((e_theta > -np.pi) & (e_theta <= np.pi))
    assert np.abs(np.diff(e_theta)).max() < 0.5
    assert np.abs(np.diff(ts["theta_ref"])).max() <= np.pi * 0.02 + 1e-9
    late = ts["time"] > 30
    assert np.abs(e_theta[late]).max() < 0.3
    # v_r = π m/s with Δ = 0.1: backstepping (no integral action) lags by ~0.17 m, steadily.
    assert np.hypot(ts["err_x"], ts["err_y"])[late].max() < 0.25


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_a_full_turn_of_the_initial_heading_changes_nothing(controller):
    """Starting at θ0 + 2π (or θ0 − 4π) is the same physical pose: every error and command of
    the run is the same to rounding, and θ differs by the full turns only."""
    base = _scenario(**{"simulation.duration": 4.0, "simulation.initial_pose": [0.1, -0.2, 0.3]})
    runs = [
        _run(with_overrides(base, {"simulation.initial_pose": [0.1, -0.2, 0.3 + turn]}), controller)
        for turn in (0.0, 2 * np.pi, -4 * np.pi)
    ]
    cols = ["e_x", "e_y", "e_theta", "v", "w", "x", "y"]
    for other, turn in zip(runs[1:], (2 * np.pi, -4 * np.pi), strict=True):
        a, b = runs[0].timeseries, other.timeseries
        assert np.abs(a[cols].to_numpy() - b[cols].to_numpy()).max() < 1e-9
        assert np.abs(b["theta"] - a["theta"] - turn).max() < 1e-9


# --------------------------------------------------------------------------------------------------
# A reference that stops (v_r = 0: eq. (7) is 0/0)

SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


def test_waypoint_reference_stops_with_defined_velocities():
    """Before it starts and after its last point the waypoint reference stands still: v_r = 0,
    w_r = 0 exactly (eq. 7 defined as 0 where it is 0/0), the position holds the end points and
    θ_ref holds the heading it started and arrived with; nothing is NaN."""
    ref = make_reference(_scenario(reference={"kind": "waypoints", "points": SQUARE}).reference, 30)
    t = np.linspace(-5.0, 30.0, 3501)
    s = ref(t)
    assert np.all(np.isfinite(s.stacked()))
    still = (t < 0.0) | (t > ref.end_time)
    assert np.all(s.v[still] == 0.0) and np.all(s.w[still] == 0.0)
    ends = np.isclose(t, 0.0) | np.isclose(t, ref.end_time)  # clamped spline: at rest there
    assert np.abs(s.v[ends]).max() < 1e-9 and np.all(np.isfinite(s.w[ends]))
    after = t > ref.end_time
    assert np.allclose(s.x[after], 0.0) and np.allclose(s.y[after], 1.0)
    assert np.ptp(s.theta[after]) == 0.0
    moving = (t > 0.05) & (t < ref.end_time - 0.05)
    assert s.theta[after][0] == pytest.approx(s.theta[moving][-1], abs=0.05)
    assert np.ptp(s.theta[t < 0]) == 0.0
    assert s.theta[0] == pytest.approx(s.theta[moving][0], abs=0.05)


def _stop_run(controller, **overrides):
    scenario = _scenario(
        **{"simulation.duration": 25.0, **overrides},
        reference={"kind": "waypoints", "points": SQUARE, "speed": 0.3},
    )
    result = _run(scenario, controller)
    end = make_reference(scenario.reference, 25.0).end_time
    return result, result.timeseries, result.timeseries["time"] > end


def test_backstepping_stops_steering_when_the_reference_stops():
    """Documented behaviour: with v_r = w_r = 0 the backstepping law is v = k_x e_x, w = 0; it
    stops steering, so a lateral or heading error is no longer corrected. Nominal plant: it still
    comes to rest on the last point (it arrives with a small error)."""
    result, ts, after = _stop_run("backstepping", **NOMINAL)
    assert result.status == "ok"
    assert np.all(ts["w"][after] == 0.0)
    np.testing.assert_allclose(ts["v"][after], 1.0 * ts["e_x"][after], atol=1e-12)
    assert abs(ts["v"].iloc[-1]) < 1e-6
    assert np.hypot(ts["err_x"], ts["err_y"]).iloc[-1] < 0.01


def test_backstepping_heading_drifts_under_disturbance_at_a_stopped_reference():
    """With the paper's disturbance the stopped backstepping robot's heading is pushed by d_θ
    and nothing turns it back (w = 0): θ keeps changing after the stop."""
    _, ts, after = _stop_run("backstepping")
    assert np.all(ts["w"][after] == 0.0)
    assert np.ptp(ts["theta"][after]) > 0.01


def test_fuzzy_keeps_regulating_at_a_stopped_reference():
    """Documented behaviour: the fuzzy feedback still acts on e_y, e_θ (FLC 2) and e_x, ∫e_x
    (FLC 1) at v_r = 0. Nominal plant: it comes to rest (|v|, |w| < 1e-6) within 1 cm of the last
    point; under the paper's disturbance it keeps steering against d(t) and holds the position
    within 10 cm, where the backstepping robot is left to drift in heading."""
    result, ts, after = _stop_run("fuzzy", **NOMINAL)
    assert result.status == "ok"
    assert abs(ts["v"].iloc[-1]) < 1e-6 and abs(ts["w"].iloc[-1]) < 1e-6
    assert np.hypot(ts["err_x"], ts["err_y"]).iloc[-1] < 0.01
    _, ts, after = _stop_run("fuzzy")
    assert np.abs(ts["w"][after]).max() > 1e-3
    assert np.hypot(ts["err_x"], ts["err_y"])[after].max() < 0.1


# --------------------------------------------------------------------------------------------------
# Sharp corners and a cusp


@pytest.mark.parametrize(
    ("points", "w_ref_min"),
    [([[0, 0], [1, 0], [1, 1]], 1.0), ([[0, 0], [1, 0], [0, 0.1]], 10.0)],
    ids=["right-angle", "hairpin"],
)
@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_sharp_corner_is_tracked_with_finite_signals(points, w_ref_min, controller):
    """A right-angle corner and a hairpin: the spline turns fast there (|w_r| >= 1 and >= 10
    rad/s), θ_ref stays continuous (each step within |w_r|·dt), every signal is finite, the run
    is ok (stable, and the RK4 step still within tolerance at |w| ~ 24 rad/s), and the robot
    stays within 7 cm of the reference."""
    scenario = _scenario(
        **{"simulation.duration": 12.0}, **NOMINAL,
        reference={"kind": "waypoints", "points": points, "speed": 0.3},
    )  # fmt: skip
    result = _run(scenario, controller)
    ts = result.timeseries
    assert result.status == "ok", result.message
    assert np.abs(ts["w_ref"]).max() >= w_ref_min
    assert np.abs(np.diff(ts["theta_ref"])).max() <= 1.01 * np.abs(ts["w_ref"]).max() * 0.01
    assert result.checks["integration_error"] < INTEGRATION_TOLERANCE
    assert np.hypot(ts["err_x"], ts["err_y"]).max() < 0.07


def test_a_reversing_path_has_a_cusp_that_each_controller_meets_its_own_way():
    """Waypoints that go out and back ([0,0] → [1,0] → [0,0]) make the spline stop and reverse:
    there v_r → 0 and θ_ref jumps by π (a cusp; the reference has no heading there). Nothing is
    NaN and both runs are ok. Documented behaviour: backstepping sees e_θ = π, where sin e_θ = 0,
    so it never turns and drives the return leg backwards (v < 0) with e_θ = π; the fuzzy
    controller turns round on the spot and then tracks forwards."""
    scenario = _scenario(
        **{"simulation.duration": 12.0}, **NOMINAL,
        reference={"kind": "waypoints", "points": [[0, 0], [1, 0], [0, 0]], "speed": 0.3},
    )  # fmt: skip
    bs = _run(scenario, "backstepping").timeseries
    jump = np.abs(np.diff(bs["theta_ref"]))
    assert jump.max() == pytest.approx(np.pi, abs=1e-6)
    k = int(np.argmax(jump))
    ret = (bs.index > k + 50) & (bs["time"] < 6.0)
    assert np.all(np.abs(bs["e_theta"][ret]) > np.pi - 1e-6)
    assert np.all(bs["v"][ret] < 0) and np.abs(bs["w"][ret]).max() < 1e-12
    fz = _run(scenario, "fuzzy").timeseries
    assert np.abs(fz["w"]).max() > 1.0
    assert np.abs(fz["e_theta"][fz["time"] > 8.0]).max() < 0.5


# --------------------------------------------------------------------------------------------------
# Very long runs: bounded memory


def _peak_bytes(scenario, controller, engine):
    tracemalloc.start()
    try:
        result = wmrctl.simulate(scenario, controller, engine=engine)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.ok
    return peak


@pytest.mark.parametrize("engine", ["direct", "interconnect"])
def test_memory_grows_linearly_with_the_run_length(engine):
    """Peak memory (tracemalloc) of a run is the time series plus a constant: four times the
    samples cost at most ~4.5 times the memory, and each sample at most 3 kB (~1.6 kB measured:
    the logged columns and their transient copies). Nothing else is kept per sample, so the
    memory of a run of any length is bounded by a few times its time series' size."""
    base = _scenario(**{"simulation.dt": 0.2})
    short = _peak_bytes(with_overrides(base, {"simulation.duration": 60.0}), "backstepping", engine)
    long = _peak_bytes(with_overrides(base, {"simulation.duration": 240.0}), "backstepping", engine)
    per_sample = (long - short) / (1200 - 300)
    assert per_sample < 3072, per_sample
    assert long < 4.5 * short


def test_path_figure_of_a_one_hour_run_has_short_direction_arrows():
    """The path figure's direction arrows span a small part of the path however long the run:
    on a 1-hour lemniscate (360 001 samples, 120 laps) each arrow is shorter than 5 % of the
    figure's extent (a fixed share of the samples drew chords across the figure)."""
    import matplotlib.pyplot as plt

    from wmrctl.engines.simulate import SimulationResult
    from wmrctl.reporting import plots

    scenario = _scenario(**{"simulation.duration": 3600.0})
    ref = make_reference(scenario.reference, 3600.0)(scenario.times)
    ts = pd.DataFrame({"time": scenario.times, "x_ref": ref.x, "y_ref": ref.y})
    ts["x"], ts["y"] = ref.x + 0.01, ref.y - 0.01
    fig = plots.path_figure([SimulationResult(scenario, "fuzzy", ts)])
    extent = np.hypot(np.ptp(ref.x), np.ptp(ref.y))
    arrows = [a for a in fig.axes[0].texts if getattr(a, "arrow_patch", None) is not None]
    assert len(arrows) >= 6
    for a in arrows:
        assert np.hypot(*(np.subtract(a.xy, a.xyann))) < 0.05 * extent
    plt.close(fig)


@pytest.mark.slow
def test_one_hour_run_at_dt_001_finishes_in_bounded_memory(tmp_path):
    """1 hour of simulated time at dt = 0.01 s (360 000 samples) through the command line
    (``--engine direct``): exit 0, a complete time series of 360 001 rows, peak resident memory
    of the process below 1 GiB (it holds ~60 MB of time series)."""
    path = tmp_path / "hour.toml"
    path.write_text("[simulation]\nduration = 3600.0\ndt = 0.01\n")
    out = tmp_path / "out"
    t0 = time.perf_counter()
    with open(tmp_path / "stderr.txt", "wb") as stderr:
        proc = subprocess.Popen(
            [sys.executable, "-m", "wmrctl", "simulate", str(path), "--controller",
             "backstepping", "--engine", "direct", "--out", str(out)],
            stdout=subprocess.DEVNULL, stderr=stderr,
        )  # fmt: skip
        # wait4 gives this child's own resource usage (its peak resident set size).
        _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, (tmp_path / "stderr.txt").read_text()
    peak_mib = usage.ru_maxrss / 1024  # Linux: kB
    ts = pd.read_csv(out / "timeseries.csv", usecols=["time", "x"])
    assert len(ts) == 360_001 and ts["time"].iloc[-1] == pytest.approx(3600.0)
    assert np.isfinite(ts["x"]).all()
    assert peak_mib < 1024, peak_mib
    print(f"1-hour run: {elapsed:.0f} s wall, peak RSS {peak_mib:.0f} MiB")
