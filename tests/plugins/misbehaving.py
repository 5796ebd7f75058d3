"""Test plug-ins that misbehave (tests/controllers/test_plugin_failures.py), loaded as --plugin.

Each controller is Kanayama's law, correct at the first sample (so that it passes the first-use
check of the contract) and misbehaving in its own way from ``t >= LATE`` on; the ``mixes_runs``,
``writes_*``, ``math_cos`` and ``pose_as_error`` controllers misbehave from the start (the
first-use check must catch them). ``tests/controllers/test_plugin_failures.py`` unregisters
them after each test.
"""

import math
import sys
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import Command, Controller
from wmrctl.scenario import Section, key

#: Sample time [s] from which the "late" controllers misbehave.
LATE = 0.2


@dataclass(frozen=True)
class Gains(Section):
    """Kanayama's gains."""

    kx: float = key(1.0, "1/s", "gain on e_x")
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    kth: float = key(3.0, "1/m", "gain on e_theta, times v_r")


def kanayama(step, g=None):
    g, r, e = step.gains if g is None else g, step.reference, step.error
    ex, ey, eth = e[..., 0], e[..., 1], e[..., 2]
    v = r.v * np.cos(eth) + g["kx"] * ex
    w = r.w + r.v * (g["ky"] * ey + g["kth"] * np.sin(eth))
    return Command(v, w, {"u_fb": g["kx"] * ex})


def _late(misbehave):
    def law(step):
        out = kanayama(step)
        return misbehave(out, step.error) if step.t >= LATE else out

    return law


def _raises(out, e):
    return 1.0 / 0.0  # the line a failure must name


def _drops(out, e):
    return Command(out.v, out.w, {})


def _exits(out, e):
    sys.exit(0)


def _interrupts(out, e):
    raise KeyboardInterrupt


LATE_LAWS = {
    "raises_late": _raises,
    "string_late": lambda out, e: Command("fast", out.w, out.logged),
    "none_late": lambda out, e: None,
    "shape_late": lambda out, e: Command(np.zeros(4), out.w, out.logged),
    "drops_late": _drops,
    "complex_late": lambda out, e: Command(out.v + 1j, out.w, out.logged),
    "exits_late": _exits,
    "interrupts_late": _interrupts,
}


def mixes_runs(step):
    # Run 0's gain for every run.
    return kanayama(step, {k: np.ravel(v)[0] for k, v in step.gains.items()})


def writes_g(step):
    step.gains["kx"][...] = 2.0
    return kanayama(step)


def writes_e(step):
    step.error[..., 0] *= 0.5
    return kanayama(step)


def math_cos(step):
    v, w, logged = kanayama(step)
    return Command(
        step.reference.v * math.cos(step.e_theta) + step.gains["kx"] * step.e_x, w, logged
    )


def pose_as_error(step):
    # The mistake the first-use check's shift of the world frame catches: the pose read where
    # the error is meant (v1's e and q swapped), a law that is right only at the origin.
    r, g, q = step.reference, step.gains, step.pose
    ex, ey, eth = q[..., 0], q[..., 1], q[..., 2]
    v = r.v * np.cos(eth) + g["kx"] * ex
    w = r.w + r.v * (g["ky"] * ey + g["kth"] * np.sin(eth))
    return Command(v, w, {"u_fb": g["kx"] * ex})


_LAWS = {name: _late(fn) for name, fn in LATE_LAWS.items()}
_LAWS.update(mixes_runs=mixes_runs, writes_g=writes_g, writes_e=writes_e, math_cos=math_cos)
_LAWS.update(pose_as_error=pose_as_error)

CONTROLLERS = [
    Controller(name=name, config=Gains, law=law, signals=("u_fb",)) for name, law in _LAWS.items()
]
