"""Test plug-in of bench v2's bound flag (tests/bench/test_bench_v2.py), as ``--plugin``.

``bs_pinned``: Kanayama's backstepping law whose along-track gain may only be searched in
k_x in [0.05, 0.2] 1/s (tuned backstepping ends at k_x = 1.0 ± 0.05 on the tiny suites, from
any seed): the objective pulls k_x up against its upper bound, so a tuning must end there and
the bench must flag it.
"""

from dataclasses import dataclass

from wmrctl.controllers import Command, Controller, Presentation, Tunable
from wmrctl.controllers.backstepping import backstepping
from wmrctl.scenario import Section, key


@dataclass(frozen=True)
class BsPinnedConfig(Section):
    """Kanayama's law: v = v_r cos e_th + kx e_x, w = w_r + v_r (ky e_y + kt sin e_th)."""

    kx: float = key(0.2, "1/s", "gain on e_x")
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    ktheta: float = key(3.0, "1/m", "gain on sin e_theta, times v_r")


def law(step):
    g, r = step.gains, step.reference
    return Command(*backstepping(step.error, r.v, r.w, g["kx"], g["ky"], g["ktheta"]))


PINNED = Controller(
    name="bs_pinned", config=BsPinnedConfig, law=law, prefix="bspinned",
    tunables=(
        Tunable("kx", "kx", 0.05, 0.2, True, "k_x: along-track gain, bounded far too low"),
        Tunable("ky", "ky", 0.1, 200.0, True, "k_y: cross-track gain, times v_r"),
        Tunable("ktheta", "ktheta", 0.05, 50.0, True, "k_theta: heading gain, times v_r"),
    ),
    presentation=Presentation(label="backstepping, k_y pinned"),
)  # fmt: skip
