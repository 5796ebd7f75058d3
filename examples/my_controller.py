"""Add your own controller: a complete wmrctl plug-in in one file.

This file defines Samson's nonlinear time-varying tracking law (C. Samson, "Time-varying
feedback stabilization of car-like wheeled mobile robots", IJRR 12(1), 1993; the form of
Klančar et al., *Wheeled Mobile Robotics*, 2017, eq. 3.42)::

    v = v_r cos e_θ + k1 e_x
    w = w_r + k2 v_r sinc(e_θ) e_y + k3 e_θ,        sinc(a) = sin(a) / a,

and a low-pass filter on the command it sends (time constant ``tau``), to show a controller with
a discrete state. Use it from the command line with ``--plugin``::

    wmrctl --plugin examples/my_controller.py compare --controllers fuzzy,samson --out out/mine
    wmrctl --plugin examples/my_controller.py montecarlo --controllers samson --out out/mc
    wmrctl --plugin examples/my_controller.py tune --controller samson --budget 40 --out out/tune
    wmrctl --plugin examples/my_controller.py report --out out/report

or from Python: ``import wmrctl; wmrctl.load_plugin("examples/my_controller.py")``, then any
function that takes a controller name takes ``"samson"``. A package of yours can register it
through an entry point instead (``[project.entry-points."wmrctl.controllers"]
samson = "my_package.my_controller:CONTROLLER"``).

What a controller gives wmrctl (see ``wmrctl.controllers.spec``): its gains as a scenario section
(here ``[samson]`` with keys ``k1, k2, k3, tau``; block parameters ``samson_k1``, ...), its law and
state update as NumPy functions that broadcast over a leading run axis, its tunable parameters,
and optionally its linearisation about zero error. The whole guide: docs/adding-a-controller.md.
"""

import math
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import (
    Command,
    CompiledLaw,
    Controller,
    Linearization,
    Presentation,
    Tunable,
)
from wmrctl.scenario import Section, ge, key


@dataclass(frozen=True)
class SamsonConfig(Section):
    """Samson's time-varying law with a first-order filter on the command."""

    # Each key bounds its own domain (wmrctl.scenario.gt, ge, le, between): a scenario with a
    # negative gain or time constant is refused in one line naming the key.
    k1: float = key(1.0, "1/s", "gain on e_x", ge(0))
    k2: float = key(10.0, "1/m^2", "gain on e_y, times v_r sinc(e_theta)", ge(0))
    k3: float = key(3.0, "1/s", "gain on e_theta", ge(0))
    # tau >= 0: alpha = dt / (tau + dt) is then in (0, 1] (tau = -dt would divide by zero).
    tau: float = key(0.0, "s", "time constant of the command filter (0: none)", ge(0))


def _sinc(a):
    # sin(a)/a, 1 at a = 0, without dividing by zero.
    safe = np.where(a == 0.0, 1.0, a)
    return np.where(a == 0.0, 1.0, np.sin(safe) / safe)


def law(step):
    """The filtered command: ``u_f + alpha (u_law - u_f)`` with ``alpha = dt / (tau + dt)``."""
    g, r = step.gains, step.reference
    v_law = r.v * np.cos(step.e_theta) + g["k1"] * step.e_x
    w_law = r.w + g["k2"] * r.v * _sinc(step.e_theta) * step.e_y + g["k3"] * step.e_theta
    alpha = step.dt / (g["tau"] + step.dt)
    v_prev, w_prev = step.state["v_prev"], step.state["w_prev"]
    started = step.state["started"] > 0  # False before the first sample: no filter memory yet
    v = np.where(started, v_prev + alpha * (v_law - v_prev), v_law)
    w = np.where(started, w_prev + alpha * (w_law - w_prev), w_law)
    return Command(v, w, {"v_law": v_law, "w_law": w_law})


def update(step, sent):
    """Remember the command sent (after the actuator limits) as the filter's state."""
    return {"v_prev": sent.v, "w_prev": sent.w, "started": 1.0}


# The same law and update in the form numba compiles (optional: used by the compiled direct loop
# where numba is installed, `pip install "wmrctl[fast]"`; every other engine runs the NumPy
# functions above). Scalars in, scalars out: z is the state (v_prev, w_prev, started), p the
# gains named in `params` below, out the logged signals (v_law, w_law), all in their order.
def compiled_step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):
    """:func:`law` at one sample, for one run."""
    k1, k2, k3, tau = p[0], p[1], p[2], p[3]
    sinc = 1.0 if e_theta == 0.0 else math.sin(e_theta) / e_theta
    v_law = v_ref * math.cos(e_theta) + k1 * e_x
    w_law = w_ref + k2 * v_ref * sinc * e_y + k3 * e_theta
    out[0], out[1] = v_law, w_law
    if z[2] > 0.0:
        alpha = dt / (tau + dt)
        return z[0] + alpha * (v_law - z[0]), z[1] + alpha * (w_law - z[1])
    return v_law, w_law


def compiled_update(t, dt, x, y, theta, e_x, e_y, e_theta, v, w, z, p, out):
    """:func:`update`, in place on the state ``z``."""
    z[0], z[1], z[2] = v, w, 1.0


def linearization(g, s, v_ref, w_ref):
    """Without the filter (tau = 0): ``δu = [[k1, 0, 0], [0, k2 v_r, k3]] δe``."""
    v_ref = np.asarray(v_ref, dtype=float)
    shape = np.broadcast_shapes(v_ref.shape, np.shape(w_ref))
    D = np.zeros(shape + (2, 3))
    D[..., 0, 0] = g["k1"]
    D[..., 1, 1] = g["k2"] * v_ref
    D[..., 1, 2] = g["k3"]
    return Linearization.static(D)


CONTROLLER = Controller(
    name="samson",
    config=SamsonConfig,
    law=law,
    update=update,
    states=("v_prev", "w_prev", "started"),
    signals=("v_law", "w_law"),
    tunables=(
        Tunable("k1", "k1", 0.05, 20.0, True, "along-track gain"),
        Tunable("k2", "k2", 0.1, 200.0, True, "cross-track gain"),
        Tunable("k3", "k3", 0.05, 50.0, True, "heading gain"),
    ),
    presentation=Presentation(
        label="Samson (filtered)",
        style={"color": "tab:olive", "linestyle": "--", "linewidth": 1.5},
        citation="Samson, IJRR 12(1), 1993; Klancar et al., Wheeled Mobile Robotics, 2017",
    ),
    # The analytic linearisation holds for tau = 0 only; with a filter, leave `analysis` out and
    # let wmrctl linearise the python-control blocks numerically.
    compiled=CompiledLaw(
        step=compiled_step, update=compiled_update, params=("k1", "k2", "k3", "tau")
    ),
)
