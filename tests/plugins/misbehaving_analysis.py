"""Test plug-ins whose setup, initial state or linearisation hooks fail
(tests/analysis/test_studies_plugin_failures.py), loaded as ``--plugin`` loads them.

Each controller is Kanayama's law and simulates correctly at the scenario's own dt and initial
pose; one of its other functions fails where only the linearisation studies call it: the setup
at another dt (the studies' dt sweeps), the initial state at another pose (the studies'
operating point on the reference), the analytic linearisation and its notes.
"""

from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import AnalysisHooks, Command, Controller
from wmrctl.scenario import Section, key

#: The sample time at which the setup works (the test scenario's ``dt``).
DT = 0.01


@dataclass(frozen=True)
class Gains(Section):
    """Kanayama's gains."""

    kx: float = key(1.0, "1/s", "gain on e_x")
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    kth: float = key(3.0, "1/m", "gain on e_theta, times v_r")


def law(step):
    g, r, (ex, ey, eth) = step.gains, step.reference, np.moveaxis(step.error, -1, 0)
    v = r.v * np.cos(eth) + g["kx"] * ex
    w = r.w + r.v * (g["ky"] * ey + g["kth"] * np.sin(eth))
    return Command(v, w, {"u_fb": g["kx"] * ex})


def setup_at_dt(config, context):
    if abs(context.dt - DT) > 1e-12:
        raise RuntimeError(f"no table for dt = {context.dt}")  # the line a failure must name
    return None


def design_at_dt(config, context):
    if abs(context.dt - DT) > 1e-12:
        raise ValueError("gain design failed")  # a setup that cannot be built: bad input
    return None


def initial_state_at_start(q0, config):
    # Fine at the simulations' initial pose (the origin); fails elsewhere.
    if np.any(np.asarray(q0)[..., :2] != 0.0):
        raise KeyError("pose")  # the line a failure must name
    return np.zeros(np.shape(q0)[:-1] + (1,))


def hold(step, sent):
    return step.state.array


def linearization_raises(g, setup, v, w):
    raise TypeError("linearization is broken")  # the line a failure must name


COMMON = {"config": Gains, "law": law, "signals": ("u_fb",)}
CONTROLLERS = [
    Controller(name="setup_at_dt", setup=setup_at_dt, **COMMON),
    Controller(name="design_at_dt", setup=design_at_dt, **COMMON),
    Controller(
        name="state_at_start",
        states=("z0",),
        initial_state=initial_state_at_start,
        update=hold,
        **COMMON,
    ),  # fmt: skip
    Controller(
        name="lin_raises", analysis=AnalysisHooks(linearization=linearization_raises), **COMMON
    ),
]
