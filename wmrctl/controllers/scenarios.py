"""Scenarios with the registered controllers' sections: what ``wmrctl.load_scenario`` reads.

The scenario package (:mod:`wmrctl.scenario`) reads no registry: its readers are given the
controllers whose sections a scenario has. These readers give them the registered controllers
(:data:`REGISTERED`, which follows the registry: a controller registered later has its section
in every scenario read this way, with its defaults), so that a scenario file may hold a
section for every built-in and every loaded plug-in. The command line and every analysis read
scenarios through them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .. import registry
from ..scenario import io
from ..scenario.model import ControllerCatalogue, Scenario, Sections

__all__ = [
    "REGISTERED",
    "SECTIONS",
    "RegisteredControllers",
    "load_scenario",
    "parse_scenario",
    "scenario_from_dict",
]


class RegisteredControllers(ControllerCatalogue):
    """The registered controllers' sections, in registration order, read at each use."""

    def __init__(self) -> None:
        super().__init__()

    def sections(self) -> dict[str, type]:
        """``{section name: section class}`` of every registered controller, in order."""
        return {spec.section: spec.config for spec in registry.controllers()}

    def config_of(self, controller: Any) -> tuple[str, type]:
        """``(section name, section class)`` of a registered controller (a name or the object).

        Raises
        ------
        wmrctl.registry.UnknownControllerError
            If it is not registered (the message names the registered ones).
        """
        spec = registry.get_controller(controller)
        return spec.section, spec.config

    def __reduce__(self):
        # One catalogue per process: a scenario sent to a worker follows the worker's registry.
        return (_registered, ())

    def __repr__(self) -> str:
        return "RegisteredControllers()"


def _registered() -> RegisteredControllers:
    return REGISTERED


#: The registered controllers' catalogue: the ``controllers`` of every scenario read here.
REGISTERED = RegisteredControllers()

#: Sections of a scenario file in file order, name -> spec: the scenario's own and every
#: registered controller's (a live view).
SECTIONS = Sections(REGISTERED)


def scenario_from_dict(data: Any, source: str = "<dict>") -> Scenario:
    """:func:`wmrctl.scenario.io.scenario_from_dict` with the registered controllers' sections."""
    return io.scenario_from_dict(data, source, controllers=REGISTERED)


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from TOML text, with the registered controllers' sections.

    Parameters
    ----------
    text : str
        TOML document.
    source : str
        Name used in error messages (normally the file name).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the text is not TOML or the scenario is invalid.
    """
    return io.parse_scenario(text, source, controllers=REGISTERED)


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load a scenario file, or the built-in paper scenario, with the registered controllers.

    Parameters
    ----------
    path : str or path-like, optional
        TOML file. When omitted, ``wmrctl/data/paper.toml`` (the paper's lemniscate scenario).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If the file cannot be read, is not TOML, or is invalid. The message names the file as
        given (``"paper.toml"`` for the built-in one).
    """
    return io.load_scenario(path, controllers=REGISTERED)
