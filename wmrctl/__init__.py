"""wmrctl: trajectory-tracking controllers of differential-drive robots as python-control blocks.

The public API::

    import wmrctl
    scenario = wmrctl.load_scenario()                 # the built-in paper scenario
    loop = wmrctl.closed_loop(scenario, "fuzzy")      # control.InterconnectedSystem of Fig. 3
    result = wmrctl.simulate(scenario, "backstepping")
    result.timeseries, result.metrics
    ctrl = wmrctl.controller(scenario, "fuzzy")       # for a real loop: ctrl.step(t, pose)

Names are imported on first use (PEP 562), so that ``wmrctl scenario`` and error messages do
not pay for importing python-control and matplotlib.
"""

from importlib import import_module

__version__ = "0.1.0"

# public name -> module that defines it
_EXPORTS = {
    "CONTROLLERS": "diagram",
    "closed_loop": "diagram",
    "controller": "stepper",
    "initial_state": "diagram",
    "Scenario": "scenario",
    "ScenarioError": "scenario",
    "load_scenario": "scenario",
    "parse_scenario": "scenario",
    "scenario_to_toml": "scenario",
    "with_overrides": "scenario",
    "SimulationResult": "simulate",
    "metrics_table": "simulate",
    "simulate": "simulate",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'wmrctl' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
