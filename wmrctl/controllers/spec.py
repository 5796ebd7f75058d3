"""The controller interface: one :class:`Controller` object describes a tracking law completely.

A controller written against this interface works in every engine (python-control blocks, the
direct loop, the batch engine, the step API, the MuJoCo loop), every command and every analysis,
with no other edit. It gives:

* ``name``, ``label`` (legends and tables) and ``style`` (matplotlib keyword arguments);
* ``config``: its gains as a scenario section, a frozen dataclass deriving from
  :class:`wmrctl.scenario.Section` whose fields are made with :func:`wmrctl.scenario.key` (unit,
  description, bounds). From it follow its TOML section ``[section]`` (default: the name), its
  block parameters ``{prefix}_{key}`` (``{prefix}_{key}_{component}`` for an array key with
  ``components``) and its batch keys ``section.key``. A numeric key is a *gain* (it may vary per
  run of a batch and be overridden per run with ``params=``) unless declared ``per_run=False``
  (a structural setting, used by ``setup``);
* ``setup(config, context) -> object``: built once per run (or batch chunk) from the structural
  settings: look-up tables, fuzzy systems, gain schedules. ``context`` is a :class:`Context`;
* ``states`` (names) and ``initial_state(q0, config)``: its discrete state, a ``(..., n)`` array;
* ``law(t, e, r, q, z, g, s) -> (v_cmd, w_cmd, logged)``: the command at sample time ``t`` [s]
  from the posture error ``e`` (..., 3) of eq. (4), the reference sample ``r`` = (x_r, y_r,
  θ_r, v_r, w_r) (5,), the measured pose ``q`` (..., 3), its state ``z`` (..., n), its gains ``g``
  (a mapping: key -> float or (R,) array) and its setup ``s``; ``logged`` maps each name of
  ``signals`` to a value. Everything broadcasts over a leading run axis;
* ``update(t, e, r, q, z, u, logged, g, s) -> z_next``: its state after the sample, given the
  command ``u = (v, w)`` actually sent (after the actuator limits);
* ``tunables``: the parameters ``wmrctl tune`` searches, with bounds and scale;
* optionally ``linearization(g, s, v_r, w_r)`` (analytic, about zero error; see
  :class:`Linearization`) and ``blocks(params, s, dt)`` (its own split into python-control
  blocks; by default one block is generated from ``law`` and ``update``);
* for the linearisation studies and the sampled-stability check (operating point: perfect
  tracking by the nominal loop), optionally ``tracking_state`` (its state at perfect tracking),
  ``pose_states`` (state triples that are poses) and ``linearization_notes`` (remarks on its
  own linearisation for the studies' text).

A controller that breaks the contract is refused with one clear line when it is built
(:class:`Controller` checks itself) or registered, not by wrong numbers later.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controller_errors import PluginError, UserCodeError
from ..core.posture import posture_error
from ..core.sensor import SENSOR_SIGNALS
from .guarded import (
    DOCS,
    call_initial_state,
    call_law,
    call_update,
    is_signal,
    lets_through,
    read_only_gains,
    user_failure,
)
from .step import COMMON_SIGNALS, saturate

__all__ = ["Context", "Controller", "Linearization", "Tunable", "gain_keys"]

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")

#: Names no controller may take: words of the command line's controller lists.
RESERVED_NAMES = frozenset({"all"})


@dataclass(frozen=True)
class Tunable:
    """One parameter ``wmrctl tune`` searches: where it lives, its bounds and its scale.

    Attributes
    ----------
    name : str
        Column name in ``history.csv`` (unique within the controller).
    key : str
        Key of the controller's section (``"kx"``; the dotted scenario key is
        ``section.key``).
    lower, upper : float
        Search bounds, in the key's unit.
    log : bool
        Search log10 of the value (for gains that span decades).
    doc : str
        What it is and why the bounds are where they are.
    index : int or None
        Element of an array-valued key, else None.
    """

    name: str
    key: str
    lower: float
    upper: float
    log: bool = True
    doc: str = ""
    index: int | None = None


@dataclass(frozen=True)
class Context:
    """What ``setup`` may use besides the controller's section: the run's fixed settings.

    Attributes
    ----------
    dt : float
        Controller sample time [s].
    reference : callable
        ``reference(t)`` -> sample with ``x, y, theta, v, w`` (arrays for an array ``t``); for
        a law that looks ahead on the reference (pure pursuit).
    duration : float
        Length of the run [s].
    """

    dt: float
    reference: Callable
    duration: float


@dataclass(frozen=True)
class Linearization:
    """The controller linearised about zero error, as a discrete-time linear system.

    With the controller's linear state ζ (n_z, possibly 0) and the error δe:
    ``ζ_{k+1} = F ζ_k + G δe_k``, ``δu_k = H ζ_k + D δe_k``; arrays broadcast over leading
    axes of (v_r, w_r). ``D`` has shape (..., 2, 3), ``H`` (..., 2, n_z), ``F`` (..., n_z, n_z),
    ``G`` (..., n_z, 3). ``states`` names ζ. For a continuous-time study, ``F_c``/``G_c`` give
    dζ/dt (the same integrators in continuous time); when None, the discrete matrices are
    used as (F − I)/dt, G/dt.
    """

    D: np.ndarray
    H: np.ndarray
    F: np.ndarray
    G: np.ndarray
    states: tuple[str, ...] = ()
    F_c: np.ndarray | None = None
    G_c: np.ndarray | None = None


def _field_components(f) -> tuple[str, ...]:
    return tuple(f.metadata.get("components") or ())


def gain_keys(config_cls) -> dict[str, tuple[str, int | None]]:
    """Gain names of a controller section: ``name -> (section key, element index or None)``.

    A float key ``kx`` is the gain ``kx``; an array key ``gamma`` with components ``("v", "w")``
    gives ``gamma_v`` and ``gamma_w``. Keys declared ``per_run=False`` and non-numeric keys are
    structural (not gains).
    """
    hints = typing.get_type_hints(config_cls)
    out: dict[str, tuple[str, int | None]] = {}
    for f in dataclasses.fields(config_cls):
        if not f.metadata.get("per_run", True):
            continue
        hint = hints[f.name]
        if _is_float(hint):
            out[f.name] = (f.name, None)
            continue
        args = typing.get_args(hint)
        if typing.get_origin(hint) is tuple and args and all(_is_float(a) for a in args):
            comps = _field_components(f)
            if len(comps) != len(args):
                raise PluginError(
                    f"{config_cls.__name__}.{f.name}: an array gain needs key(..., components=...) "
                    f"naming its {len(args)} elements"
                )
            for i, c in enumerate(comps):
                out[f"{f.name}_{c}"] = (f.name, i)
    return out


def _is_float(hint) -> bool:
    if hint is float:
        return True
    args = typing.get_args(hint)
    return bool(args) and set(args) == {float, type(None)}


def _zeros_state(n):
    def initial_state(q0, config):
        q0 = np.asarray(q0, dtype=float)
        return np.zeros(q0.shape[:-1] + (n,))

    return initial_state


def _keep_state(t, e, r, q, z, u, logged, g, s):
    return z


def _no_setup(config, context):
    return None


@dataclass(frozen=True, eq=False)
class Controller:
    """A tracking controller: everything wmrctl needs to run, tune and analyse it.

    See the module docstring for the meaning of each field and the signatures of the functions.

    Raises
    ------
    wmrctl.registry.PluginError
        If a field breaks the contract (a bad name, a section that is not a scenario section, a
        tunable that names no key or has bounds outside the key's domain, ...).
    """

    name: str
    label: str
    config: type
    law: Callable
    states: tuple[str, ...] = ()
    initial_state: Callable | None = None
    update: Callable | None = None
    setup: Callable = _no_setup
    signals: tuple[str, ...] = ()
    tunables: tuple[Tunable, ...] = ()
    style: Mapping[str, Any] = field(default_factory=dict)
    section: str = ""
    prefix: str = ""
    version: str = "1"
    reference: str = ""
    linearization: Callable | None = None
    blocks: Callable | None = None
    #: For the sampled-stability check: state triples that are poses, as (first state, sample
    #: offset of the reference pose they track at perfect tracking, e.g. -1 for the previous).
    pose_states: tuple[tuple[str, int], ...] = ()
    #: ``tracking_state(r_prev, r, config) -> (n,)``: the state at perfect tracking of sample r
    #: (r_prev the reference one sample earlier), the operating point of the linearisation.
    tracking_state: Callable | None = None
    #: ``linearization_notes(g, s, v_ref, w_ref) -> dict``: optional remarks on its own
    #: linearisation for the studies' text, from its gains ``g``, setup ``s`` and the reference
    #: velocities at the studied points (arrays). Keys, each optional: ``"closed_loop"`` and
    #: ``"sampled"`` (markdown sentences for the continuous and the sampled-data study),
    #: ``"disagreement"`` (a sentence for when simulations near dt* disagree with the
    #: zero-error prediction) and ``"values"`` (a dict of the numbers quoted).
    linearization_notes: Callable | None = None

    def __post_init__(self):
        from ..scenario import Section

        def bad(problem):
            return PluginError(f"controller {self.name!r}: {problem}")

        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise PluginError(
                f"controller name must be lower-case letters, digits and _ (a Python "
                f"identifier), got {self.name!r}"
            )
        if self.name in RESERVED_NAMES:
            # `--controllers all` selects every controller: one named so could not be chosen.
            raise PluginError(
                f"controller name {self.name!r} is reserved (--controllers {self.name} selects "
                f"every registered controller)"
            )
        if not isinstance(self.config, type) or not (
            dataclasses.is_dataclass(self.config) and issubclass(self.config, Section)
        ):
            raise bad("config must be a frozen dataclass deriving from wmrctl.scenario.Section")
        try:
            self.config()
        except Exception as exc:
            raise bad(f"config's defaults are invalid: {exc}") from None
        object.__setattr__(self, "section", self.section or self.name)
        object.__setattr__(self, "prefix", self.prefix or self.name)
        for attr in ("section", "prefix"):
            if not _NAME.match(getattr(self, attr)):
                raise bad(f"{attr} must be a Python identifier, got {getattr(self, attr)!r}")
        if not callable(self.law):
            raise bad("law must be a function (t, e, r, q, z, g, s) -> (v_cmd, w_cmd, logged)")
        states = tuple(self.states)
        object.__setattr__(self, "states", states)
        if len(set(states)) != len(states):
            raise bad(f"duplicate state names in {states}")
        if states and self.update is None:
            raise bad("a controller with states needs an update function")
        if self.initial_state is None:
            object.__setattr__(self, "initial_state", _zeros_state(len(states)))
        if self.update is None:
            object.__setattr__(self, "update", _keep_state)
        object.__setattr__(self, "signals", tuple(self.signals))
        object.__setattr__(self, "_signal_set", frozenset(self.signals))
        reserved = set(_RESERVED)
        clash = sorted(reserved & set(self.signals))
        if clash:
            raise bad(f"signals {clash} are names of the loop's common signals")
        gains = gain_keys(self.config)
        object.__setattr__(self, "_gains", gains)
        keys = {f.name: f for f in dataclasses.fields(self.config)}
        names = set()
        for tun in self.tunables:
            if not isinstance(tun, Tunable):
                raise bad(f"tunables must be Tunable objects, got {type(tun).__name__}")
            if tun.name in names:
                raise bad(f"tunable {tun.name!r} listed twice")
            names.add(tun.name)
            if tun.key not in keys:
                raise bad(
                    f"tunable {tun.name!r}: {tun.key!r} is not a key of {self.config.__name__}"
                )
            gain = tun.key if tun.index is None else None
            if tun.index is not None:
                matches = [n for n, (k, i) in gains.items() if k == tun.key and i == tun.index]
                gain = matches[0] if matches else None
            if gain not in gains:
                raise bad(f"tunable {tun.name!r}: {tun.key!r} is not a per-run gain")
            if not (
                math.isfinite(tun.lower) and math.isfinite(tun.upper) and tun.lower < tun.upper
            ):
                raise bad(f"tunable {tun.name!r}: needs finite lower < upper")
            if tun.log and tun.lower <= 0:
                raise bad(f"tunable {tun.name!r}: a log-scale search needs lower > 0")

    # ------------------------------------------------------------------------------------------
    # Derived names

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Names of the per-run gains (see :func:`gain_keys`)."""
        return tuple(self._gains)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Block-parameter names of the gains: ``{prefix}_{gain}``."""
        return tuple(f"{self.prefix}_{g}" for g in self._gains)

    @property
    def batch_keys(self) -> tuple[str, ...]:
        """Dotted scenario keys of the gains (``section.key``), each once."""
        return tuple(dict.fromkeys(f"{self.section}.{k}" for k, _ in self._gains.values()))

    def key_unit(self, key: str) -> str:
        """Unit of a key of the controller's section."""
        for f in dataclasses.fields(self.config):
            if f.name == key:
                return f.metadata.get("unit", "")
        raise KeyError(key)

    # ------------------------------------------------------------------------------------------
    # Gains <-> block parameters

    def params(self, config) -> dict:
        """Block parameters ``{prefix}_{gain}: float`` of a section instance."""
        out = {}
        for gain, (key, index) in self._gains.items():
            value = getattr(config, key)
            if index is not None:
                value = value[index]
            out[f"{self.prefix}_{gain}"] = np.inf if value is None else float(value)
        return out

    def gains(self, params: Mapping) -> dict:
        """The gains ``g`` the law reads, from a (merged) block-parameter mapping."""
        n = len(self.prefix) + 1
        return {name[n:]: params[name] for name in self.param_names}

    def make_setup(self, scenario, reference=None):
        """Run ``setup`` for ``scenario`` (reference built here unless given)."""
        from ..core.trajectory import make_reference

        sim = scenario.simulation
        if reference is None:
            reference = make_reference(scenario.reference, sim.duration)
        config = scenario.controller_config(self)
        try:
            setup = self.setup(config, Context(sim.dt, reference, sim.duration))
        except (ValueError, ArithmeticError) as exc:
            # A setup that cannot be built for these settings (e.g. a gain design that fails) is
            # the scenario's problem, stated in one line.
            raise PluginError(f"controller {self.name!r}: setup failed: {exc}") from None
        except BaseException as exc:
            # Any other failure (SystemExit included) is the code's: UserCodeError.
            if is_signal(exc) or lets_through(exc, self.setup):
                raise
            raise user_failure(self, "setup", exc, self.setup, None) from None
        if not self.__dict__.get("_checked"):
            self._check_contract(config, setup, reference)
            object.__setattr__(self, "_checked", True)
        return setup

    def _check_contract(self, config, setup, reference):
        """Call the law and the update for one run and for a batch of two, and check them.

        Run at the first use of the controller, so that a plug-in that breaks the contract gets
        one clear line naming what is wrong instead of wrong numbers or a deep traceback. The
        two runs of the batch have different gains and poses, and each must get exactly what
        it gets alone: a law that mixes runs (run 0's gain for every run) would give a sweep
        cell another cell's numbers. The inputs are read-only (:func:`call_law`), so a law
        that writes into them fails here rather than making the engines disagree.
        """
        r0 = reference(0.0)
        r = np.array([r0.x, r0.y, r0.theta, r0.v, r0.w], dtype=float)
        base = {k: float(v) for k, v in self.gains(self.params(config)).items()}
        # An error that is not zero, so that every feedback gain shows in the command.
        q2 = r[0:3] + np.array([[0.05, -0.04, 0.03], [-0.03, 0.06, -0.05]])
        g2 = {k: np.array([v, v * 1.25 + 0.1 if math.isfinite(v) else v]) for k, v in base.items()}
        batch = self._sample(config, setup, r, q2, g2)
        for i in range(2):
            alone = self._sample(config, setup, r, q2[i], {k: float(v[i]) for k, v in g2.items()})
            for name, got in batch.items():
                got_i = np.broadcast_to(got, (2,) + np.shape(alone[name]))[i]
                if not np.allclose(got_i, alone[name], rtol=1e-9, atol=1e-12, equal_nan=True):
                    raise PluginError(
                        f"controller {self.name!r}: run {i} of a batch of two runs (different "
                        f"gains and poses) gets {name} = {np.ravel(got_i)[:3].tolist()}, but "
                        f"{np.ravel(alone[name])[:3].tolist()} alone: each run must use only "
                        f"its own gains and inputs, e.g. not np.ravel(g[key])[0] (see {DOCS})"
                    )

    def _sample(self, config, setup, r, q, g):
        """One sample of the law and the update for poses ``q`` (3,) or (2, 3): the contract's
        shape checks; the values by name (``v_cmd``, ``w_cmd``, the signals, ``z_next``)."""
        shape = q.shape[:-1]
        z = call_initial_state(self, q, config)
        if z.shape != shape + (len(self.states),):
            raise PluginError(
                f"controller {self.name!r}: initial_state returned shape {z.shape} for poses "
                f"of shape {q.shape}, expected {shape + (len(self.states),)}"
            )
        e = posture_error(r[0:3], q)
        gains = read_only_gains({k: np.asarray(v) for k, v in g.items()} if shape else g)
        try:
            v, w, logged = call_law(self, 0.0, e, r, q, z, gains, setup)
            z1 = call_update(self, 0.0, e, r, q, z, saturate(v, w), logged, gains, setup)
        except UserCodeError as exc:
            if exc.raised:
                # Its code failed: the user-code failure, said to be the first-use check's.
                runs = f"a batch of {shape[0]} runs" if shape else "one run"
                exc.what = f"{exc.what} (first-use check of the contract, on {runs})"
                exc.args = (exc._message(),)
                raise
            # It returned what the contract forbids: the plug-in is refused.
            raise PluginError(f"controller {self.name!r}: {exc.what}") from None
        return {"v_cmd": v, "w_cmd": w, **logged, "z_next": np.asarray(z1)}

    def __repr__(self):
        return f"<Controller {self.name!r} ({self.label})>"


# Signals every loop logs (and the time-series columns derived from them); a controller's own
# signals may not reuse them.
_RESERVED = (*COMMON_SIGNALS, *SENSOR_SIGNALS, "time", "err_x", "err_y")
