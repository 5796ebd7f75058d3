"""Tests of the MuJoCo differential-drive plant (``wmrctl.mujoco_robot``).

All but the last test need the optional ``mujoco`` package and are skipped without it.
Each test compares the rigid-body simulation with the kinematic unicycle integrated here,
with the same zero-order-held commands, at the controller period ``DT``.
"""

from __future__ import annotations

import importlib
import math
import sys

import numpy as np
import pytest

import wmrctl
import wmrctl.core
from wmrctl.core.mujoco_robot import MujocoNotInstalledError, MujocoParams, MujocoRobot

DT = 0.01  # controller period [s]
PERIOD = 30.0  # lemniscate period [s]


@pytest.fixture
def mujoco():
    """Skip the test when the optional ``mujoco`` package is not installed."""
    return pytest.importorskip("mujoco")


def lemniscate_command(t: float) -> tuple[float, float]:
    """Reference (v_r, w_r) of the paper's lemniscate x = 1.5 sin(at), y = sin(2at)."""
    a = 2.0 * math.pi / PERIOD
    xd, yd = 1.5 * a * math.cos(a * t), 2.0 * a * math.cos(2.0 * a * t)
    xdd, ydd = -1.5 * a * a * math.sin(a * t), -4.0 * a * a * math.sin(2.0 * a * t)
    speed2 = xd * xd + yd * yd
    return math.sqrt(speed2), (xd * ydd - yd * xdd) / speed2


def unicycle_step(pose, v: float, w: float, dt: float):
    """Exact flow of x' = v cos(th), y' = v sin(th), th' = w over dt with (v, w) held."""
    x, y, th = pose
    if abs(w) < 1e-12:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    th2 = th + w * dt
    return (
        x + v / w * (math.sin(th2) - math.sin(th)),
        y - v / w * (math.cos(th2) - math.cos(th)),
        th2,
    )


def position_errors(robot: MujocoRobot, command, duration: float, pose0=(0.0, 0.0, 0.0)):
    """Distance [m] between the MuJoCo robot and the kinematic unicycle after each period."""
    state = robot.initial_state(pose0)
    kin = tuple(pose0)
    errors = []
    for k in range(int(round(duration / DT))):
        v, w = command(k * DT)
        state = robot.step(state, v, w, DT, t0=k * DT)
        kin = unicycle_step(kin, v, w, DT)
        x, y, _ = robot.pose(state)
        errors.append(math.hypot(x - kin[0], y - kin[1]))
    return np.array(errors)


def test_follows_kinematic_unicycle_on_lemniscate(mujoco):
    """With stiff servos and friction 1, rolling without slip reproduces the unicycle.

    Physics: velocity servos with a ~10 ms lag and enough torque, on a floor whose friction
    (1.0) far exceeds the lemniscate's lateral acceleration (< 0.1 g), turn the commanded
    (v, w) into wheel rolling without slip, i.e. into the unicycle kinematics. One open-loop
    lap of the lemniscate (30 s, ~12 m) by its reference (v_r, w_r), starting at rest on
    the reference's initial heading: the measured position error stays below 0.025 m
    (mostly the start from rest, where the reference already moves at 0.52 m/s and the
    torque limit caps the acceleration); asserted with margin at 0.05 m.
    """
    a = 2.0 * math.pi / PERIOD
    theta0 = math.atan2(2.0 * a, 1.5 * a)  # heading of the reference at t = 0
    robot = MujocoRobot(MujocoParams(floor_friction=1.0))
    errors = position_errors(robot, lemniscate_command, PERIOD, pose0=(0.0, 0.0, theta0))
    assert errors.max() < 0.05


def test_slippery_floor_hard_turn_slips(mujoco):
    """On a slippery floor the wheels slide in a hard turn; on a grippy floor much less.

    Physics: a turn at v = 1 m/s, w = 3 rad/s needs a centripetal acceleration of
    v w = 3 m/s^2 ~ 0.31 g. With friction 0.05 the floor can give at most 0.05 g, so the
    robot skids outward and its path leaves the kinematic circle (measured: 1.32 m off
    after 3 s); with friction 1.0 it only lags at the start (measured: 0.16 m).
    """
    command = lambda t: (1.0, 3.0)  # noqa: E731
    grip = position_errors(MujocoRobot(MujocoParams(floor_friction=1.0)), command, 3.0)
    slip = position_errors(MujocoRobot(MujocoParams(floor_friction=0.05)), command, 3.0)
    assert grip.max() < 0.25
    assert slip[-1] > 0.8
    assert slip[-1] > 4.0 * grip[-1]


def test_step_is_repeatable(mujoco):
    """The transition is a pure function of the state vector: bit-identical replays.

    Physics/numerics: MuJoCo is deterministic given its full data; ``step`` rebuilds that
    data from the state vector (zeroing controls, applied forces and the solver's warm
    start), so replaying the same commands and disturbance from the same state gives an
    identical trajectory, even after the scratch data was used for another trajectory or
    on a second robot instance.
    """
    params = MujocoParams()

    def force(t: float):
        return 3.0 * math.sin(2.0 * t), -2.0, 0.05 * math.cos(t)

    def trajectory(robot: MujocoRobot) -> np.ndarray:
        state = robot.initial_state((0.3, -0.2, 1.0))
        states = [state]
        for k in range(150):
            v, w = lemniscate_command(k * DT)
            state = robot.step(state, 2.0 * v, 4.0 * w, DT, force=force, t0=k * DT)
            states.append(state)
        return np.array(states)

    robot = MujocoRobot(params)
    first = trajectory(robot)
    # Leave the scratch MjData dirty with an unrelated, violent step.
    robot.step(first[-1], -1.5, 8.0, 0.05, force=lambda t: (50.0, 50.0, 5.0))
    second = trajectory(robot)
    third = trajectory(MujocoRobot(params))
    assert np.array_equal(first, second)
    assert np.array_equal(first, third)

    # A single step from one state twice, and the input state is left untouched.
    state = first[75].copy()
    a = robot.step(state, 0.4, 0.3, DT)
    b = robot.step(state, 0.4, 0.3, DT)
    assert np.array_equal(a, b)
    assert np.array_equal(state, first[75])


def test_wheel_radius_mismatch_scales_distance(mujoco):
    """Wheels 10 % larger than the controller assumes carry the robot 10 % farther.

    Physics: the controller maps v to the wheel speed v / r_a; wheels of radius
    r_m = 1.1 r_a rolling without slip move at r_m * v / r_a = 1.1 v, which is the paper's
    uncertainty Delta = 0.1 on the kinematics. Straight run at 0.5 m/s for 4 s: measured
    ratios 1.0986 over the whole run (the start from rest is torque-limited and not scaled)
    and ~1.100 over the cruise from 1 s to 4 s.
    """
    nominal = MujocoRobot(MujocoParams())
    larger = MujocoRobot(MujocoParams.with_uncertainty(0.1))
    assert larger.params.uncertainty == pytest.approx(0.1)

    def x_history(robot: MujocoRobot) -> np.ndarray:
        state = robot.initial_state()
        xs = [0.0]
        for _ in range(400):
            state = robot.step(state, 0.5, 0.0, DT)
            xs.append(robot.pose(state)[0])
        return np.array(xs)

    x_nom, x_big = x_history(nominal), x_history(larger)
    assert x_big[-1] / x_nom[-1] == pytest.approx(1.1, abs=0.01)
    cruise_ratio = (x_big[400] - x_big[100]) / (x_nom[400] - x_nom[100])
    assert cruise_ratio == pytest.approx(1.1, abs=0.003)
    # The nominal robot itself rolls at the commanded speed (0.5 m/s over the cruise).
    assert (x_nom[400] - x_nom[100]) / 3.0 == pytest.approx(0.5, rel=0.003)


def test_initial_state_is_at_rest_at_pose(mujoco):
    """``initial_state`` puts the robot at the pose, settled: zero commands keep it there.

    Physics: the state is the settled equilibrium on the floor (soft contacts at their rest
    penetration), so with zero wheel-speed set points nothing moves: after 1 s the pose has
    drifted by less than a micrometre / microradian.
    """
    robot = MujocoRobot()
    assert robot.nstates == robot.initial_state().shape[0]
    pose0 = (1.0, -2.0, 2.5)
    state = robot.initial_state(pose0)
    assert robot.pose(state) == pytest.approx(pose0, abs=1e-12)
    for k in range(100):
        state = robot.step(state, 0.0, 0.0, DT, t0=k * DT)
    assert robot.pose(state) == pytest.approx(pose0, abs=1e-6)
    with pytest.raises(ValueError, match="multiple"):
        robot.step(state, 0.0, 0.0, 0.0105)


def test_lateral_force_beyond_friction_pushes_robot_sideways(mujoco):
    """A sideways push is held by wheel friction up to mu m g, then slides the robot.

    Physics: the wheels cannot roll sideways, so a lateral force F on the robot (mass
    m = 2.402 kg, friction mu = 0.2, limit mu m g = 4.71 N) is held by static friction
    when F < mu m g (4 N: the soft contact yields by ~0.06 mm only), and above the limit
    the robot slides with Coulomb friction, a = (F - mu m g) / m, so y(1 s) = a / 2
    (15 N: 2.142 m; measured 2.1428 m).
    """
    robot = MujocoRobot(MujocoParams(floor_friction=0.2))
    mass = float(robot.model.body_subtreemass[robot.model.body("chassis").id])

    def lateral_shift(f_y: float) -> float:
        state = robot.initial_state()
        for k in range(100):
            state = robot.step(state, 0.0, 0.0, DT, force=lambda t: (0.0, f_y, 0.0), t0=k * DT)
        return robot.pose(state)[1]

    assert abs(lateral_shift(4.0)) < 1e-3
    accel = (15.0 - 0.2 * mass * 9.81) / mass
    assert lateral_shift(15.0) == pytest.approx(0.5 * accel, rel=0.02)


def test_import_without_mujoco_gives_clear_error(monkeypatch):
    """Without ``mujoco`` the module imports and using it raises a clear ImportError.

    Simulated by making ``import mujoco`` fail (``sys.modules['mujoco'] = None``) and
    importing a fresh copy of ``wmrctl.mujoco_robot``.
    """
    # Importing a fresh copy rebinds wmrctl.core.mujoco_robot; have monkeypatch restore both.
    monkeypatch.setattr(wmrctl.core, "mujoco_robot", sys.modules["wmrctl.core.mujoco_robot"])
    monkeypatch.delitem(sys.modules, "wmrctl.core.mujoco_robot")
    monkeypatch.setitem(sys.modules, "mujoco", None)
    fresh = importlib.import_module("wmrctl.core.mujoco_robot")

    params = fresh.MujocoParams(floor_friction=0.5)  # pure Python: works without mujoco
    assert params.assumed_wheel_radius == 0.05
    with pytest.raises(ImportError, match=r'pip install "wmrctl\[mujoco\]"') as info:
        fresh.MujocoRobot(params)
    assert isinstance(info.value, fresh.MujocoNotInstalledError)
    assert issubclass(MujocoNotInstalledError, ImportError)


def test_a_blow_up_writes_nothing_into_the_working_directory(tmp_path, monkeypatch):
    """MuJoCo's own log (MUJOCO_LOG.TXT in the cwd) is suppressed; the warning is kept in memory.

    A servo far too stiff for a 10 ms MuJoCo step makes the physics explode on the first step:
    the run is reported diverged, and nothing appears outside the output folder.
    """
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    sc = wmrctl.with_overrides(
        wmrctl.load_scenario(),
        {"simulation.duration": 1.0, "plant.model": "mujoco", "mujoco.servo_gain": 1e9,
         "mujoco.torque_limit": 1e9, "mujoco.timestep": 0.01},
    )  # fmt: skip
    res = wmrctl.simulate(sc, "backstepping", engine="direct")
    assert res.status == "diverged" and "MuJoCo became unstable" in res.message
    assert list(tmp_path.iterdir()) == []
