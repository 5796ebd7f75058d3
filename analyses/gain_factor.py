"""A common gain factor for every registered controller, as a plug-in (used by stability_map.py).

``wmrctl linearize`` sweeps a common factor g on the *linearised* controller output,
δu = g (D δe + H ζ) (:func:`wmrctl.analysis.linearize.sampled_closed_loop`, ``gain_scale``). No
scenario key does that in a simulation, and scaling each controller's tunables is not the same
thing: the paper controller's input scales and pure pursuit's look-ahead divide its gain, and
LQR's weights act through a Riccati equation. This plug-in gives every controller registered
when it is loaded a twin ``gf_<name>`` whose command is the original one with its feedback part
scaled by ``gain_factor`` (a per-run gain of its section, so a sweep varies it within a batch)::

    u = u_r + g (u_law − u_r),   u_r = (v_r, w_r),

where u_r is the command of perfect tracking of the nominal loop, the operating point of every
wmrctl linearisation. About that point δu = g δu_law, exactly the factor of ``wmrctl linearize``;
away from it the twin is the original law with its correction scaled. The state update sees the
command actually sent (as for every controller), the setup and gains are the original's (the
section ``[gf_<name>]`` is ``[<name>]`` plus ``gain_factor``). The analytic linearisation, when
the original has one, is scaled the same way (D and H times g); without one the numeric
linearisation of the twin's law is used. Generic: no controller is named here.

Load it with ``wmrctl.registry.load_plugin(path)`` (so that worker processes load it again by
path) and copy a scenario's gains into the twins' sections with :func:`with_twins`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from wmrctl.controllers.signals import Command
from wmrctl.controllers.spec import Controller
from wmrctl.registry import controllers
from wmrctl.scenario import with_overrides
from wmrctl.scenario.schema import gt, key

#: Prefix of a twin's name, section and block parameters.
PREFIX = "gf_"

#: The section key of the factor.
KEY = "gain_factor"


def twin_name(controller: str) -> str:
    """The name of the twin of a registered controller."""
    return PREFIX + controller


def _config(base):
    name = f"GainFactor{base.__name__}"
    cls = dataclasses.make_dataclass(
        name,
        [
            (
                KEY,
                float,
                key(1.0, "", "common factor g on the feedback: u = u_r + g (u - u_r)", gt(0)),
            )
        ],  # fmt: skip
        bases=(base,),
        frozen=True,
    )
    cls.__module__ = __name__
    cls.__qualname__ = name
    cls.__doc__ = f"{base.__doc__ or base.__name__} Times a common feedback factor g."
    # Pickled by reference (worker processes): the class must be an attribute of this module.
    globals()[name] = cls
    return cls


def _law(law):
    def scaled(step):
        v, w, logged = law(step)
        f, r = step.gains[KEY], step.reference
        return Command(r.v + f * (v - r.v), r.w + f * (w - r.w), logged)

    return scaled


def _linearization(lin):
    if lin is None:
        return None

    def scaled(g, s, v_ref, w_ref):
        m = lin(g, s, v_ref, w_ref)
        f = np.asarray(g[KEY], dtype=float)
        return dataclasses.replace(m, D=f * np.asarray(m.D), H=f * np.asarray(m.H))

    return scaled


def twin(spec: Controller) -> Controller:
    """The controller ``spec`` with its feedback scaled by the per-run gain ``gain_factor``."""
    return Controller(
        name=twin_name(spec.name),
        config=_config(spec.config),
        # The law and update in the v2 signatures (a v1 plug-in's through its adapter).
        law=_law(spec._law_v2),
        states=spec.states,
        initial_state=spec.initial_state,
        update=spec._update_v2,
        setup=spec.setup,
        signals=spec.signals,
        diagnostics=spec.diagnostics,
        tunables=spec.tunables,
        section=PREFIX + spec.section,
        prefix=PREFIX + spec.prefix,
        version=spec.version,
        presentation=dataclasses.replace(
            spec.presentation, label=f"{spec.label} (× g)", style=dict(spec.style)
        ),
        analysis=dataclasses.replace(
            spec.analysis, linearization=_linearization(spec.analysis.linearization), notes=None
        ),
    )


def with_twins(scenario, names=None):
    """``scenario`` with each twin's section holding the original's values (gain factor 1)."""
    overrides = {}
    for spec in controllers():
        if spec.name.startswith(PREFIX) or (names is not None and spec.name not in names):
            continue
        section = getattr(scenario, spec.section)
        for f in dataclasses.fields(section):
            overrides[f"{PREFIX}{spec.section}.{f.name}"] = getattr(section, f.name)
    return with_overrides(scenario, overrides, source="gain_factor") if overrides else scenario


# The twins of every controller registered now (wmrctl's own and plug-ins loaded before), each
# a top-level name of this module: the registry's plug-in loader registers those.
for _spec in [c for c in controllers() if not c.name.startswith(PREFIX)]:
    globals()[twin_name(_spec.name).upper()] = twin(_spec)
