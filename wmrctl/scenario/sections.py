"""The scenario's own sections: time grid, reference, plant, disturbance, sensor, limits, ...

The controllers' sections (their gains) are defined by the controllers themselves
(:mod:`wmrctl.controllers`); a scenario is given them
(:class:`~wmrctl.scenario.ControllerCatalogue`; the registered controllers' through
:mod:`wmrctl.controllers.scenarios`).

Extending
---------
* A new reference, disturbance, sensor or actuator kind: write a dataclass whose first field is
  ``kind`` (a ``Literal``), and add it to :data:`REFERENCE_KINDS`, :data:`DISTURBANCE_KINDS`,
  :data:`SENSOR_KINDS` or :data:`ACTUATOR_KINDS`.
* A new plant model: append its name to :data:`PLANT_MODELS`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .schema import Check, Pair, Section, Triple, _open, _show, ge, gt, key

#: robot of :mod:`wmrctl.systems.mujoco_plant` (configured by the ``[mujoco]`` section).
PLANT_MODELS: tuple[str, ...] = ("kinematic", "mujoco")

#: Relative tolerance for "duration is a whole number of samples": 60.0 / 0.01 is 5999.999999999999
#: in binary floating point, so an exact test would reject the paper's own grid.
_SAMPLE_TOLERANCE = 1e-9

#: Most controller samples a run may have. A run holds its whole time series in memory, 0.5-1 kB
#: of resident memory per sample at its peak (reports/long_run.md; up to 2 kB of transient
#: allocations), so 10 million samples (27.8 h at dt = 0.01 s) is already 5-20 GB; a longer grid
#: is refused up front rather than failing with a MemoryError (or an OverflowError, for
#: duration / dt = inf) after the loop has started.
MAX_SAMPLES = 10_000_000

#: Largest |coordinate| of a pose [m for x, y; rad for theta]. float64 resolves 1e-10 there; far
#: beyond, a step is lost in rounding (a heading of 1e300 rad cannot change at all: its spacing
#: is 1e284), so the robot would silently stand still. wmrctl.engines.checks applies it to the
#: reference.
MAX_COORDINATE = 1e6


# --------------------------------------------------------------------------------------------------
# Sections


@dataclass(frozen=True)
class Simulation(Section):
    """Time grid and initial condition of the run."""

    duration: float = key(60.0, "s", "length of the run, a whole number of samples", gt(0))
    dt: float = key(0.01, "s", "controller sample time", gt(0))
    initial_pose: Triple = key(
        (0.0, 0.0, 0.0),
        "m, m, rad",
        "robot pose q(0) = [x, y, theta]",
        Check(f"within +-{MAX_COORDINATE:g}", lambda v: abs(v) <= MAX_COORDINATE),
    )
    substeps: int = key(
        4,
        "",
        "RK4 integration substeps per controller sample",
        ge(1),
        Check("<= 1000", lambda v: v <= 1000),
    )

    def _validate(self) -> None:
        ratio = self.duration / self.dt
        if not ratio <= MAX_SAMPLES * (1.0 + _SAMPLE_TOLERANCE):  # also catches inf
            raise self._error(
                "duration",
                f"{self.duration!r} s / dt = {self.dt!r} s is {ratio:.3g} samples, more than the "
                f"limit of {MAX_SAMPLES} (scenario.MAX_SAMPLES)",
            )
        if round(ratio) < 1:
            raise self._error(
                "duration", f"{self.duration!r} s is shorter than one sample of dt = {self.dt!r} s"
            )
        if abs(ratio - round(ratio)) > _SAMPLE_TOLERANCE * max(1.0, abs(ratio)):
            raise self._error(
                "duration",
                f"{self.duration!r} s is not a whole number of samples of dt = {self.dt!r} s",
            )

    @property
    def n_samples(self) -> int:
        """Number of controller samples N = duration / dt."""
        return round(self.duration / self.dt)

    @property
    def times(self) -> np.ndarray:
        """Sample times 0, dt, ..., N dt (N + 1 values, exact multiples of dt)."""
        return np.arange(self.n_samples + 1) * self.dt


# Reference trajectories. Each kind's first field is `kind`; the table below maps it to the class.


@dataclass(frozen=True)
class LemniscateConfig(Section):
    """Gerono lemniscate x = cx + ax sin(2 pi t / T), y = cy + ay sin(4 pi t / T)."""

    kind: Literal["lemniscate"] = key("lemniscate", "", "reference trajectory kind")
    center: Pair = key((0.5, 0.5), "m", "centre [cx, cy]")
    amplitude: Pair = key((1.5, 1.0), "m", "half-widths [ax, ay]", gt(0))
    period: float = key(30.0, "s", "time T of one full figure-eight", gt(0))


@dataclass(frozen=True)
class CircleConfig(Section):
    """Circle of constant speed about `center`, starting at polar angle `phase`."""

    kind: Literal["circle"] = key("circle", "", "reference trajectory kind")
    center: Pair = key((0.0, 0.0), "m", "centre [cx, cy]")
    radius: float = key(1.0, "m", "radius", gt(0))
    period: float = key(20.0, "s", "time of one revolution", gt(0))
    phase: float = key(0.0, "rad", "initial polar angle")
    clockwise: bool = key(False, "", "turn clockwise instead of counter-clockwise")


@dataclass(frozen=True)
class LineConfig(Section):
    """Straight line at constant speed."""

    kind: Literal["line"] = key("line", "", "reference trajectory kind")
    start: Pair = key((0.0, 0.0), "m", "position at t = 0 [x, y]")
    heading: float = key(0.0, "rad", "direction of travel")
    speed: float = key(0.3, "m/s", "constant speed", gt(0))


@dataclass(frozen=True)
class WaypointsConfig(Section):
    """Smooth curve through points, knot times from chord length / speed."""

    kind: Literal["waypoints"] = key("waypoints", "", "reference trajectory kind")
    points: tuple[Pair, ...] = key(
        ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)), "m", "points [[x, y], ...] (>= 3)"
    )
    speed: float = key(0.3, "m/s", "nominal speed (sets the knot times)", gt(0))

    def _validate(self) -> None:
        if len(self.points) < 3:
            raise self._error("points", f"needs at least 3 points, got {len(self.points)}")
        for i, (p, q) in enumerate(zip(self.points, self.points[1:], strict=False)):
            if p == q:
                raise self._error("points", f"points {i} and {i + 1} are equal: {_show(p)}")


Reference = LemniscateConfig | CircleConfig | LineConfig | WaypointsConfig


def _kind_table(*classes: type) -> dict[str, type]:
    return {cls.kind: cls for cls in classes}  # type: ignore[attr-defined]


#: Reference kinds: ``kind`` string -> class.
REFERENCE_KINDS: dict[str, type] = _kind_table(
    LemniscateConfig, CircleConfig, LineConfig, WaypointsConfig
)


@dataclass(frozen=True)
class Plant(Section):
    """Simulated robot: model and structural uncertainty."""

    model: str = key("kinematic", "", "plant model", choices=lambda: PLANT_MODELS)
    uncertainty: float = key(0.1, "", "Delta: the plant applies (1 + Delta) S(q) u", gt(-1))


# Disturbances d(t), added to the state derivative: channels x [m/s], y [m/s], theta [rad/s].

_CHANNELS = "m/s, m/s, rad/s"


@dataclass(frozen=True)
class NoDisturbanceConfig(Section):
    """No disturbance: d(t) = 0."""

    kind: Literal["none"] = key("none", "", "disturbance kind")


@dataclass(frozen=True)
class SinusoidConfig(Section):
    """d_i(t) = amplitude_i sin(2 pi frequency_i t + phase_i) on each channel."""

    kind: Literal["sinusoid"] = key("sinusoid", "", "disturbance kind")
    amplitude: Triple = key((0.02, 0.02, 0.05), _CHANNELS, "amplitude [x, y, theta]")
    frequency: Triple = key((0.1, 0.1, 0.2), "Hz", "frequency [x, y, theta]", ge(0))
    phase: Triple = key((0.0, math.pi / 2, 0.0), "rad", "phase [x, y, theta]")


@dataclass(frozen=True)
class StepConfig(Section):
    """d(t) = amplitude for t >= start_time, 0 before."""

    kind: Literal["step"] = key("step", "", "disturbance kind")
    amplitude: Triple = key((0.02, 0.02, 0.05), _CHANNELS, "step height [x, y, theta]")
    start_time: float = key(10.0, "s", "time of the step", ge(0))


@dataclass(frozen=True)
class NoiseConfig(Section):
    """Band-limited noise: a sum of random-phase sinusoids up to `bandwidth`, seeded."""

    kind: Literal["noise"] = key("noise", "", "disturbance kind")
    amplitude: Triple = key((0.02, 0.02, 0.05), _CHANNELS, "RMS value [x, y, theta]", ge(0))
    bandwidth: float = key(0.5, "Hz", "highest frequency", gt(0))
    seed: int = key(0, "", "random seed", ge(0))
    components: int = key(
        32, "", "number of sinusoids per channel", ge(1), Check("<= 10000", lambda v: v <= 10000)
    )


Disturbance = NoDisturbanceConfig | SinusoidConfig | StepConfig | NoiseConfig

#: Disturbance kinds: ``kind`` string -> class.
DISTURBANCE_KINDS: dict[str, type] = _kind_table(
    NoDisturbanceConfig, SinusoidConfig, StepConfig, NoiseConfig
)


# Pose sensor: what the controller reads. The plant always moves on its true pose.

#: Largest seed of the pose noise: seeds travel as float64 in a batch's cases, exact up to 2^53.
MAX_SENSOR_SEED = 2**53


@dataclass(frozen=True)
class NoSensorConfig(Section):
    """Perfect pose measurement: the controller reads the true pose."""

    kind: Literal["none"] = key("none", "", "pose sensor kind")


@dataclass(frozen=True)
class PoseNoiseConfig(Section):
    """White Gaussian noise on the pose the controller reads, a function of (seed, sample) only.

    The controller is given q + n_k; the plant, the logged pose and errors and the metrics are
    the true ones. n_k is independent per channel and sample (wmrctl.core.sensor).
    """

    kind: Literal["noise"] = key("noise", "", "pose sensor kind")
    position_rms: float = key(
        0.01,
        "m",
        "RMS (standard deviation) of the noise on each of x and y",
        ge(0),
        Check(f"<= {MAX_COORDINATE:g}", lambda v: v <= MAX_COORDINATE),
    )
    heading_rms: float = key(
        0.01,
        "rad",
        "RMS (standard deviation) of the noise on theta",
        ge(0),
        # Beyond pi the wrapped heading is all but uniform on the circle: no sensor at all.
        Check("<= pi", lambda v: v <= math.pi),
    )
    seed: int = key(
        0,
        "",
        "noise seed: the same seed gives the same noise at every sample",
        ge(0),
        Check("<= 2**53", lambda v: v <= MAX_SENSOR_SEED),
    )


Sensor = NoSensorConfig | PoseNoiseConfig

#: Pose sensor kinds: ``kind`` string -> class.
SENSOR_KINDS: dict[str, type] = _kind_table(NoSensorConfig, PoseNoiseConfig)


# Actuator: what the plant receives of the command sent (after the [robot] limits).


@dataclass(frozen=True)
class NoActuatorConfig(Section):
    """Ideal actuators: the plant receives the command sent, held over the sample."""

    kind: Literal["none"] = key("none", "", "actuator kind")


@dataclass(frozen=True)
class FirstOrderActuatorConfig(Section):
    """First-order lag with an optional rate limit per channel, between limiter and plant.

    du_a/dt = clip((u_sent - u_a) / tau, -a, a) per channel (v, w), the sent command held over
    the sample; u_a(0) = (v_r(0), w_r(0)) of the reference (wmrctl.core.actuator).
    """

    kind: Literal["first_order"] = key("first_order", "", "actuator kind")
    time_constant: Pair = key(
        (0.05, 0.05),
        "s",
        "lag time constants [tau_v, tau_w] (0: no lag on that channel)",
        ge(0),
        Check("<= 1e6", lambda v: v <= 1e6),
    )
    rate_limit: Pair | None = key(
        None,
        "m/s^2, rad/s^2",
        "rate limits [a_v, a_w] of the applied command (omitted: none)",
        gt(0),
    )


Actuator = NoActuatorConfig | FirstOrderActuatorConfig

#: Actuator kinds: ``kind`` string -> class.
ACTUATOR_KINDS: dict[str, type] = _kind_table(NoActuatorConfig, FirstOrderActuatorConfig)


@dataclass(frozen=True)
class Robot(Section):
    """Actuator limits; an omitted limit means no saturation."""

    v_max: float | None = key(None, "m/s", "linear speed limit |v| <= v_max", gt(0))
    w_max: float | None = key(None, "rad/s", "angular speed limit |w| <= w_max", gt(0))


@dataclass(frozen=True)
class Metrics(Section):
    """Settings of the performance metrics."""

    band: float = key(
        0.05, "m", "settling band of the position errors e_x, e_y, err_x, err_y", gt(0)
    )
    band_theta: float = key(0.05, "rad", "settling band of the heading error e_theta", gt(0))
    steady_fraction: float = key(
        0.2, "", "final fraction of the run used for steady-state RMS", _open(0, 1)
    )


#: Width of the MuJoCo robot's wheels [m] (``MujocoParams.wheel_width``): the chassis sits between
#: them, so the track must leave it some room.
_MUJOCO_WHEEL_WIDTH = 0.025


@dataclass(frozen=True)
class MujocoConfig(Section):
    """MuJoCo differential-drive robot, simulated when [plant] model = "mujoco"."""

    wheel_radius: float = key(
        0.05,
        "m",
        "true wheel radius (Delta: the controller assumes wheel_radius / (1 + Delta))",
        gt(0),
    )
    track_width: float = key(0.30, "m", "distance between the wheels' mid-planes", gt(0))
    chassis_mass: float = key(2.0, "kg", "mass of the box chassis", gt(0))
    wheel_mass: float = key(0.2, "kg", "mass of each wheel", gt(0))
    servo_gain: float = key(
        0.3, "N*m*s/rad", "wheel velocity servo: torque = servo_gain (omega_set - omega)", gt(0)
    )
    torque_limit: float = key(0.5, "N*m", "saturation of each wheel torque", gt(0))
    max_wheel_speed: float = key(40.0, "rad/s", "saturation of each wheel-speed set point", gt(0))
    floor_friction: float = key(1.0, "", "wheel/floor sliding friction coefficient", ge(0))
    wheel_contact: str = key(
        "sphere",
        "",
        "tyre shape: crowned, one contact point; or flat, scrubs when turning",
        choices=("sphere", "cylinder"),
    )
    timestep: float = key(0.001, "s", "MuJoCo integration step, dividing [simulation] dt", gt(0))
    disturbance_force_gain: float = key(
        24.0, "N*s/m", "force on the chassis per m/s of d_x, d_y (mass / 0.1 s)", ge(0)
    )
    disturbance_torque_gain: float = key(
        0.3, "N*m*s/rad", "yaw torque per rad/s of d_theta (yaw inertia / 0.1 s)", ge(0)
    )

    def _validate(self) -> None:
        if self.track_width <= 2 * _MUJOCO_WHEEL_WIDTH:
            raise self._error(
                "track_width",
                f"must exceed twice the wheel width ({2 * _MUJOCO_WHEEL_WIDTH:g} m), "
                f"got {self.track_width!r}",
            )


#: Largest number of Monte Carlo cases (memory and time grow with it; split bigger studies).
MAX_MONTECARLO_RUNS = 1_000_000


@dataclass(frozen=True)
class MonteCarlo(Section):
    """Monte Carlo robustness study (wmrctl montecarlo): ranges sampled uniformly per case.

    Each case draws Delta, the disturbance amplitude and phase per channel and an offset of the
    initial pose, independently and uniformly within the ranges (min = max fixes a value). The
    amplitude applies to a sinusoid, step or noise [disturbance], the phase to a sinusoid only;
    with kind = "none" no disturbance is sampled. With a first_order [actuator], the actuator
    ranges (when given) draw its time constants and rate limits per channel as well. Every
    controller runs on the same cases.
    """

    runs: int = key(
        1000,
        "",
        "number of sampled cases, each run by every controller studied",
        ge(1),
        Check(f"<= {MAX_MONTECARLO_RUNS}", lambda v: v <= MAX_MONTECARLO_RUNS),
    )
    seed: int = key(0, "", "seed of the sampling (the same seed draws the same cases)", ge(0))
    uncertainty: Pair = key((-0.2, 0.2), "", "range [min, max] of Delta", gt(-1))
    amplitude_min: Triple = key(
        (0.0, 0.0, 0.0), _CHANNELS, "lowest disturbance amplitude [x, y, theta]", ge(0)
    )
    amplitude_max: Triple = key(
        (0.04, 0.04, 0.1), _CHANNELS, "highest disturbance amplitude [x, y, theta]", ge(0)
    )
    phase_min: Triple = key((0.0, 0.0, 0.0), "rad", "lowest sinusoid phase [x, y, theta]")
    phase_max: Triple = key(
        (2 * math.pi, 2 * math.pi, 2 * math.pi), "rad", "highest sinusoid phase [x, y, theta]"
    )
    pose_offset: Triple = key(
        (0.2, 0.2, 0.5),
        "m, m, rad",
        "half-widths of the uniform offsets added to [simulation] initial_pose [x, y, theta]",
        ge(0),
    )
    actuator_time_constant_min: Pair | None = key(
        None,
        "s",
        "lowest actuator time constant [tau_v, tau_w] (first_order [actuator]; omitted: not drawn)",
        ge(0),
        Check("<= 1e6", lambda v: v <= 1e6),
    )
    actuator_time_constant_max: Pair | None = key(
        None,
        "s",
        "highest actuator time constant [tau_v, tau_w] (with actuator_time_constant_min)",
        ge(0),
        Check("<= 1e6", lambda v: v <= 1e6),
    )
    actuator_rate_limit_min: Pair | None = key(
        None,
        "m/s^2, rad/s^2",
        "lowest actuator rate limit [a_v, a_w] (first_order [actuator]; omitted: not drawn)",
        gt(0),
    )
    actuator_rate_limit_max: Pair | None = key(
        None,
        "m/s^2, rad/s^2",
        "highest actuator rate limit [a_v, a_w] (with actuator_rate_limit_min)",
        gt(0),
    )

    def _validate(self) -> None:
        lo, hi = self.uncertainty
        if lo > hi:
            raise self._error("uncertainty", f"needs min <= max, got {_show(self.uncertainty)}")
        for name in ("actuator_time_constant", "actuator_rate_limit"):
            lows, highs = getattr(self, f"{name}_min"), getattr(self, f"{name}_max")
            if (lows is None) != (highs is None):
                given, missing = (f"{name}_min", f"{name}_max")[:: 1 if highs is None else -1]
                raise self._error(missing, f"is needed with {given} (a range has both ends)")
        for name in ("amplitude", "phase", "actuator_time_constant", "actuator_rate_limit"):
            lows, highs = getattr(self, f"{name}_min"), getattr(self, f"{name}_max")
            if lows is None:
                continue
            for i, (a, b) in enumerate(zip(lows, highs, strict=True)):
                if a > b:
                    raise self._error(
                        f"{name}_max",
                        f"element {i} ({b!r}) is below {name}_min's ({a!r})",
                    )
