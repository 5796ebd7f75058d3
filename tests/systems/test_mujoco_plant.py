"""The MuJoCo plant in the loop of Fig. 3 (``[plant] model = "mujoco"``, wmrctl.mujoco_plant).

Every test but the one that simulates a missing ``mujoco`` package needs the optional extra and
is skipped without it (the ``mujoco`` fixture). Runs use the direct engine where the property
does not depend on the engine; one test checks that both engines give the same time series.
"""

from __future__ import annotations

import ast
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import wmrctl
from wmrctl.analysis import physics_report
from wmrctl.cli.main import main
from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.core.disturbance import make_disturbance
from wmrctl.engines import mujoco as mujoco_engine
from wmrctl.registry import get_controller, register_controller, unregister_controller
from wmrctl.reporting import physics
from wmrctl.scenario import ScenarioError, StepConfig, with_overrides
from wmrctl.scenario.schema import Section, ge, key
from wmrctl.systems import mujoco_plant
from wmrctl.systems.diagram import closed_loop, initial_state

from ..conftest import nominal, on_reference


@pytest.fixture
def mujoco():
    """Skip the test when the optional ``mujoco`` package is not installed."""
    return pytest.importorskip("mujoco")


def on_mujoco(scenario, **overrides):
    """``scenario`` on the MuJoCo plant, with ``[mujoco]`` keys overridden."""
    return with_overrides(
        scenario, {"plant.model": "mujoco", **{f"mujoco.{k}": v for k, v in overrides.items()}}
    )


def position_error_rms(metrics):
    return math.hypot(metrics["rmse_err_x"], metrics["rmse_err_y"])


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_stiff_grippy_robot_follows_the_kinematic_plant_over_one_lap(mujoco, paper, controller):
    """Stiff servos, high friction, the lemniscate's gentle accelerations: unicycle kinematics.

    Physics: wheels whose speed servos follow within ~3 ms (servo gain 1 N·m·s/rad, torque
    limit 2 N·m) on a floor of friction 1.5 roll without slipping at the lemniscate's lateral
    accelerations (< 0.02 g), which is what eq. (1) assumes. Closed loop, one lap (30 s), no
    Δ and no disturbance, starting at rest on the reference: the distance between the MuJoCo
    robot and the kinematic one is measured at most 0.016 m (fuzzy) / 0.018 m (backstepping),
    all of it in the start from rest (the reference already moves at 0.52 m/s, the robot must
    accelerate); after the first 2 s it stays below 0.0026 m / 0.0028 m. Asserted at 0.025 m
    and 0.005 m. Heading: measured within 0.0032 / 0.0041 rad, asserted 0.02 rad.
    """
    lap = on_reference(nominal(with_overrides(paper, {"simulation.duration": 30.0})))
    stiff = on_mujoco(lap, servo_gain=1.0, torque_limit=2.0, floor_friction=1.5)
    kin = wmrctl.simulate(lap, controller, engine="direct").timeseries
    phys = wmrctl.simulate(stiff, controller, engine="direct").timeseries
    gap = np.hypot(kin["x"] - phys["x"], kin["y"] - phys["y"]).to_numpy()
    assert gap.max() < 0.025
    assert gap[kin["time"] >= 2.0].max() < 0.005
    # Heading too (continuous on both plants): within 0.02 rad over the lap.
    assert np.abs(kin["theta"] - phys["theta"]).max() < 0.02


def test_slip_on_a_slippery_floor_shows_in_the_metrics(mujoco, paper):
    """On a floor of friction 0.05 the robot skids in the start-up turn; metrics show it.

    Physics: catching the reference from the origin both controllers command turns with a
    centripetal acceleration v·w of the order of 1 m/s², far above what friction 0.05 can give
    (0.05 g ≈ 0.49 m/s²), so the robot slides sideways. Paper scenario, 10 s: position-error RMS
    measured 0.19 m on friction 1 vs 1.89 m (fuzzy) and 0.63 m (backstepping) on friction 0.05;
    sideways speed RMS (the slip measure of wmrctl.physics_report) 0.001 m/s vs 0.61 / 0.38 m/s.
    """
    short = with_overrides(paper, {"simulation.duration": 10.0})
    table = {}
    for friction in (1.0, 0.05):
        sc = on_mujoco(short, floor_friction=friction)
        results = [wmrctl.simulate(sc, c, engine="direct") for c in ("fuzzy", "backstepping")]
        table[friction] = physics_report.comparison_table(results).set_index("controller")
        for r in results:
            table[friction].loc[r.controller, "position_rms"] = position_error_rms(r.metrics)
    grip, slip = table[1.0], table[0.05]
    assert (grip["status"] == "ok").all() and (slip["status"] == "ok").all()
    assert (slip["position_rms"] > 2.0 * grip["position_rms"]).all()
    assert (grip["lateral_speed_rms"] < 0.005).all()
    assert (slip["lateral_speed_rms"] > 50.0 * grip["lateral_speed_rms"]).all()


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_same_seed_and_scenario_give_the_same_time_series(mujoco, paper, controller):
    """A run is a pure function of the scenario: bit-identical replays, on either engine.

    The plant's python-control state is MuJoCo's full physics state (plus the heading's turn
    count) and the robot rebuilds its MjData from it at every step, so nothing else carries
    over between steps or runs. Seeded noise disturbance, 2 s: two runs, and the interconnected
    python-control loop vs the direct loop, give equal DataFrames; another seed does not.
    """
    sc = on_mujoco(
        with_overrides(paper, {"simulation.duration": 2.0, "disturbance": {"kind": "noise"}}),
    )
    sc = with_overrides(sc, {"disturbance.seed": 3, "disturbance.amplitude": [0.2, 0.2, 0.5]})
    first = wmrctl.simulate(sc, controller, engine="direct").timeseries
    again = wmrctl.simulate(sc, controller, engine="direct").timeseries
    python_control = wmrctl.simulate(sc, controller, engine="interconnect").timeseries
    # Bit-exact by design: both engines call the same update functions, and python-control's
    # interconnection only routes signals (0/1 connection matrices: exact for finite values).
    pd.testing.assert_frame_equal(first, again, check_exact=True)
    pd.testing.assert_frame_equal(first, python_control, check_exact=True)
    other = with_overrides(sc, {"disturbance.seed": 4})
    assert not first.equals(wmrctl.simulate(other, controller, engine="direct").timeseries)


def test_block_state_is_the_mujoco_physics_state(mujoco, paper):
    """closed_loop wires the MuJoCo block: its state is MuJoCo's 17 numbers plus the turns.

    At the initial pose the robot rests on the floor (MujocoRobot.initial_state) and the block
    reports that pose; one sample of the block's update is exactly one MujocoRobot.step with
    the held command (no disturbance here: the block adds its force).
    """
    sc = on_mujoco(nominal(paper))
    loop = closed_loop(sc, "backstepping")
    plant = next(s for s in loop.syslist if s.name == "plant")
    assert plant.nstates == 18 and plant.state_labels == list(mujoco_plant.STATES)
    assert plant.input_labels == ["v", "w"] and plant.output_labels == ["x", "y", "theta"]
    x0 = initial_state(sc, "backstepping", loop)
    offset = sum(s.nstates for s in loop.syslist[: loop.syslist.index(plant)])
    robot = mujoco_plant.MujocoPlant(sc).robot
    pose = sc.simulation.initial_pose
    np.testing.assert_array_equal(x0[offset : offset + 17], robot.initial_state(pose))
    assert x0[offset + 17] == 0.0
    params = {"plant_uncertainty": 0.0}
    x1 = plant.updfcn(0.0, x0[offset : offset + 18], np.array([0.3, 0.5]), params)
    np.testing.assert_array_equal(x1[:17], robot.step(robot.initial_state(pose), 0.3, 0.5, 0.01))


def test_heading_output_is_continuous_over_several_turns(mujoco, paper):
    """The pose output unwraps θ like the kinematic plant, although the quaternion wraps it.

    A circle of radius 1 m every 5 s (v = 1.26 m/s, v²/r = 1.6 m/s² < friction · g), tracked
    for 12 s from rest on the reference: θ grows past 4π without a jump (|Δθ| per sample
    < 0.05 rad) and follows the unwrapped reference heading (which the kinematic plant
    tracks exactly here): measured within 0.205 rad while the robot gets up to speed and
    0.013 rad after 2 s (asserted: 0.25 and 0.02 rad). A wrapped θ would be 2π off.
    """
    circle = {"kind": "circle", "radius": 1.0, "period": 5.0}
    sc = on_reference(
        nominal(with_overrides(paper, {"simulation.duration": 12.0, "reference": circle}))
    )
    phys = wmrctl.simulate(on_mujoco(sc), "backstepping", engine="direct").timeseries
    theta = phys["theta"].to_numpy()
    lag = np.abs(theta - phys["theta_ref"].to_numpy())
    assert theta[-1] > 4.0 * math.pi
    assert np.abs(np.diff(theta)).max() < 0.05
    assert lag.max() < 0.25
    assert lag[phys["time"].to_numpy() >= 2.0].max() < 0.02


def test_uncertainty_is_a_wheel_radius_mismatch(mujoco, paper):
    """Δ = 0.1: the controller assumes wheels 1/1.1 of the true radius; the robot goes 10 % further.

    Physics: set points (1 + Δ)(v ± w·L/2)/r are those for an assumed radius r/(1 + Δ); wheels
    of radius r rolling without slip then move at (1 + Δ)·v, the kinematic plant's Δ. Open
    loop, v = 0.5 m/s held for 4 s: the distance covered from 1 s to 4 s (after the start from
    rest) is 1.1 times that with Δ = 0, within 0.3 %.
    """
    plant = mujoco_plant.MujocoPlant(on_mujoco(paper))

    def x_after(uncertainty, seconds):
        x, xs = plant.initial_state((0.0, 0.0, 0.0)), []
        for k in range(round(seconds / plant.dt)):
            x = plant.update(k * plant.dt, x, np.array([0.5, 0.0]), uncertainty)
            xs.append(plant.output(x)[0])
        return np.array(xs)

    nominal_x, larger_x = x_after(0.0, 4.0), x_after(0.1, 4.0)
    cruise = (larger_x[-1] - larger_x[99]) / (nominal_x[-1] - nominal_x[99])
    assert cruise == pytest.approx(1.1, abs=0.003)


def test_velocity_disturbance_becomes_a_force_on_the_chassis(mujoco, paper):
    """d_y = 0.5 m/s pushes with k_f·d_y = 12 N sideways; beyond μ·m·g it slides the robot.

    Physics: the wheels cannot roll sideways, so the push is resisted by Coulomb friction
    μ·m·g = 0.2 · 2.402 kg · 9.81 m/s² = 4.71 N; the rest accelerates the robot:
    y(1 s) = (12 N − 4.71 N) / (2 · 2.402 kg) ≈ 1.52 m (within 2 %), with zero command.
    """
    sc = on_mujoco(paper, floor_friction=0.2)
    plant = mujoco_plant.MujocoPlant(sc)
    push = make_disturbance(StepConfig(amplitude=(0.0, 0.5, 0.0), start_time=0.0))
    x = plant.initial_state((0.0, 0.0, 0.0))
    for k in range(100):
        x = plant.update(k * plant.dt, x, np.zeros(2), 0.0, push)
    robot = plant.robot
    mass = float(robot.model.body_subtreemass[robot.model.body("chassis").id])
    force = sc.mujoco.disturbance_force_gain * 0.5
    expected = 0.5 * (force - 0.2 * mass * 9.81) / mass
    assert plant.output(x)[1] == pytest.approx(expected, rel=0.02)


def test_mujoco_blow_up_is_a_divergence_not_a_reset(mujoco, paper, tmp_path, monkeypatch):
    """MuJoCo resets a blown-up simulation to the origin; the plant reports a divergence instead.

    A state with a 1e30 m/s chassis velocity: MuJoCo's own check fires (it would silently put
    the robot back at its initial pose) and the update raises DivergedError. A non-finite
    command in the loop (an infinite gain) makes a diverged result on either engine, with NaN
    metrics, on the MuJoCo plant (not a kinematic replay).
    """
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    sc = on_mujoco(with_overrides(paper, {"simulation.duration": 1.0}))
    plant = mujoco_plant.MujocoPlant(sc)
    x = plant.initial_state((0.0, 0.0, 0.0))
    x[9] = 1e30
    with pytest.raises(wmrctl.core.exceptions.DivergedError, match="unstable"):
        plant.update(0.0, x, np.zeros(2))
    for engine in ("direct", "interconnect"):
        r = wmrctl.simulate(sc, "backstepping", engine=engine, params={"bs_kx": math.inf})
        assert r.status == "diverged" and "non-finite command" in r.message
        assert math.isnan(r.metrics["rmse_err_x"])


def test_bad_mujoco_timestep_is_one_line_naming_the_key(mujoco, paper, tmp_path, capsys):
    """A MuJoCo timestep that does not divide dt: ScenarioError / exit 2, one line, no output."""
    with pytest.raises(ScenarioError, match=r"\[mujoco\] timestep: must divide"):
        on_mujoco(paper, timestep=0.003)
    path = tmp_path / "bad.toml"
    path.write_text('[plant]\nmodel = "mujoco"\n[mujoco]\ntimestep = 0.003\n')
    out = tmp_path / "out"
    assert main(["compare", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.toml: [mujoco] timestep" in err
    assert not out.exists()


def test_compare_plant_mujoco_writes_both_plants_side_by_side(mujoco, tmp_path, capsys):
    """``compare --plant mujoco``: the MuJoCo runs, the kinematic ones, and the side-by-side table.

    Short run without disturbance: the kinematic robot never moves sideways (sideways speed RMS
    < 1e-9 m/s, eq. 1 has no lateral velocity); the MuJoCo one does a little as its tyres take
    up the turn (measured ~0.002 m/s, < 0.01).
    """
    path = tmp_path / "short.toml"
    path.write_text('name = "short"\n[simulation]\nduration = 2.0\n')
    out = tmp_path / "cmp"
    code = main(
        ["compare", str(path), "--plant", "mujoco", "--engine", "direct", "--out", str(out)]
    )
    assert code == 0
    names = {p.name for p in out.iterdir()}
    assert {"plants.csv", "plants.png", "metrics.csv", "timeseries_fuzzy.csv"} <= names
    assert {"timeseries_fuzzy_kinematic.csv", "timeseries_backstepping_kinematic.csv"} <= names
    table = pd.read_csv(out / "plants.csv")
    assert list(table.columns) == ["controller", "plant", "status", *physics_report.TABLE_COLUMNS]
    assert list(zip(table["controller"], table["plant"], strict=True)) == [
        ("fuzzy", "kinematic"),
        ("fuzzy", "mujoco"),
        ("backstepping", "kinematic"),
        ("backstepping", "mujoco"),
    ]
    kin = table[table["plant"] == "kinematic"]["lateral_speed_rms"]
    phys = table[table["plant"] == "mujoco"]["lateral_speed_rms"]
    assert (kin < 1e-9).all() and (phys > 1e-5).all() and (phys < 0.01).all()
    # The scenario written is the one run: on the MuJoCo plant.
    assert 'model = "mujoco"' in (out / "scenario.toml").read_text()
    assert "mujoco" in capsys.readouterr().out


def test_without_mujoco_the_plant_says_the_extra_is_missing(paper, tmp_path, monkeypatch, capsys):
    """Without the ``mujoco`` package: a clear ImportError from the API, exit 2 from the CLI.

    Simulated by making ``import mujoco`` fail (``sys.modules['mujoco'] = None``) and emptying
    the cache of compiled robots; the kinematic plant still works.
    """
    monkeypatch.setitem(sys.modules, "mujoco", None)
    mujoco_plant._robot.cache_clear()
    try:
        sc = on_mujoco(with_overrides(paper, {"simulation.duration": 0.5}))
        with pytest.raises(ImportError, match=r'pip install "wmrctl\[mujoco\]"'):
            wmrctl.simulate(sc, "fuzzy")
        out = tmp_path / "out"
        assert main(["compare", "--plant", "mujoco", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "wmrctl[mujoco]" in err and not out.exists()
        assert wmrctl.simulate(with_overrides(sc, {"plant.model": "kinematic"}), "fuzzy").ok
    finally:
        mujoco_plant._robot.cache_clear()


def test_report_section_runs_the_other_plant_and_links_its_files(mujoco, paper, tmp_path):
    """The report's section: given runs on one plant, compare_plants runs the other and the
    section writes, links and tabulates them.

    Without the extra it says so in one line instead of failing the report.
    """
    sc = with_overrides(paper, {"simulation.duration": 1.0})
    kin = [wmrctl.simulate(sc, c, engine="direct") for c in ("fuzzy", "backstepping")]
    text = physics.report_section(tmp_path, physics_report.compare_plants(kin))
    assert text.startswith("## Kinematic vs MuJoCo physics plant")
    assert "](physics/plants.png)" in text and (tmp_path / "physics" / "plants.png").exists()
    rows = [line for line in text.splitlines() if line.startswith("| fuzzy") or "| backst" in line]
    assert len(rows) == 4 and sum("MuJoCo" in row for row in rows) == 2
    assert len(pd.read_csv(tmp_path / "physics" / "plants.csv")) == 4


def test_report_section_without_mujoco_says_so(paper, tmp_path, monkeypatch):
    """No ``mujoco``: the section is one paragraph naming the missing extra, no files."""
    monkeypatch.setitem(sys.modules, "mujoco", None)
    mujoco_plant._robot.cache_clear()
    try:
        sc = with_overrides(paper, {"simulation.duration": 0.5})
        kin = [wmrctl.simulate(sc, "backstepping", engine="direct")]
        plants = physics_report.compare_plants(kin)
        assert plants.results == () and "wmrctl[mujoco]" in plants.not_run
        text = physics.report_section(tmp_path, plants)
        assert "Not run" in text and "wmrctl[mujoco]" in text
        assert not (tmp_path / "physics").exists()
    finally:
        mujoco_plant._robot.cache_clear()


@dataclass(frozen=True)
class _IntegralConfig(Section):
    """Test law: Kanayama's law plus an integral of e_y on the turn rate."""

    kx: float = key(1.0, "1/s", "gain on e_x", ge(0))
    ky: float = key(6.0, "1/m^2", "gain on e_y, times v_r", ge(0))
    ktheta: float = key(2.0, "1/m", "gain on sin e_theta, times v_r", ge(0))
    ki: float = key(0.5, "1/(m*s)", "gain on the integral of e_y", ge(0))


def _integral_law(step):
    g, r, integral = step.gains, step.reference, step.state["int_e_y"]
    v = r.v * np.cos(step.e_theta) + g["kx"] * step.e_x
    w = r.w + r.v * (g["ky"] * step.e_y + g["ktheta"] * np.sin(step.e_theta)) + g["ki"] * integral
    return Command(v, w, {"int_e_y": integral})


def _integral_update(step, sent):
    return {"int_e_y": step.state["int_e_y"] + step.dt * step.e_y}


@pytest.fixture
def integral_law():
    """A controller with a state, defined here and registered as a user's would be."""
    spec = register_controller(
        Controller(
            name="tunemc_integral",
            config=_IntegralConfig,
            law=_integral_law,
            update=_integral_update,
            states=("int_e_y",),
            signals=("int_e_y",),
            presentation=Presentation(label="Kanayama + integral of e_y (test)"),
        )
    )
    yield spec
    unregister_controller(spec.name)


def test_a_plugin_controller_runs_on_the_mujoco_plant_in_both_engines(mujoco, paper, integral_law):
    """Any registered controller drives the physics robot, and the direct MuJoCo loop (the step
    API, i.e. the one control step, and the plant's update function) equals the python-control
    interconnection of its generated block and the MuJoCo block bit for bit; the controller's
    own state (∫e_y) is carried identically by both. 1.5 s from a 0.2 m lateral offset."""
    sc = on_mujoco(with_overrides(paper, {"simulation.duration": 1.5}))
    sc = with_overrides(sc, {"simulation.initial_pose": [0.0, -0.2, 0.0]})
    direct = wmrctl.simulate(sc, integral_law.name, engine="direct", checks=False)
    python_control = wmrctl.simulate(sc, integral_law.name, engine="interconnect", checks=False)
    assert direct.status == python_control.status == "ok"
    # Bit-exact by design: the same update functions, the interconnection only routes signals.
    pd.testing.assert_frame_equal(direct.timeseries, python_control.timeseries, check_exact=True)
    loop = mujoco_engine.run_loop(sc, integral_law.name)
    assert set(loop.signals) >= {"int_e_y", "v_cmd", "d_theta"}
    # The integral state is logged before its update: ∫e_y(t_k) = dt · Σ_{j<k} e_y(t_j).
    dt = sc.simulation.dt
    expected = dt * np.concatenate([[0.0], np.cumsum(loop.signals["e_y"][:-1])])
    np.testing.assert_allclose(loop.signals["int_e_y"], expected, rtol=1e-12, atol=1e-15)
    assert np.abs(loop.signals["int_e_y"]).max() > 1e-3


def test_the_plant_module_imports_no_engine():
    """Layers point one way: the MuJoCo plant (python-control layer) imports nothing from
    wmrctl.engines; the MuJoCo loop lives in wmrctl.engines.mujoco and uses the plant."""
    tree = ast.parse(Path(mujoco_plant.__file__).read_text(encoding="utf-8"))
    imported = [
        node.module or ""
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom) and node.level > 0
    ]
    assert imported and not [m for m in imported if m.startswith("engines")]
    assert not hasattr(mujoco_plant, "run_loop")


def test_unknown_controller_on_the_mujoco_loop_is_one_line(paper):
    """The MuJoCo loop resolves its controller from the registry before building the robot."""
    from wmrctl.registry import UnknownControllerError

    with pytest.raises(UnknownControllerError, match="unknown controller 'pid'") as err:
        mujoco_engine.run_loop(on_mujoco(paper), "pid")
    assert "\n" not in str(err.value)


def test_physics_comparison_orders_any_controllers_by_registry(mujoco, paper, integral_law):
    """The side-by-side table takes any registered controllers and lists them in registration
    order (built-ins first), each on the kinematic then the MuJoCo plant; the figure is titled
    with each controller's label. 1 s runs."""
    sc = with_overrides(paper, {"simulation.duration": 1.0})
    results = physics_report.run_comparison(sc, [integral_law.name, "backstepping"])
    table = physics_report.comparison_table(results)
    assert list(zip(table["controller"], table["plant"], strict=True)) == [
        ("backstepping", "kinematic"),
        ("backstepping", "mujoco"),
        (integral_law.name, "kinematic"),
        (integral_law.name, "mujoco"),
    ]
    assert (table["status"] == "ok").all()
    fig = physics.comparison_figure(results)
    titles = [ax.get_title() for ax in fig.axes]
    assert integral_law.label in titles and "backstepping" in titles


def test_physics_comparison_figure_wraps_many_controllers_and_keeps_its_legend_off(mujoco, paper):
    """With four controllers the kinematic-vs-MuJoCo figure is made without pyplot, wraps into
    rows of at most three controller columns (six side by side were 31 inches wide), its
    error panels share one y axis (and so do its sideways-speed panels) so that the
    controllers compare at a glance, and its legend lies off every panel. 0.5 s runs."""
    from tests.figure_checks import legends_clear_of_data, made_outside_pyplot

    sc = with_overrides(paper, {"simulation.duration": 0.5})
    names = ["fuzzy", "backstepping", "linear", "lqr"]
    results = physics_report.run_comparison(sc, names)
    fig = made_outside_pyplot(lambda: physics.comparison_figure(results))
    assert legends_clear_of_data(fig) == 1
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 3 * len(names)
    assert fig.get_figwidth() <= physics.FIGURE_COLUMNS * 5.2
    # The grid's columns (an equal-aspect path panel shrinks inside its cell, so the panels'
    # left edges no longer line up with the error panels').
    columns = {ax.get_subplotspec().colspan.start for ax in shown}
    assert len(columns) == physics.FIGURE_COLUMNS
    for ylabel in ("position error |q_ref − q| [m]", "sideways speed [m/s]"):
        limits = {ax.get_ylim() for ax in shown if ax.get_ylabel() == ylabel}
        assert len(limits) == 1, ylabel
    titles = [ax.get_title() for ax in shown if ax.get_title()]
    assert titles == [get_controller(n).label for n in names]
