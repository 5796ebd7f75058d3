"""Test plug-ins that misbehave (tests/controllers/test_plugin_failures.py), loaded as --plugin.

Each controller is Kanayama's law, correct at the first sample (so that it passes the first-use
check of the contract) and misbehaving in its own way from ``t >= LATE`` on; the ``mixes_runs``,
``writes_*`` and ``math_cos`` controllers misbehave from the start (the first-use check must
catch them). ``tests/controllers/test_plugin_failures.py`` unregisters them after each test.
"""

import math
import sys
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import Controller
from wmrctl.scenario import Section, key

#: Sample time [s] from which the "late" controllers misbehave.
LATE = 0.2


@dataclass(frozen=True)
class Gains(Section):
    """Kanayama's gains."""

    kx: float = key(1.0, "1/s", "gain on e_x")
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    kth: float = key(3.0, "1/m", "gain on e_theta, times v_r")


def kanayama(e, r, g):
    ex, ey, eth = e[..., 0], e[..., 1], e[..., 2]
    v = r[3] * np.cos(eth) + g["kx"] * ex
    w = r[4] + r[3] * (g["ky"] * ey + g["kth"] * np.sin(eth))
    return v, w, {"u_fb": g["kx"] * ex}


def _late(misbehave):
    def law(t, e, r, q, z, g, s):
        out = kanayama(e, r, g)
        return misbehave(out, e) if t >= LATE else out

    return law


def _raises(out, e):
    return 1.0 / 0.0  # the line a failure must name


def _drops(out, e):
    return out[0], out[1], {}


def _exits(out, e):
    sys.exit(0)


def _interrupts(out, e):
    raise KeyboardInterrupt


LATE_LAWS = {
    "raises_late": _raises,
    "string_late": lambda out, e: ("fast", out[1], out[2]),
    "none_late": lambda out, e: None,
    "shape_late": lambda out, e: (np.zeros(4), out[1], out[2]),
    "drops_late": _drops,
    "complex_late": lambda out, e: (out[0] + 1j, out[1], out[2]),
    "exits_late": _exits,
    "interrupts_late": _interrupts,
}


def mixes_runs(t, e, r, q, z, g, s):
    # Run 0's gain for every run.
    return kanayama(e, r, {k: np.ravel(v)[0] for k, v in g.items()})


def writes_g(t, e, r, q, z, g, s):
    g["kx"][...] = 2.0
    return kanayama(e, r, g)


def writes_e(t, e, r, q, z, g, s):
    e[..., 0] *= 0.5
    return kanayama(e, r, g)


def math_cos(t, e, r, q, z, g, s):
    v, w, logged = kanayama(e, r, g)
    return r[3] * math.cos(e[..., 2]) + g["kx"] * e[..., 0], w, logged


_LAWS = {name: _late(fn) for name, fn in LATE_LAWS.items()}
_LAWS.update(mixes_runs=mixes_runs, writes_g=writes_g, writes_e=writes_e, math_cos=math_cos)

CONTROLLERS = [
    Controller(name=name, label=name, config=Gains, law=law, signals=("u_fb",))
    for name, law in _LAWS.items()
]
