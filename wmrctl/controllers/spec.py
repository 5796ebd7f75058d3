"""The controller interface: one :class:`Controller` object describes a tracking law completely.

A controller written against this interface works in every engine (python-control blocks, the
direct loop, the batch engine, the step API, the MuJoCo loop), every command and every analysis,
with no other edit. The contract (keyword arguments of :class:`Controller`):

* ``name`` and ``config``: its gains as a scenario section, a frozen dataclass deriving from
  :class:`wmrctl.scenario.Section` whose fields are made with :func:`wmrctl.scenario.key` (unit,
  description, bounds: :func:`wmrctl.scenario.gt` and friends). From it follow its TOML section
  ``[section]`` (default: the name), its block parameters ``{prefix}_{key}``
  (``{prefix}_{key}_{component}`` for an array key with ``components``) and its batch keys
  ``section.key``. A numeric key is a *gain* (it may vary per run of a batch and be overridden
  per run with ``params=``) unless declared ``per_run=False`` (a structural setting, used by
  ``setup``);
* ``law(step) -> Command``: the command at one sample from a
  :class:`~wmrctl.controllers.signals.Step` (``t``, ``dt``, the posture ``error`` of eq. (4) in
  the robot frame, the named ``reference`` sample, the measured ``pose``, its ``state`` by
  name, its ``gains`` and ``setup``); a :class:`~wmrctl.controllers.signals.Command` (``v``
  [m/s], ``w`` [rad/s], ``logged``: each name of ``signals`` to a value). Everything broadcasts
  over a leading run axis;
* ``states`` (names), ``initial_state(q0, config)`` (a ``(..., n)`` array; default zeros) and
  ``update(step, sent) -> new state``: its state after the sample, given the command ``sent``
  actually sent (after the ``[robot]`` limits, with the law's logged signals); a ``(..., n)``
  array or a mapping of every state name to its column;
* ``setup(config, context) -> object``: built once per run (or batch chunk) from the structural
  settings: look-up tables, fuzzy systems, gain schedules. ``context`` is a :class:`Context`;
* ``tunables``: the parameters ``wmrctl tune`` searches, with bounds and scale;
* optionally ``blocks(params, s, dt)`` (its own split into python-control blocks; by default one
  block is generated from ``law`` and ``update``) and ``uses_world_position=True`` for a law
  that depends on where the world frame's origin is (the first-use check then skips its
  shift-invariance test).

Apart from the contract: ``presentation`` (:class:`Presentation`: label, style, citation) and
``analysis`` (:class:`AnalysisHooks`: the analytic linearisation, the state at perfect tracking,
the pose states and notes for the studies' text). The v1 signatures and keywords keep working
for one release, with one ``FutureWarning`` per controller (:mod:`wmrctl.controllers.v1`).

A controller that breaks the contract is refused with one clear line when it is built
(:class:`Controller` checks itself) or first used, not by wrong numbers later.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..controller_errors import PluginError, UserCodeError
from ..core.actuator import ACTUATOR_SIGNALS
from ..core.posture import posture_error
from ..core.sensor import SENSOR_SIGNALS
from .compiledlaw import CompiledLaw
from .guarded import (
    DOCS,
    call_initial_state,
    call_law,
    call_update,
    is_signal,
    lets_through,
    make_step,
    read_only_gains,
    user_failure,
)
from .signals import Command
from .step import COMMON_SIGNALS, saturate
from .v1 import V1_LAW, V1_UPDATE, is_v1, law_from_v1, update_from_v1

__all__ = [
    "AnalysisHooks",
    "Context",
    "Controller",
    "Linearization",
    "Presentation",
    "Tunable",
    "gain_keys",
]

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
    by_default : bool
        True (default): searched by ``wmrctl tune`` unless it is told which to search. False:
        searched only when named (``tune(..., tunables=...)``), e.g. the gain of an opt-in
        structural mode, so that the default search space (and every v1 number) is unchanged.
    """

    name: str
    key: str
    lower: float
    upper: float
    log: bool = True
    doc: str = ""
    index: int | None = None
    by_default: bool = True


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
    v_max, w_max : float or None
        The scenario's ``[robot]`` limits [m/s], [rad/s] (None: no limit), for a law that
        plans within them (``mpc``); per-run overrides of ``limiter_v_max`` are not in it.
    """

    dt: float
    reference: Callable
    duration: float
    v_max: float | None = None
    w_max: float | None = None


@dataclass(frozen=True)
class Linearization:
    """The controller linearised about zero error, as a discrete-time linear system.

    With the controller's linear state ζ (n_z, possibly 0) and the error δe:
    ``ζ_{k+1} = F ζ_k + G δe_k``, ``δu_k = H ζ_k + D δe_k``; arrays broadcast over leading
    axes of (v_r, w_r). ``D`` has shape (..., 2, 3), ``H`` (..., 2, n_z), ``F`` (..., n_z, n_z),
    ``G`` (..., n_z, 3). ``states`` names ζ. For a continuous-time study, ``F_c``/``G_c`` give
    dζ/dt (the same integrators in continuous time); when None, the discrete matrices are
    used as (F − I)/dt, G/dt.

    Parameters
    ----------
    D : numpy.ndarray, shape (..., 2, 3)
        Feedback of the error, δu = D δe for a stateless controller.
    H : numpy.ndarray, shape (..., 2, n_z)
        Output of the controller's state.
    F : numpy.ndarray, shape (..., n_z, n_z)
        State transition.
    G : numpy.ndarray, shape (..., n_z, 3)
        Input of the error to the state.
    states : tuple of str, optional
        Names of ζ (the controller's linear state), default none.
    F_c, G_c : numpy.ndarray, optional
        Continuous-time dζ/dt matrices, default None.
    """

    D: np.ndarray
    H: np.ndarray
    F: np.ndarray
    G: np.ndarray
    states: tuple[str, ...] = ()
    F_c: np.ndarray | None = None
    G_c: np.ndarray | None = None

    @classmethod
    def static(cls, D) -> Linearization:
        """The linearisation of a stateless law: ``δu = D δe`` (H, F, G empty).

        Parameters
        ----------
        D : array_like, shape (..., 2, 3)
            ∂(v, w)/∂(e_x, e_y, e_θ) about zero error.
        """
        D = np.asarray(D, dtype=float)
        shape = D.shape[:-2]
        return cls(D, np.zeros(shape + (2, 0)), np.zeros(shape + (0, 0)), np.zeros(shape + (0, 3)))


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


def _keep_state(step, sent):
    return step.state.array


def _no_setup(config, context):
    return None


@dataclass(frozen=True)
class Presentation:
    """How a controller is shown: not part of its contract.

    Attributes
    ----------
    label : str
        Its name in legends and tables (default: the controller's name).
    style : mapping
        matplotlib keyword arguments of its lines (``{"color": "tab:red"}``).
    citation : str
        Where the law comes from (authors, venue, year), for the report.
    """

    label: str = ""
    style: Mapping[str, Any] = field(default_factory=dict)
    citation: str = ""


@dataclass(frozen=True)
class AnalysisHooks:
    """What the linearisation studies and the sampled-stability check may use, all optional.

    The operating point is perfect tracking by the nominal loop.

    Attributes
    ----------
    linearization : callable or None
        ``linearization(g, s, v_ref, w_ref) -> Linearization``: analytic, about zero error
        (:class:`Linearization`); None: the python-control blocks are linearised numerically.
    tracking_state : callable or None
        ``tracking_state(r_prev, r, config) -> (n,)``: the state at perfect tracking of the
        reference row ``r`` (``r_prev`` the row one sample earlier); None: zeros.
    pose_states : tuple of (str, int)
        State triples that are poses, as (first state, sample offset of the reference pose they
        track at perfect tracking, e.g. -1 for the previous).
    notes : callable or None
        ``notes(g, s, v_ref, w_ref) -> dict``: remarks on its own linearisation for the
        studies' text, from its gains ``g``, setup ``s`` and the reference velocities at the
        studied points (arrays). Keys, each optional: ``"closed_loop"`` and ``"sampled"``
        (markdown sentences for the continuous and the sampled-data study),
        ``"disagreement"`` (a sentence for when simulations near dt* disagree with the
        zero-error prediction) and ``"values"`` (a dict of the numbers quoted).
    """

    linearization: Callable | None = None
    tracking_state: Callable | None = None
    pose_states: tuple[tuple[str, int], ...] = ()
    notes: Callable | None = None


#: v1 keywords of :class:`Controller` -> (their v2 home, the attribute there).
_V1_KEYWORDS = {
    "label": ("presentation", "label"),
    "style": ("presentation", "style"),
    "reference": ("presentation", "citation"),
    "linearization": ("analysis", "linearization"),
    "tracking_state": ("analysis", "tracking_state"),
    "pose_states": ("analysis", "pose_states"),
    "linearization_notes": ("analysis", "notes"),
}


@dataclass(frozen=True, eq=False, init=False, repr=False)
class Controller:
    """A tracking controller: everything wmrctl needs to run, tune and analyse it.

    Keyword arguments only; the module docstring gives the signatures of the functions and
    docs/adding-a-controller.md a complete guide.

    Parameters
    ----------
    name : str
        The registered name (``wmrctl simulate --controller NAME``).
    config : type
        Its gains: a frozen dataclass deriving from :class:`wmrctl.scenario.Section`.
    law : callable
        ``law(step) -> Command``, the command at one sample.
    states : tuple of str, optional
        Names of the controller's own state (none: stateless).
    initial_state : callable, optional
        ``initial_state(q0, config)``, the state at t = 0 (default zeros).
    update : callable, optional
        ``update(step, sent) -> new state`` (required with ``states``).
    setup : callable, optional
        ``setup(config, context) -> object``, built once per run or batch chunk.
    signals : tuple of str, optional
        Names of the signals the law logs (every engine records them: time-series columns).
    diagnostics : tuple of str, optional
        Names of further values the law returns in ``Command.logged`` beside its ``signals``
        that the loops record only when asked (``record=`` of
        :func:`wmrctl.engines.direct.run_loop` and :func:`wmrctl.engines.batch.run_batches`),
        so that declaring one leaves every time series and its CSV file unchanged; the update
        receives them in ``sent.logged`` like the signals. E.g. ``own_excess_v``,
        ``own_excess_w`` (:data:`wmrctl.controllers.step.OWN_EXCESS_SIGNALS`).
    tunables : tuple of Tunable, optional
        The parameters ``wmrctl tune`` searches.
    section : str, optional
        Its TOML section (default: ``name``).
    prefix : str, optional
        Prefix of its block parameters (default: ``name``).
    version : str, optional
        Version of its code, recorded in the bench's manifest.
    blocks : callable, optional
        ``blocks(params, s, dt)``, its own split into python-control blocks.
    uses_world_position : bool, optional
        The law depends on where the world frame's origin is.
    presentation : Presentation, optional
        Label, style and citation.
    analysis : AnalysisHooks, optional
        The hooks of the linearisation studies.
    compiled : CompiledLaw, optional
        The numba form of ``law`` and ``update``, with which the compiled direct loop runs it
        where numba is installed (:mod:`wmrctl.controllers.compiledlaw`; opt-in).
    **v1_keywords
        The v1 keywords (``label=``, ``linearization=``, ...), for one release, with a
        ``FutureWarning``.

    Raises
    ------
    wmrctl.registry.PluginError
        If a field breaks the contract (a bad name, a section that is not a scenario section, a
        tunable that names no key or has bounds outside the key's domain, ...).
    """

    name: str
    config: type
    law: Callable
    states: tuple[str, ...]
    initial_state: Callable | None
    update: Callable | None
    setup: Callable
    signals: tuple[str, ...]
    diagnostics: tuple[str, ...]
    tunables: tuple[Tunable, ...]
    section: str
    prefix: str
    version: str
    blocks: Callable | None
    uses_world_position: bool
    presentation: Presentation
    analysis: AnalysisHooks
    compiled: CompiledLaw | None

    def __init__(
        self,
        *,
        name: str,
        config: type,
        law: Callable,
        states: tuple[str, ...] = (),
        initial_state: Callable | None = None,
        update: Callable | None = None,
        setup: Callable = _no_setup,
        signals: tuple[str, ...] = (),
        diagnostics: tuple[str, ...] = (),
        tunables: tuple[Tunable, ...] = (),
        section: str = "",
        prefix: str = "",
        version: str = "1",
        blocks: Callable | None = None,
        uses_world_position: bool = False,
        presentation: Presentation | None = None,
        analysis: AnalysisHooks | None = None,
        compiled: CompiledLaw | None = None,
        **v1_keywords,
    ):
        unknown = sorted(set(v1_keywords) - set(_V1_KEYWORDS))
        if unknown:
            raise PluginError(f"controller {name!r}: unknown keyword(s) {unknown}")
        homes = {
            "presentation": presentation or Presentation(),
            "analysis": analysis or AnalysisHooks(),
        }
        for kw, value in v1_keywords.items():
            home, attr = _V1_KEYWORDS[kw]
            homes[home] = dataclasses.replace(homes[home], **{attr: value})
        if not homes["presentation"].label:
            homes["presentation"] = dataclasses.replace(homes["presentation"], label=name)
        values = dict(
            name=name, config=config, law=law, states=states, initial_state=initial_state,
            update=update, setup=setup, signals=signals, diagnostics=diagnostics,
            tunables=tunables, section=section,
            prefix=prefix, version=version, blocks=blocks,
            uses_world_position=bool(uses_world_position), compiled=compiled, **homes,
        )  # fmt: skip
        for k, v in values.items():
            object.__setattr__(self, k, v)
        self.__post_init__()
        self._adapt_v1(v1_keywords)

    def _adapt_v1(self, v1_keywords):
        """Wrap v1 functions (:mod:`.v1`); one FutureWarning naming everything to change."""
        changes = []
        law_v2, update_v2 = self.law, self.update
        if is_v1(self.law, 7):
            law_v2 = law_from_v1(self.law)
            changes.append(f"{V1_LAW} -> law(step) returning Command(v, w, logged)")
        if self.update is not _keep_state and is_v1(self.update, 9):
            update_v2 = update_from_v1(self.update)
            changes.append(f"{V1_UPDATE} -> update(step, sent)")
        for kw in v1_keywords:
            home, attr = _V1_KEYWORDS[kw]
            cls = "Presentation" if home == "presentation" else "AnalysisHooks"
            changes.append(f"{kw}= -> {home}={cls}({attr}=...)")
        object.__setattr__(self, "_law_v2", law_v2)
        object.__setattr__(self, "_update_v2", update_v2)
        if changes:
            warnings.warn(
                f"controller {self.name!r} uses the v1 plug-in interface, removed in the next "
                f"release: {'; '.join(changes)} (see {DOCS})",
                FutureWarning,
                stacklevel=3,
            )

    @property
    def label(self) -> str:
        """Its name in legends and tables (``presentation.label``)."""
        return self.presentation.label

    @property
    def style(self) -> Mapping[str, Any]:
        """Keyword arguments of its matplotlib lines (``presentation.style``)."""
        return self.presentation.style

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
            raise bad("law must be a function law(step) -> Command(v, w, logged)")
        if not isinstance(self.presentation, Presentation):
            raise bad("presentation must be a Presentation(label, style, citation)")
        if not isinstance(self.analysis, AnalysisHooks):
            raise bad("analysis must be AnalysisHooks(linearization, tracking_state, ...)")
        states = tuple(self.states)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "_state_index", {n: i for i, n in enumerate(states)})
        if len(set(states)) != len(states):
            raise bad(f"duplicate state names in {states}")
        if states and self.update is None:
            raise bad("a controller with states needs an update function")
        if self.initial_state is None:
            object.__setattr__(self, "initial_state", _zeros_state(len(states)))
        if self.update is None:
            object.__setattr__(self, "update", _keep_state)
        object.__setattr__(self, "signals", tuple(self.signals))
        object.__setattr__(self, "diagnostics", tuple(self.diagnostics))
        # What the law's logged must hold: its signals and its diagnostics.
        object.__setattr__(self, "_signal_set", frozenset(self.signals + self.diagnostics))
        reserved = set(_RESERVED)
        clash = sorted(reserved & set(self.signals + self.diagnostics))
        if clash:
            raise bad(f"signals {clash} are names of the loop's common signals")
        both = sorted(set(self.signals) & set(self.diagnostics))
        if both or len(set(self.diagnostics)) != len(self.diagnostics):
            raise bad(f"diagnostics {list(self.diagnostics)} repeat a name (or a signal's)")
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
        if self.compiled is not None:
            if not isinstance(self.compiled, CompiledLaw):
                raise bad("compiled must be a CompiledLaw(step, update, params)")
            problems = self.compiled.problems(states=states, gains=gains)
            if problems:
                raise bad("; ".join(problems))
            object.__setattr__(self.compiled, "params", tuple(self.compiled.params))

    # ------------------------------------------------------------------------------------------
    # Derived names

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Names of the per-run gains (see :func:`~wmrctl.controllers.spec.gain_keys`)."""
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
        robot = scenario.robot
        context = Context(sim.dt, reference, sim.duration, robot.v_max, robot.w_max)
        setup = self._run_setup(config, context)
        if not self.__dict__.get("_checked"):
            self._check_contract(config, setup, context)
            object.__setattr__(self, "_checked", True)
        return setup

    def _run_setup(self, config, context):
        try:
            return self.setup(config, context)
        except (ValueError, ArithmeticError) as exc:
            # A setup that cannot be built for these settings (e.g. a gain design that fails) is
            # the scenario's problem, stated in one line.
            raise PluginError(f"controller {self.name!r}: setup failed: {exc}") from None
        except BaseException as exc:
            # Any other failure (SystemExit included) is the code's: UserCodeError.
            if is_signal(exc) or lets_through(exc, self.setup):
                raise
            raise user_failure(self, "setup", exc, self.setup, None) from None

    def _check_contract(self, config, setup, context):
        """Call the law and the update for one run and for a batch of two, and check them.

        Run at the first use of the controller, so that a plug-in that breaks the contract gets
        one clear line naming what is wrong instead of wrong numbers or a deep traceback. The
        two runs of the batch have different gains and poses, and each must get exactly what
        it gets alone: a law that mixes runs (run 0's gain for every run) would give a sweep
        cell another cell's numbers. The inputs are read-only (:func:`make_step`), so a law
        that writes into them fails here rather than making the engines disagree. Last, the
        sample is repeated in a world frame shifted by :data:`_SHIFT` (:meth:`_check_shift`).
        """
        reference = context.reference
        r = _row(reference(0.0))
        base = {k: float(v) for k, v in self.gains(self.params(config)).items()}
        # An error that is not zero, so that every feedback gain shows in the command.
        q2 = r[0:3] + np.array([[0.05, -0.04, 0.03], [-0.03, 0.06, -0.05]])
        g2 = {k: np.array([v, v * 1.25 + 0.1 if math.isfinite(v) else v]) for k, v in base.items()}
        batch = self._sample(config, setup, context.dt, r, q2, g2)
        for i in range(2):
            alone = self._sample(
                config, setup, context.dt, r, q2[i], {k: float(v[i]) for k, v in g2.items()}
            )
            for name, got in batch.items():
                got_i = np.broadcast_to(got, (2,) + np.shape(alone[name]))[i]
                if not np.allclose(got_i, alone[name], rtol=1e-9, atol=1e-12, equal_nan=True):
                    raise PluginError(
                        f"controller {self.name!r}: run {i} of a batch of two runs (different "
                        f"gains and poses) gets {name} = {np.ravel(got_i)[:3].tolist()}, but "
                        f"{np.ravel(alone[name])[:3].tolist()} alone: each run must use only "
                        f"its own gains and inputs, e.g. not np.ravel(g[key])[0] (see {DOCS})"
                    )
        if not self.uses_world_position:
            self._check_shift(config, setup, context, r, q2[0], base)

    def _check_shift(self, config, setup, context, r, q, g):
        """The sample again with the world frame shifted by :data:`_SHIFT`: the same command.

        A tracking law depends on the error and the reference's velocities, not on where the
        world frame's origin is; a law that reads ``step.pose`` where it means ``step.error``
        (or swaps them) does not, and would give wrong numbers without a word. The reference
        (the row and the function given to ``setup``, for look-ahead laws), the pose and the
        state columns declared pose triples (``AnalysisHooks.pose_states``) are shifted; the
        command, the logged signals and the next state (its pose triples shifted back) must
        agree to 1e-6 (relative and absolute: rounding of the shifted coordinates is ~1e-13).
        """
        dx, dy = _SHIFT
        shifted = Context(
            context.dt, _shifted_reference(context.reference), context.duration,
            context.v_max, context.w_max,
        )  # fmt: skip
        setup_s = self._run_setup(config, shifted)
        move = np.array([dx, dy, 0.0])
        z = call_initial_state(self, q, config)
        here = self._sample(config, setup, context.dt, r, q, g, z)
        there = self._sample(
            config, setup_s, context.dt, r + np.r_[move, 0.0, 0.0], q + move, g,
            self._pose_columns(z, move),
        )  # fmt: skip
        there["z_next"] = self._pose_columns(there["z_next"], -move)
        for name, want in here.items():
            got = there[name]
            if not np.allclose(got, want, rtol=1e-6, atol=1e-6, equal_nan=True):
                what = "next state" if name == "z_next" else name
                hint = (
                    "; a state that stores a pose is declared in AnalysisHooks(pose_states=...)"
                    if name == "z_next"
                    else ""
                )
                raise PluginError(
                    f"controller {self.name!r}: its {what} changes when the world frame is "
                    f"shifted by ({dx:g}, {dy:g}) m ({np.ravel(want)[:3].tolist()} -> "
                    f"{np.ravel(got)[:3].tolist()}): a tracking law reads step.error, not "
                    f"step.pose{hint} (a law that uses the absolute position on purpose "
                    f"declares uses_world_position=True; see {DOCS})"
                )

    def _pose_columns(self, z, move):
        """``z`` with the (x, y) columns of its pose triples moved by ``move[0:2]``."""
        z = np.array(z, dtype=float, copy=True)
        for first, _ in self.analysis.pose_states:
            i = self.states.index(first)
            z[..., i : i + 2] += move[0:2]
        return z

    def _sample(self, config, setup, dt, r, q, g, z=None):
        """One sample of the law and the update for poses ``q`` (3,) or (2, 3) (state ``z``,
        default the initial state): the contract's shape checks; the values by name
        (``v_cmd``, ``w_cmd``, the signals, ``z_next``)."""
        shape = q.shape[:-1]
        if z is None:
            z = call_initial_state(self, q, config)
        if z.shape != shape + (len(self.states),):
            raise PluginError(
                f"controller {self.name!r}: initial_state returned shape {z.shape} for poses "
                f"of shape {q.shape}, expected {shape + (len(self.states),)}"
            )
        e = posture_error(r[0:3], q)
        gains = read_only_gains({k: np.asarray(v) for k, v in g.items()} if shape else g)
        try:
            step = make_step(self, 0.0, dt, e, r, q, z, gains, setup)
            v, w, logged = call_law(self, step)
            z1 = call_update(self, step, Command(*saturate(v, w), logged))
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


#: The shift of the world frame in the first-use check [m]: not round, so that no law's
#: arithmetic cancels it by chance.
_SHIFT = (3.7, -2.9)


def _row(sample):
    return np.array([sample.x, sample.y, sample.theta, sample.v, sample.w], dtype=float)


def _shifted_reference(reference):
    """``reference`` in a world frame whose origin is moved by ``-_SHIFT`` (positions + shift)."""
    from ..core.trajectory import ReferenceSample

    dx, dy = _SHIFT

    def shifted(t):
        r = reference(t)
        return ReferenceSample(np.asarray(r.x) + dx, np.asarray(r.y) + dy, r.theta, r.v, r.w)

    return shifted


# Signals every loop logs (and the time-series columns derived from them); a controller's own
# signals may not reuse them.
_RESERVED = (*COMMON_SIGNALS, *SENSOR_SIGNALS, *ACTUATOR_SIGNALS, "time", "err_x", "err_y")
