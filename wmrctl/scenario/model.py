"""The :class:`Scenario`: one validated, immutable object holding every section of a run."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .schema import ScenarioError, _got, section
from .sections import (
    _SAMPLE_TOLERANCE,
    ACTUATOR_KINDS,
    DISTURBANCE_KINDS,
    REFERENCE_KINDS,
    SENSOR_KINDS,
    Actuator,
    Disturbance,
    LemniscateConfig,
    Metrics,
    MonteCarlo,
    MujocoConfig,
    NoActuatorConfig,
    NoDisturbanceConfig,
    NoSensorConfig,
    Plant,
    Reference,
    Robot,
    Sensor,
    Simulation,
)

# --------------------------------------------------------------------------------------------------
# Scenario


@dataclass(frozen=True)
class Scenario:
    """A complete, validated scenario. Each field after `name` is one TOML section.

    The fields are the scenario's own sections; ``gains`` holds one section per controller of
    ``controllers`` (the :class:`ControllerCatalogue` the scenario is given: the registered
    controllers' when it is read by :func:`wmrctl.load_scenario`), keyed by the controller's
    section name, each also readable as an attribute (``scenario.fuzzy``, ...).
    :attr:`sections` lists both, in file order. The scenario reads no registry: what its
    controllers are is what it was given.

    Parameters
    ----------
    name : str
        Free text on one line (terminal lines, table cells, headings).
    simulation, reference, plant, disturbance, sensor, robot, actuator, metrics, mujoco : Section
        The ``[simulation]``, ``[reference]``, ... sections (docs/scenarios.md; the reference,
        disturbance, sensor and actuator sections by their ``kind``); each defaults to its
        defaults.
    montecarlo : Section
        The ``[montecarlo]`` section.
    gains : mapping of str -> Section, optional
        One section per controller of ``controllers``, keyed by its section name.
    controllers : ControllerCatalogue, optional
        The controllers whose sections the scenario may have (default: none).
    """

    name: str
    simulation: Simulation = section(Simulation)
    reference: Reference = section(
        LemniscateConfig, kinds=REFERENCE_KINDS, default_kind="lemniscate"
    )
    plant: Plant = section(Plant)
    disturbance: Disturbance = section(
        NoDisturbanceConfig, kinds=DISTURBANCE_KINDS, default_kind="none"
    )
    sensor: Sensor = section(NoSensorConfig, kinds=SENSOR_KINDS, default_kind="none")
    robot: Robot = section(Robot)
    actuator: Actuator = section(NoActuatorConfig, kinds=ACTUATOR_KINDS, default_kind="none")
    metrics: Metrics = section(Metrics)
    mujoco: MujocoConfig = section(MujocoConfig)
    montecarlo: MonteCarlo = section(MonteCarlo)
    gains: Mapping[str, Any] = field(default_factory=dict)
    controllers: ControllerCatalogue = field(
        default_factory=lambda: ControllerCatalogue(), compare=False, repr=False
    )

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ScenarioError(f"must be a non-empty string, {_got(self.name)}", key="name")
        # A name is free text shown in terminal lines, table cells and headings: any printable
        # text works (dots, slashes, spaces, unicode); a line break or control character would
        # split those lines, and a name longer than a line is not a name.
        bad = next((c for c in self.name if not c.isprintable()), None)
        if bad is not None:
            raise ScenarioError(
                f"must be printable text on one line, got a control character {bad!r}", key="name"
            )
        if len(self.name) > MAX_NAME_LENGTH:
            raise ScenarioError(
                f"must be at most {MAX_NAME_LENGTH} characters, got {len(self.name)}", key="name"
            )
        if not isinstance(self.controllers, ControllerCatalogue):
            object.__setattr__(self, "controllers", ControllerCatalogue(self.controllers))
        object.__setattr__(self, "gains", _controller_sections(self.gains, self.controllers))
        for name, spec in STATIC_SECTIONS.items():
            value = getattr(self, name)
            allowed = tuple(spec.kinds.values()) if spec.kinds else (spec.cls,)
            if not isinstance(value, allowed):
                expected = " or ".join(c.__name__ for c in allowed)
                raise ScenarioError(
                    f"expected {expected}, got {type(value).__name__}", key=name, owner="Scenario"
                )
        mc = self.montecarlo
        for name in ("actuator_time_constant_min", "actuator_rate_limit_min"):
            if getattr(mc, name) is not None and self.actuator.kind == "none":
                raise ScenarioError(
                    'draws an actuator parameter: needs [actuator] kind = "first_order"',
                    section="montecarlo",
                    key=name,
                )
        if self.plant.model == "mujoco":
            # Only the MuJoCo plant steps in [mujoco] timestep, a whole number of times per dt.
            dt, step = self.simulation.dt, self.mujoco.timestep
            n = round(dt / step)
            if n < 1 or abs(n * step - dt) > _SAMPLE_TOLERANCE * dt:
                raise ScenarioError(
                    f"must divide [simulation] dt = {dt!r} s into whole steps, got {step!r}",
                    section="mujoco",
                    key="timestep",
                )

    def __getattr__(self, name: str) -> Any:
        # Only called when normal lookup fails: a controller's section by its name.
        if name.startswith("_") or name in ("gains", "controllers"):
            raise AttributeError(name)
        gains = self.__dict__.get("gains")
        if gains is not None and name in gains:
            return gains[name]
        catalogue = self.__dict__.get("controllers")
        config = catalogue.sections().get(name) if catalogue is not None else None
        if config is not None:
            return config()
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def controller_config(self, controller: Any) -> Any:
        """The section of ``controller`` (a name or a Controller): its gains in this scenario.

        ``controller`` is resolved by the scenario's ``controllers``. A scenario made before
        the controller was registered has no such section stored; its defaults apply.
        """
        section_name, config = self.controllers.config_of(controller)
        stored = self.gains.get(section_name)
        return stored if stored is not None else config()

    @property
    def sections(self) -> Mapping[str, _SectionSpec]:
        """Every section of this scenario, in file order: its own and its controllers'."""
        return Sections(self.controllers)

    @property
    def n_samples(self) -> int:
        """Number of controller samples N = duration / dt."""
        return self.simulation.n_samples

    @property
    def times(self) -> np.ndarray:
        """Sample times 0, dt, ..., N dt (N + 1 values, exact multiples of dt)."""
        return self.simulation.times


@dataclass(frozen=True)
class _SectionSpec:
    cls: type
    kinds: Mapping[str, type] | None
    default_kind: str


#: The scenario's own sections in file order: name -> spec (class, or kind table and default
#: kind). Derived from the fields of :class:`Scenario`.
STATIC_SECTIONS: dict[str, _SectionSpec] = {
    f.name: _SectionSpec(f.metadata["section"], f.metadata["kinds"], f.metadata["default_kind"])
    for f in dataclasses.fields(Scenario)
    if "section" in f.metadata
}

#: Longest scenario name [characters].
MAX_NAME_LENGTH = 200

# The controllers' sections go after this one in a file (where the paper's gains always were).
_CONTROLLERS_AFTER = "disturbance"


class ControllerCatalogue:
    """The controllers' sections a scenario is given: section name -> section class, in order.

    The scenario layer knows no registry: whoever builds a scenario passes the catalogue of its
    controllers. This one is fixed (a mapping, e.g. ``{"fuzzy": FuzzyConfig}``); the registered
    controllers' catalogue, which follows the registry, is
    :data:`wmrctl.controllers.scenarios.REGISTERED`.

    Parameters
    ----------
    sections : mapping, optional
        Section name -> section class (a frozen dataclass deriving from
        :class:`~wmrctl.scenario.Section`), in file order.
    """

    def __init__(self, sections: Mapping[str, type] | None = None) -> None:
        self._sections = dict(sections or {})

    def sections(self) -> dict[str, type]:
        """Section name -> section class of every controller, in file order."""
        return dict(self._sections)

    def config_of(self, controller: Any) -> tuple[str, type]:
        """``(section name, section class)`` of ``controller``: a section name here, or an
        object with ``section`` and ``config`` (a :class:`~wmrctl.controllers.Controller`).

        Raises
        ------
        KeyError
            For a name that is not a section of this catalogue.
        """
        if isinstance(controller, str):
            if controller not in self._sections:
                known = ", ".join(self._sections) or "none"
                raise KeyError(f"unknown controller section {controller!r} (sections: {known})")
            return controller, self._sections[controller]
        return controller.section, controller.config

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._sections!r})"


class ControllerSections(Mapping):
    """The controllers' sections of a scenario: an immutable, hashable mapping name -> section."""

    def __init__(self, items: Mapping[str, Any] | None = None) -> None:
        self._items = dict(items or {})

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __hash__(self) -> int:
        return hash(tuple(self._items.items()))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self._items) == dict(other)
        return NotImplemented

    def __repr__(self) -> str:
        return f"ControllerSections({self._items!r})"


def _controller_sections(
    given: Mapping[str, Any], catalogue: ControllerCatalogue
) -> ControllerSections:
    """Every section of the catalogue's controllers (defaults where not given), in its order."""
    by_section = catalogue.sections()
    if not isinstance(given, Mapping):
        raise ScenarioError(f"expected a table of controller sections, {_got(given)}", key="gains")
    for name, value in given.items():
        config = by_section.get(name)
        if config is None:
            known = ", ".join(by_section) or "none"
            raise ScenarioError(
                f"not the section of a registered controller (controllers' sections: {known})",
                key=str(name),
                owner="Scenario",
            )
        if not isinstance(value, config):
            raise ScenarioError(
                f"expected {config.__name__}, got {type(value).__name__}",
                key=name,
                owner="Scenario",
            )
    return ControllerSections(
        {name: given.get(name) or config() for name, config in by_section.items()}
    )


class Sections(Mapping):
    """Every section of a scenario file, in file order: the scenario's own and the controllers'.

    Resolved from ``controllers`` at each use, so that a catalogue that grows (the registered
    controllers') has every section here.

    Parameters
    ----------
    controllers : ControllerCatalogue
        The controllers whose sections the file has.
    """

    def __init__(self, controllers: ControllerCatalogue) -> None:
        self.controllers = controllers

    def _all(self) -> dict[str, _SectionSpec]:
        out: dict[str, _SectionSpec] = {}
        for name, spec in STATIC_SECTIONS.items():
            out[name] = spec
            if name == _CONTROLLERS_AFTER:
                for section_name, config in self.controllers.sections().items():
                    out[section_name] = _SectionSpec(config, None, "")
        return out

    def __getitem__(self, key: str) -> _SectionSpec:
        return self._all()[key]

    def __iter__(self):
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())

    def __contains__(self, key: object) -> bool:
        return key in STATIC_SECTIONS or key in self.controllers.sections()


# --------------------------------------------------------------------------------------------------
# Reading
