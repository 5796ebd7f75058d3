"""wmrctl: trajectory-tracking controllers of differential-drive robots as python-control blocks.

The public API::

    import wmrctl
    scenario = wmrctl.load_scenario()                 # the built-in paper scenario
    loop = wmrctl.closed_loop(scenario, "fuzzy")      # control.InterconnectedSystem of Fig. 3
    result = wmrctl.simulate(scenario, "backstepping")
    result.timeseries, result.metrics
"""

from .diagram import CONTROLLERS, closed_loop, initial_state
from .scenario import Scenario, ScenarioError, load_scenario, parse_scenario, scenario_to_toml
from .simulate import SimulationResult, metrics_table, simulate

__version__ = "0.1.0"

__all__ = [
    "CONTROLLERS",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "closed_loop",
    "initial_state",
    "load_scenario",
    "metrics_table",
    "parse_scenario",
    "scenario_to_toml",
    "simulate",
]
