"""A test plug-in, loaded through the public path (`wmrctl.registry.load_plugin`, as `--plugin`).

Kanayama's law plus a clamped integral of the cross-track error: a controller with a state, a
logged signal, an array-valued gain with components and a structural (per_run=False) key, so
that the conformance suite exercises every part of the interface on a controller wmrctl does not
ship. Its update returns the state as a mapping of the state names (the other accepted form).
"""

from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import (
    AnalysisHooks,
    Command,
    Controller,
    Linearization,
    Presentation,
    Tunable,
)
from wmrctl.scenario import Pair, Section, key


@dataclass(frozen=True)
class IntegratingConfig(Section):
    """Kanayama's law plus k_i ∫e_y, clamped at ±limit."""

    k: Pair = key((1.0, 3.0), "1/s, 1/m", "gains [k_x, k_theta]", components=("x", "theta"))
    ky: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    ki: float = key(0.5, "1/(m^2 s)", "gain on the integral of e_y, times v_r")
    limit: float = key(0.2, "m*s", "clamp of the integral", per_run=False)


def law(step):
    g, v_r = step.gains, step.reference.v
    integral = step.state["int_e_y"]
    v = v_r * np.cos(step.e_theta) + g["k_x"] * step.e_x
    w = step.reference.w + v_r * (
        g["ky"] * step.e_y + g["k_theta"] * np.sin(step.e_theta) + g["ki"] * integral
    )
    return Command(v, w, {"int_e_y_log": integral + 0.0 * step.e_x})


def update(step, sent):
    dt, limit = step.setup
    return {"int_e_y": np.clip(step.state["int_e_y"] + dt * step.e_y, -limit, limit)}


def linearization(g, s, v_ref, w_ref):
    v_ref = np.asarray(v_ref, dtype=float)
    shape = np.broadcast_shapes(v_ref.shape, np.shape(w_ref))
    dt = s[0]
    D = np.zeros(shape + (2, 3))
    D[..., 0, 0] = g["k_x"]
    D[..., 1, 1] = v_ref * g["ky"]
    D[..., 1, 2] = v_ref * g["k_theta"]
    H = np.zeros(shape + (2, 1))
    H[..., 1, 0] = v_ref * g["ki"]
    F = np.ones(shape + (1, 1))
    G = np.zeros(shape + (1, 3))
    G[..., 0, 1] = dt
    G_c = np.zeros(shape + (1, 3))
    G_c[..., 0, 1] = 1.0
    return Linearization(D, H, F, G, ("int_e_y",), np.zeros(shape + (1, 1)), G_c)


CONTROLLER = Controller(
    name="integrating_test",
    config=IntegratingConfig,
    law=law,
    update=update,
    setup=lambda config, context: (context.dt, config.limit),
    states=("int_e_y",),
    signals=("int_e_y_log",),
    prefix="itest",
    tunables=(
        Tunable("kx", "k", 0.05, 20.0, True, "along-track gain", index=0),
        Tunable("ky", "ky", 0.1, 200.0, True, "cross-track gain"),
        Tunable("ki", "ki", 0.0, 5.0, False, "integral gain"),
    ),
    presentation=Presentation(label="test: Kanayama + integral of e_y"),
    analysis=AnalysisHooks(linearization=linearization),
)
