"""Scenario files: TOML in, validated immutable dataclasses out, and back.

A scenario fixes everything a run depends on: the time grid, the reference trajectory, the plant
(model and uncertainty Δ), the disturbance d(t), the pose measurement noise, the gains of every
registered controller, the actuator limits and the metric settings. This package is the only
part of wmrctl that reads TOML.

Layout of a file (every section and every key is optional; omitted ones take their defaults)::

    name = "paper-lemniscate"
    [simulation]   duration, dt, initial_pose, substeps
    [reference]    kind = "lemniscate" | "circle" | "line" | "waypoints", then that kind's keys
    [plant]        model, uncertainty
    [disturbance]  kind = "none" | "sinusoid" | "step" | "noise", then that kind's keys
    [<controller>] one section per controller it is given: [fuzzy], [backstepping], ...
    [sensor]       kind = "none" | "noise" (position_rms, heading_rms, seed): the measured pose
    [robot]        v_max, w_max
    [actuator]     kind = "none" | "first_order" (time_constant, rate_limit): what the plant gets
    [metrics]      band, steady_fraction
    [mujoco]       wheel_radius, track_width, masses, servo, floor_friction, ... (MuJoCo plant)
    [montecarlo]   runs, seed, uncertainty, amplitude_min/max, phase_min/max, pose_offset

Modules: :mod:`~wmrctl.scenario.schema` (the key/section machinery and errors),
:mod:`~wmrctl.scenario.sections` (the scenario's own sections), :mod:`~wmrctl.scenario.model`
(:class:`Scenario`) and :mod:`~wmrctl.scenario.io` (reading, writing, overrides).

The scenario reads no registry: it is given the controllers whose sections it has (a
:class:`ControllerCatalogue`, the ``controllers`` argument of the readers); the readers with the
registered controllers' sections, what ``wmrctl.load_scenario`` and the command line use, are
:mod:`wmrctl.controllers.scenarios`, in the controllers' layer above this one.
"""

from .io import (
    load_scenario,
    parse_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    with_overrides,
)
from .model import STATIC_SECTIONS, ControllerCatalogue, ControllerSections, Scenario, Sections
from .schema import (
    Check,
    Pair,
    Quad,
    ScenarioError,
    Section,
    Triple,
    between,
    ge,
    gt,
    key,
    le,
    section,
)
from .sections import (
    ACTUATOR_KINDS,
    DISTURBANCE_KINDS,
    MAX_COORDINATE,
    MAX_MONTECARLO_RUNS,
    MAX_SAMPLES,
    MAX_SENSOR_SEED,
    PLANT_MODELS,
    REFERENCE_KINDS,
    SENSOR_KINDS,
    Actuator,
    CircleConfig,
    Disturbance,
    FirstOrderActuatorConfig,
    LemniscateConfig,
    LineConfig,
    Metrics,
    MonteCarlo,
    MujocoConfig,
    NoActuatorConfig,
    NoDisturbanceConfig,
    NoiseConfig,
    NoSensorConfig,
    Plant,
    PoseNoiseConfig,
    Reference,
    Robot,
    Sensor,
    Simulation,
    SinusoidConfig,
    StepConfig,
    WaypointsConfig,
)

__all__ = [
    "ACTUATOR_KINDS",
    "DISTURBANCE_KINDS",
    "MAX_COORDINATE",
    "MAX_MONTECARLO_RUNS",
    "MAX_SAMPLES",
    "MAX_SENSOR_SEED",
    "PLANT_MODELS",
    "REFERENCE_KINDS",
    "SENSOR_KINDS",
    "STATIC_SECTIONS",
    "Actuator",
    "Check",
    "CircleConfig",
    "ControllerCatalogue",
    "ControllerSections",
    "Disturbance",
    "LemniscateConfig",
    "LineConfig",
    "Metrics",
    "MonteCarlo",
    "MujocoConfig",
    "FirstOrderActuatorConfig",
    "NoActuatorConfig",
    "NoDisturbanceConfig",
    "NoiseConfig",
    "NoSensorConfig",
    "Pair",
    "Plant",
    "PoseNoiseConfig",
    "Quad",
    "Reference",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Section",
    "Sections",
    "Sensor",
    "Simulation",
    "SinusoidConfig",
    "StepConfig",
    "Triple",
    "WaypointsConfig",
    "key",
    "load_scenario",
    "parse_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_toml",
    "section",
    "with_overrides",
    "between",
    "ge",
    "gt",
    "le",
]
