"""The step API driving the MuJoCo robot: the controller as a real robot would run it.

``wmrctl.stepped_controller(scenario, name)`` is the part of Fig. 3 that runs on a robot (reference,
posture error, control law, limiter) as an object with ``reset()`` and ``step(t, pose) ->
(v, w)``. Here a rigid-body differential-drive robot simulated by MuJoCo (velocity servos,
wheel/floor friction) stands in for the robot's driver: in a ROS 2 node the loop body is the
timer callback, the pose comes from localisation and (v, w) goes out as a ``Twist``. Needs the
``mujoco`` extra (``pip install "wmrctl[mujoco]"``). Saves the paths as ``mujoco_paths.png``.

Run: ``python examples/mujoco_step_api.py [--out DIR] [--duration S]``.
"""

import argparse
from pathlib import Path

import numpy as np

import wmrctl
from wmrctl.core.mujoco_robot import MujocoRobot
from wmrctl.reporting import plots

params = {
    "duration": 30.0,  # s, one lap of the lemniscate
    "controllers": ("fuzzy", "backstepping"),  # any registered names
}


def drive(scenario, name):
    """Step the controller against the MuJoCo robot; return the time, poses and references."""
    ctrl = wmrctl.stepped_controller(scenario, name)  # ctrl.reset() restarts it
    robot = MujocoRobot()  # stands in for your robot's driver
    state = robot.initial_state(scenario.simulation.initial_pose)
    poses, refs = [], []
    for t in scenario.times:  # a timer callback every ctrl.dt seconds
        pose = robot.pose(state)  # measured (x, y, theta)
        v, w = ctrl.step(t, pose)  # -> command
        state = robot.step(state, v, w, ctrl.dt)  # send (v, w), held until the next tick
        poses.append(pose)
        refs.append((ctrl.signals["x_ref"], ctrl.signals["y_ref"]))
    print(f"{name}: last posture error e_x = {ctrl.signals['e_x']:.4f} m, "
          f"e_y = {ctrl.signals['e_y']:.4f} m")  # fmt: skip
    return np.array(poses), np.array(refs)


def main(out: Path, duration: float | None = None) -> None:
    scenario = wmrctl.with_overrides(
        wmrctl.load_scenario(), {"simulation.duration": duration or params["duration"]}
    )
    fig, ax = plots.subplots(figsize=(7, 5))
    for name in params["controllers"]:
        poses, refs = drive(scenario, name)
        line = {k: v for k, v in plots.style(name).items() if k in ("color", "linestyle")}
        ax.plot(poses[:, 0], poses[:, 1], label=f"MuJoCo robot, {plots.label(name)}", **line)
    ax.plot(refs[:, 0], refs[:, 1], color="0.3", linestyle="--", label="reference")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Step API on the MuJoCo robot")
    ax.grid(alpha=0.3)
    plots.legend_below(fig, [ax])
    out.mkdir(parents=True, exist_ok=True)
    plots.save(fig, out / "mujoco_paths.png")
    print(f"figure written to {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--duration", type=float, help="override the run's duration [s]")
    args = parser.parse_args()
    main(args.out, args.duration)
