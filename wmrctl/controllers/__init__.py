"""Tracking controllers as plug-ins: the interface, the one control step and the built-ins.

Importing this package imports only NumPy and the scenario schema (no python-control, no
matplotlib). The built-in controllers are registered on first use of the registry
(:mod:`wmrctl.registry`).
"""

from ..registry import (
    PluginError,
    UnknownControllerError,
    controller_names,
    controllers,
    default_controllers,
    get_controller,
    load_plugin,
    paper_roles,
    register_controller,
    unregister_controller,
)
from .compiledlaw import CompiledLaw
from .signals import Command, State, Step
from .spec import AnalysisHooks, Context, Controller, Linearization, Presentation, Tunable
from .step import StepResult, control_step, saturate

__all__ = [
    "AnalysisHooks",
    "Command",
    "CompiledLaw",
    "Context",
    "Controller",
    "Linearization",
    "PluginError",
    "Presentation",
    "State",
    "Step",
    "StepResult",
    "Tunable",
    "UnknownControllerError",
    "control_step",
    "controller_names",
    "default_controllers",
    "paper_roles",
    "controllers",
    "get_controller",
    "load_plugin",
    "register_controller",
    "saturate",
    "unregister_controller",
]
