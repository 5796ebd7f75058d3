"""One binding of (scenario, controller, block-parameter overrides): everything a run needs.

Every engine and analysis that runs a controller on a scenario needs the same things: the
controller's spec and its section of the scenario, the flat block parameters (the plant's, the
limiter's and the controller's gains, overrides checked), the gains the law reads, the setup,
the reference, dt, the duration and the ``[robot]`` limits. :func:`bind` builds them once, in
that order, and the engines (:mod:`wmrctl.engines.direct`, :mod:`wmrctl.engines.stepper`, the
python-control diagram of :mod:`wmrctl.systems.diagram`) take them from the one
:class:`Binding`: the reference is built once per run and the sequence is written once.
"""

from __future__ import annotations

import types
from dataclasses import dataclass, replace

import numpy as np

from ..core.trajectory import make_reference
from ..registry import get_controller
from . import params as P
from .guarded import read_only_gains

__all__ = ["Binding", "bind"]


@dataclass(frozen=True, eq=False)
class Binding:
    """A controller bound to a scenario: what a run of that loop needs, built once.

    Build it with :func:`bind`.

    Attributes
    ----------
    scenario : wmrctl.scenario.Scenario
        The scenario bound.
    spec : wmrctl.controllers.Controller
        The registered controller.
    config : object
        The controller's section of the scenario (``scenario.controller_config(spec)``).
    params : mapping of str -> float or numpy.ndarray
        The flat block parameters (:mod:`wmrctl.controllers.params`: ``plant_uncertainty``,
        ``limiter_v_max`` [m/s], ``limiter_w_max`` [rad/s], the controller's
        ``{prefix}_{gain}``), overrides applied; read-only. A value may be an array of shape
        (R,) for R runs of a batch.
    overrides : dict
        The overrides given, checked (every key is one of ``params``).
    gains : mapping of str -> float or numpy.ndarray
        The gains ``g`` the law reads (:meth:`~wmrctl.controllers.spec.Controller.gains` of
        ``params``), read-only.
    setup : object
        The controller's setup (:meth:`~wmrctl.controllers.spec.Controller.make_setup` on
        ``reference``).
    reference : wmrctl.core.trajectory.Reference
        The scenario's reference over its duration.
    dt : float
        Sample time [s].
    duration : float
        Simulated time [s].
    v_max : float or numpy.ndarray
        Linear-velocity limit [m/s] of ``params`` (``inf``: none).
    w_max : float or numpy.ndarray
        Angular-velocity limit [rad/s] of ``params`` (``inf``: none).
    """

    scenario: object
    spec: object
    config: object
    params: types.MappingProxyType
    overrides: dict
    gains: types.MappingProxyType
    setup: object
    reference: object
    dt: float
    duration: float

    @property
    def v_max(self):
        """Linear-velocity limit [m/s] (``limiter_v_max``)."""
        return self.params["limiter_v_max"]

    @property
    def w_max(self):
        """Angular-velocity limit [rad/s] (``limiter_w_max``)."""
        return self.params["limiter_w_max"]

    @property
    def name(self) -> str:
        """The controller's registered name."""
        return self.spec.name

    def as_arrays(self) -> Binding:
        """The same binding with every block parameter (and so every gain) a float array.

        The batch loop broadcasts parameters over a leading run axis; a scalar becomes a 0-d
        array. The setup and the reference are shared, not rebuilt.
        """
        p = {k: np.asarray(v, dtype=float) for k, v in self.params.items()}
        return replace(
            self,
            params=types.MappingProxyType(p),
            gains=read_only_gains(self.spec.gains(p)),
        )


def bind(scenario, controller, params=None, *, reference=None) -> Binding:
    """Bind ``controller`` to ``scenario`` with block-parameter overrides ``params``.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controller : str or wmrctl.controllers.Controller
        A registered controller (:func:`wmrctl.controller_names`).
    params : dict, optional
        Block-parameter overrides (:mod:`wmrctl.controllers.params`, e.g. ``{"fuzzy_kv": 2.0}``);
        values may be arrays of shape (R,) for R runs.
    reference : wmrctl.core.trajectory.Reference, optional
        The scenario's reference when the caller has already built it (it must be
        ``make_reference(scenario.reference, scenario.simulation.duration)``); built here
        otherwise.

    Returns
    -------
    Binding

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For a name that is not registered.
    wmrctl.controllers.params.UnknownParameterError
        For an override that is neither a common block parameter nor the controller's, in one
        line naming it.
    wmrctl.registry.PluginError
        When the controller's setup fails for these settings (one line).
    """
    spec = get_controller(controller)
    sim = scenario.simulation
    merged = P.block_params(scenario, spec, params)
    overrides = {k: merged[k] for k in (params or {})}
    if reference is None:
        reference = make_reference(scenario.reference, sim.duration)
    setup = spec.make_setup(scenario, reference)
    return Binding(
        scenario=scenario,
        spec=spec,
        config=scenario.controller_config(spec),
        params=types.MappingProxyType(merged),
        overrides=overrides,
        gains=read_only_gains(spec.gains(merged)),
        setup=setup,
        reference=reference,
        dt=float(sim.dt),
        duration=float(sim.duration),
    )
