"""Block parameters: one flat, prefixed namespace built from a scenario and a controller.

python-control merges every block's ``params`` into one dictionary, so each key is prefixed by
its owner: ``plant_uncertainty``, ``limiter_v_max``/``limiter_w_max``, the actuator's
``actuator_tau_v``/``actuator_tau_w``/``actuator_rate_v``/``actuator_rate_w`` (with an
``[actuator]`` only), and each controller's
gains ``{prefix}_{gain}`` (``fuzzy_kv``, ``bs_kx``, ...; see
:attr:`wmrctl.controllers.Controller.param_names`). The python-control blocks and the
direct/batch loop read the same keys, so a parameter means the same thing everywhere; pass an
override to :func:`wmrctl.simulate` (``params={"fuzzy_kv": 2.0}``). Values may be arrays with a
leading run axis in batch simulations. A key that is neither common nor the controller's own is
an error (:func:`check_overrides`), never silently ignored.
"""

from __future__ import annotations

import numpy as np

from ..registry import get_controller

PLANT = ("plant_uncertainty",)
LIMITER = ("limiter_v_max", "limiter_w_max")
COMMON = PLANT + LIMITER
#: The actuator's parameters (time constants [s], rate limits [m/s^2, rad/s^2], inf for none):
#: present only in a loop with an ``[actuator]`` (kind other than "none"), so that the loops
#: without one have exactly the parameters they had.
ACTUATOR = ("actuator_tau_v", "actuator_tau_w", "actuator_rate_v", "actuator_rate_w")


class UnknownParameterError(ValueError):
    """A block-parameter override that the run's blocks do not have."""


def common_params(scenario) -> dict:
    """The plant's, the limiter's and (with one) the actuator's parameters of a scenario."""
    rb = scenario.robot
    out = {
        "plant_uncertainty": float(scenario.plant.uncertainty),
        "limiter_v_max": np.inf if rb.v_max is None else float(rb.v_max),
        "limiter_w_max": np.inf if rb.w_max is None else float(rb.w_max),
    }
    act = getattr(scenario, "actuator", None)
    if act is not None and act.kind != "none":
        tau = act.time_constant
        rate = (np.inf, np.inf) if act.rate_limit is None else act.rate_limit
        out.update(
            actuator_tau_v=float(tau[0]),
            actuator_tau_w=float(tau[1]),
            actuator_rate_v=float(rate[0]),
            actuator_rate_w=float(rate[1]),
        )
    return out


def scenario_params(scenario, controller) -> dict:
    """All block parameters of ``controller``'s loop on ``scenario``, as the flat dictionary."""
    spec = get_controller(controller)
    out = common_params(scenario)
    out.update(spec.params(scenario.controller_config(spec)))
    return out


def check_overrides(params, spec, known) -> dict:
    """``params`` if every key is in ``known``, else one line naming the bad keys.

    Raises
    ------
    UnknownParameterError
        For a key of another controller or of no block at all.
    """
    params = dict(params or {})
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise UnknownParameterError(
            f"unknown block parameter(s) for controller {spec.name!r}: {', '.join(unknown)} "
            f"(its parameters: {', '.join(known)})"
        )
    return params


def block_params(scenario, controller, overrides=None) -> dict:
    """The flat block parameters of ``controller`` on ``scenario`` with ``overrides`` applied.

    :func:`scenario_params`, then the overrides, each checked by :func:`check_overrides` (one
    line naming an unknown key). The one place where a run's parameters are merged
    (:func:`wmrctl.controllers.binding.bind` and the analyses that need only the gains).
    """
    spec = get_controller(controller)
    merged = scenario_params(scenario, spec)
    merged.update(check_overrides(overrides, spec, merged))
    return merged


def pick(params: dict, keys) -> dict:
    """The subset of ``params`` that one block owns."""
    return {k: params[k] for k in keys}
