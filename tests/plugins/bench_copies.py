"""Test plug-ins of the bench's known-answer cases (tests/bench/test_bench.py), as ``--plugin``.

* ``bs_copy``: Kanayama's backstepping law (wmrctl's own function) under another name, section
  and prefix, with the same defaults and tunables: tuned and scored by the same procedure it
  must come out exactly as ``backstepping`` does.
* ``bs_half``: the same law with every default gain halved (k_x = 0.5 1/s, k_y = 5 1/m²,
  k_θ = 1.5 1/m): untuned (``--no-tune``) it converges more slowly from a large initial
  offset, so it must lose to ``backstepping`` there.
"""

from dataclasses import dataclass

from wmrctl.controllers import Command, Controller, Presentation, Tunable
from wmrctl.controllers.backstepping import backstepping
from wmrctl.scenario import Section, key


@dataclass(frozen=True)
class BsCopyConfig(Section):
    """Kanayama's law, a copy: v = v_r cos e_th + kx e_x, w = w_r + v_r (ky e_y + kt sin e_th)."""

    kx: float = key(1.0, "1/s", "gain on e_x")
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    ktheta: float = key(3.0, "1/m", "gain on sin e_theta, times v_r")


@dataclass(frozen=True)
class BsHalfConfig(Section):
    """Kanayama's law with half the default gains."""

    kx: float = key(0.5, "1/s", "gain on e_x")
    ky: float = key(5.0, "1/m^2", "gain on e_y, times v_r")
    ktheta: float = key(1.5, "1/m", "gain on sin e_theta, times v_r")


def law(step):
    g, r = step.gains, step.reference
    return Command(*backstepping(step.error, r.v, r.w, g["kx"], g["ky"], g["ktheta"]))


TUNABLES = (
    Tunable("kx", "kx", 0.05, 20.0, True, "k_x: along-track gain"),
    Tunable("ky", "ky", 0.1, 200.0, True, "k_y: cross-track gain, times v_r"),
    Tunable("ktheta", "ktheta", 0.05, 50.0, True, "k_theta: heading gain, times v_r"),
)

COPY = Controller(
    name="bs_copy", config=BsCopyConfig, law=law, prefix="bscopy", tunables=TUNABLES,
    presentation=Presentation(label="backstepping (copy)"),
)  # fmt: skip
HALF = Controller(
    name="bs_half", config=BsHalfConfig, law=law, prefix="bshalf", tunables=TUNABLES,
    presentation=Presentation(label="backstepping, half gains"),
)  # fmt: skip
