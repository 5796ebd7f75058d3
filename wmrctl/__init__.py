"""wmrctl: trajectory-tracking controllers of differential-drive robots as python-control blocks.

The public API::

    import wmrctl
    scenario = wmrctl.load_scenario()                 # the built-in paper scenario
    loop = wmrctl.closed_loop(scenario, "fuzzy")      # control.InterconnectedSystem of Fig. 3
    result = wmrctl.simulate(scenario, "backstepping")
    result.timeseries, result.metrics
    ctrl = wmrctl.stepped_controller(scenario, "fuzzy")  # for a real loop: ctrl.step(t, pose)
    wmrctl.controller_names()                         # every registered controller
    wmrctl.register_controller(wmrctl.Controller(...))  # add your own (see examples/)

Every name is imported on first use (PEP 562), so that ``import wmrctl`` and the command line's
``--help`` do not pay for python-control, SciPy's signal package or matplotlib: the NumPy core,
the scenario and the controllers never need them, and only the names that build or run
python-control systems import it.
"""

from __future__ import annotations

import importlib

from ._version import __version__  # noqa: F401  (wmrctl.__version__)

# public name -> module that defines it (relative to this package)
_EXPORTS = {
    # scenario files (NumPy only)
    "Scenario": ".scenario",
    "ScenarioError": ".scenario",
    "load_scenario": ".controllers.scenarios",
    "parse_scenario": ".controllers.scenarios",
    "scenario_to_toml": ".scenario",
    "with_overrides": ".scenario",
    # the controller interface and the registry (NumPy only)
    "Controller": ".controllers.spec",
    "CompiledLaw": ".controllers.compiledlaw",
    "Linearization": ".controllers.spec",
    "Tunable": ".controllers.spec",
    "PluginError": ".controller_errors",
    "UnknownControllerError": ".controller_errors",
    "UserCodeError": ".controller_errors",
    "controller_names": ".registry",
    "default_controllers": ".registry",
    "get_controller": ".registry",
    "load_plugin": ".registry",
    "register_controller": ".registry",
    "unregister_controller": ".registry",
    # running and building loops (these import python-control)
    "SimulationResult": ".engines.simulate",
    "metrics_table": ".engines.simulate",
    "simulate": ".engines.simulate",
    "controller": ".engines.stepper",
    "stepped_controller": ".engines.stepper",
    "closed_loop": ".systems.diagram",
    "initial_state": ".systems.diagram",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'wmrctl' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    # Cache it: later look-ups are plain attribute reads. No public name is also the name of a
    # subpackage (``wmrctl.controllers`` vs ``wmrctl.controller``), so a later import of a
    # submodule cannot shadow a function bound here.
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
