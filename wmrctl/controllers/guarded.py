"""Calling a controller's own code: guarded, checked at every sample, its inputs read-only.

Every engine calls a controller's functions through these (the one control step of
:mod:`wmrctl.controllers.step`, the python-control blocks, the initial state and the setup), so
that user code that misbehaves at any sample is one line naming the controller, the sample time
and the line of the user's file (:class:`wmrctl.registry.UserCodeError`), never a deep
traceback, a silent exit or wrong numbers. The checks on every call are the cheap ones (types,
dtypes, shapes, the logged names); the first-use check of the contract
(``Controller._check_contract``) does the costly ones once. Measured on the batch engine
(fuzzy and backstepping, 1 and 1000 runs of 10 s): the difference from unguarded calls is
within the noise of the measurement (±3 %).
"""

from __future__ import annotations

import os
import re
import signal
import sysconfig
import traceback
import types
from collections.abc import Mapping

import numpy as np

from ..controller_errors import UserCodeError
from ..core.exceptions import DivergedError, SignalInterrupt
from .signals import Command, State, Step, reference_sample

#: The default ``logged`` of a Command (no signals).
_NO_SIGNALS = Command._field_defaults["logged"]

__all__ = [
    "DOCS",
    "call_initial_state",
    "call_law",
    "call_update",
    "check_law_output",
    "guard",
    "is_signal",
    "lets_through",
    "make_step",
    "read_only",
    "read_only_gains",
    "user_failure",
]

#: Where the batch hint sends the user.
DOCS = "docs/adding-a-controller.md"

_OWN = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the wmrctl package
# Frames in these are not the user's code (the standard library, installed packages: NumPy).
_LIBRARY = tuple(
    os.path.abspath(p)
    for k, p in sysconfig.get_paths().items()
    if k in ("stdlib", "platstdlib", "purelib", "platlib")
)


def read_only(a):
    """A read-only view of the array ``a`` (the caller's array stays writeable).

    The controller's inputs are the engine's own arrays: a law that wrote into them would change
    the next sample of that engine only, so the engines would disagree without a word.
    """
    view = a.view()
    view.setflags(write=False)  # half the cost of flags.writeable (it runs every sample)
    return view


def read_only_gains(g):
    """The gains as a read-only mapping of read-only arrays (built once per run, not per sample)."""
    return types.MappingProxyType(
        {k: read_only(v) if isinstance(v, np.ndarray) else v for k, v in g.items()}
    )


def _user_frame(tb, fn):
    """``file:line`` of the innermost frame of ``tb`` in the user's code (not wmrctl's, not a
    library's); else where ``fn`` is defined."""
    where = ""
    code = getattr(fn, "__code__", None)
    # The function's own file counts even when installed among the libraries (a package).
    own_file = os.path.abspath(code.co_filename) if code is not None else None
    for frame, line in traceback.walk_tb(tb):
        path = os.path.abspath(frame.f_code.co_filename)
        if path != own_file and (path.startswith(_OWN + os.sep) or path.startswith(_LIBRARY)):
            continue
        where = f"{_shown(path)}:{line}"
    if not where:
        if code is not None and not os.path.abspath(code.co_filename).startswith(_OWN + os.sep):
            where = f"{_shown(code.co_filename)}:{code.co_firstlineno}"
    return where


def _shown(path):
    try:
        rel = os.path.relpath(path)
    except ValueError:  # another drive
        return path
    return path if rel.startswith("..") else rel


def is_signal(exc):
    """Whether ``exc`` is Ctrl-C or SIGTERM arriving, not something the user's code raised.

    wmrctl's command line raises its own :class:`~wmrctl.core.exceptions.SignalInterrupt` for
    both; a worker process ignores SIGINT. A plain ``KeyboardInterrupt`` is then the user's
    code's; in a Python session (Python's own Ctrl-C handler in place) it may be Ctrl-C, so it
    is let through.
    """
    if isinstance(exc, SignalInterrupt):
        return True
    return isinstance(exc, KeyboardInterrupt) and (
        signal.getsignal(signal.SIGINT) is signal.default_int_handler
    )


def user_failure(spec, what, exc, fn, t, e=None):
    """The :class:`~wmrctl.controller_errors.UserCodeError` of ``exc`` raised by ``what``.

    ``what`` is the controller's function that raised it (``law``, ``update``, ...).
    """
    text = str(exc).strip().splitlines()
    problem = f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__
    if isinstance(exc, SystemExit):
        code = "" if exc.code is None else repr(exc.code)
        problem = f"SystemExit (sys.exit({code})): a controller returns, it does not exit"
    hint = ""
    if isinstance(exc, ValueError) and "read-only" in str(exc):
        hint = "; the controller's inputs are read-only: copy an array before changing it"
    elif e is not None and np.ndim(e) > 1 and _looks_scalar_only(exc):
        hint = (
            f"; the law was called with step.error of shape {np.shape(e)}: it must broadcast "
            f"over runs "
            f"(NumPy functions, not math; see {DOCS})"
        )
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    where = _user_frame(exc.__traceback__, fn)
    return UserCodeError(
        spec.name, f"{what} raised {problem}{hint}", t, where, tb, raised=type(exc).__name__
    )


#: What NumPy says when code written for one run meets a batch: a scalar conversion
#: (``math.cos``, ``float``), a truth value (``if e > 0``), a scalar index or a shape clash.
_SCALAR_ONLY = re.compile(
    r"only (0-dimensional|length-1|size-1|integer scalar) arrays|can only convert an array"
    r"|truth value of an array|setting an array element with a sequence"
    r"|could not be broadcast|too many indices|invalid index to scalar|not subscriptable"
)


def _looks_scalar_only(exc):
    """Whether ``exc`` is the mistake of a law written for one run and called on a batch (the
    hint to broadcast is then the answer; on any other error it would mislead)."""
    return isinstance(exc, TypeError | ValueError | IndexError) and bool(
        _SCALAR_ONLY.search(str(exc))
    )


def guard(spec, what, fn, *args, t=None, fn_shown=None):
    """``fn(*args)``, a function of the controller ``spec``; its failure a ``UserCodeError``.

    ``SystemExit`` and a ``KeyboardInterrupt`` of the user's own are failures of the controller,
    not exits; Ctrl-C and SIGTERM go through. A :class:`~wmrctl.core.exceptions.DivergedError`
    and wmrctl's own one-line errors (ValueError subclasses of the registry and the scenario)
    keep their meaning.
    """
    try:
        return fn(*args)
    except (DivergedError, UserCodeError):
        raise
    except BaseException as exc:
        # The user's function (``fn_shown``) is named when ``fn`` is an adapter around it.
        shown = fn if fn_shown is None else fn_shown
        if is_signal(exc) or lets_through(exc, shown):
            raise
        raise user_failure(spec, what, exc, shown, t) from None


def lets_through(exc, fn):
    """Whether ``exc``, raised inside the user function ``fn``, passes as it is (not wrapped)."""
    # wmrctl's own errors raised inside a user function (a PluginError, a ScenarioError) are
    # already one line; a built-in controller's errors keep their own meaning and handling
    # (e.g. the fuzzy systems' NaN input).
    return type(exc).__module__.startswith("wmrctl.") or getattr(fn, "__module__", "").startswith(
        "wmrctl."
    )


def _value_problem(value, run_shape):
    """What is wrong with one returned value (None: nothing): real numbers of shape () or
    ``run_shape`` only."""
    # The common cases first, by exact type: this runs for every value at every sample.
    tp = type(value)
    if tp is float or tp is np.float64:
        return None
    if (
        tp is np.ndarray
        and value.dtype.kind in "fiu"
        and (value.shape == run_shape or not value.ndim)
    ):
        return None
    if isinstance(value, float | int) and not isinstance(value, bool):
        return None
    if isinstance(value, np.ndarray):
        kind, shape = value.dtype.kind, value.shape
    else:
        if value is None or isinstance(value, str | bytes):
            return f"is {value!r}: it must be a real number or an array of them"
        try:
            arr = np.asarray(value)
        except Exception:  # noqa: BLE001 - anything that is no array is the answer
            return f"is a {type(value).__name__}: it must be a real number or an array of them"
        kind, shape = arr.dtype.kind, arr.shape
        if kind == "O":
            return f"is a {type(value).__name__}: it must be a real number or an array of them"
    if kind not in "fiu":
        dtype = np.asarray(value).dtype
        if kind == "c":
            return f"has complex values (dtype {dtype}): it must be real"
        return f"has dtype {dtype}: it must hold real numbers"
    if shape != () and shape != run_shape:
        if not run_shape:
            return f"has shape {shape}, expected () (one run)"
        return f"has shape {shape}, expected () or {run_shape} (one per run)"
    return None


def check_law_output(spec, out, run_shape):
    """What is wrong with what the law returned (None: nothing); the cheap checks of every call."""
    if type(out) is not Command:
        if isinstance(out, tuple) and len(out) == 3 and not hasattr(out, "_fields"):
            return "returned a plain tuple, expected Command(v, w, logged)"
        got = f"a {type(out).__name__}" if not isinstance(out, tuple) else f"{len(out)} values"
        return f"returned {got}, expected Command(v, w, logged)"
    v, w, logged = out
    if logged is _NO_SIGNALS and not spec._signal_set:
        pass  # Command(v, w): the common case of a law without signals, checked at once
    elif type(logged) is not dict and not isinstance(logged, Mapping):
        return f"returned logged = {type(logged).__name__}, expected a dict of its signals"
    elif logged.keys() != spec._signal_set:
        missing = sorted(spec._signal_set - set(logged))
        extra = sorted(set(logged) - spec._signal_set)
        parts = ([f"missing {missing}"] if missing else []) + ([f"extra {extra}"] if extra else [])
        return (
            f"logged {sorted(logged)} ({', '.join(parts)}), but the controller declares "
            f"signals {list(spec.signals)}"
            + (f" and diagnostics {list(spec.diagnostics)}" if spec.diagnostics else "")
        )
    for name, value in (("v_cmd", v), ("w_cmd", w), *logged.items()):
        problem = _value_problem(value, run_shape)
        if problem is not None:
            return f"returned {name} that {problem}"
    return None


def make_step(spec, t, dt, e, r, q, z, g, s):
    """The :class:`~wmrctl.controllers.signals.Step` of one sample, its arrays read-only views.

    Parameters
    ----------
    spec : wmrctl.controllers.Controller
    t, dt : float
        Sample time and sample period [s].
    e : numpy.ndarray, shape (..., 3)
        Posture error (eq. 4).
    r : numpy.ndarray, shape (5,)
        Reference row ``(x_r, y_r, theta_r, v_r, w_r)``.
    q : numpy.ndarray, shape (..., 3)
        Measured pose.
    z : numpy.ndarray, shape (..., n)
        The controller's state.
    g : mapping
        Its gains, :func:`read_only_gains` (built once per run).
    s : object
        Its setup.
    """
    return Step(
        t, dt, read_only(e), reference_sample(r), read_only(np.asarray(q)),
        State(read_only(np.asarray(z)), spec._state_index), g, s,
    )  # fmt: skip


def call_law(spec, step):
    """The controller's law at ``step``, its output checked (see :func:`guard`).

    Raises
    ------
    wmrctl.registry.UserCodeError
        If the law raises or returns what the contract forbids.
    """
    try:
        out = spec._law_v2(step)
    except (DivergedError, UserCodeError):
        raise
    except BaseException as exc:
        if is_signal(exc) or lets_through(exc, spec.law):
            raise
        raise user_failure(spec, "the law", exc, spec.law, step.t, step.error) from None
    problem = check_law_output(spec, out, step.error.shape[:-1])
    if problem is not None:
        raise UserCodeError(spec.name, f"the law {problem}", step.t, _where(spec.law))
    return out


def call_update(spec, step, sent):
    """The controller's state update at ``step`` given the command ``sent``, checked: a real
    array of the state's shape (a mapping of every state name to its column is stacked)."""
    t = step.t
    z_next = guard(spec, "the update", spec._update_v2, step, sent, t=t, fn_shown=spec.update)
    shape = step.state.array.shape
    if type(z_next) is not np.ndarray and isinstance(z_next, Mapping):
        z_next = _stacked(spec, z_next, shape, t)
    arr = z_next if type(z_next) is np.ndarray else np.asarray(z_next)
    if arr.shape != shape or arr.dtype.kind not in "fiu":
        raise UserCodeError(
            spec.name,
            f"the update returned dtype {arr.dtype}, shape {arr.shape}; expected real numbers "
            f"of shape {shape}",
            t,
            _where(spec.update),
        )
    return z_next


def _stacked(spec, columns, shape, t):
    """The ``(..., n)`` state of a mapping ``state name -> column``."""
    if set(columns) != set(spec.states):
        missing = sorted(set(spec.states) - set(columns))
        extra = sorted(set(columns) - set(spec.states))
        parts = ([f"missing {missing}"] if missing else []) + ([f"extra {extra}"] if extra else [])
        raise UserCodeError(
            spec.name,
            f"the update returned the states {sorted(columns)} ({', '.join(parts)}), but the "
            f"controller declares states {list(spec.states)}",
            t,
            _where(spec.update),
        )
    out = np.empty(shape)
    for i, name in enumerate(spec.states):
        out[..., i] = columns[name]
    return out


def call_initial_state(spec, q0, config):
    """The controller's initial state for the poses ``q0`` (..., 3), a float array."""
    z = guard(spec, "initial_state", spec.initial_state, read_only(np.asarray(q0)), config)
    try:
        return np.asarray(z, dtype=float)
    except (TypeError, ValueError) as exc:
        raise UserCodeError(
            spec.name, f"initial_state returned {type(z).__name__}: {exc}", None,
            _where(spec.initial_state),
        ) from None  # fmt: skip


def _where(fn):
    code = getattr(fn, "__code__", None)
    return "" if code is None else f"{_shown(code.co_filename)}:{code.co_firstlineno}"
