"""Which loop runs a direct simulation (``kernel``), and the compiled one's call.

``kernel="auto"`` (the default of :func:`wmrctl.simulate` with ``engine="direct"``) runs the
compiled loop of :mod:`wmrctl.compiled.kernels` when numba is installed and the run is one it
covers, else the NumPy loop of :mod:`wmrctl.engines.direct`; ``"numpy"`` always runs NumPy;
``"numba"`` runs the compiled loop or refuses in one line saying why. The environment variable
``WMRCTL_KERNEL`` (``auto``, ``numpy`` or ``numba``) sets what ``"auto"`` means for a whole
process, e.g. ``WMRCTL_KERNEL=numpy`` to reproduce the NumPy loop's last digits with numba
installed.

What the compiled loop covers (:func:`why_not`): the built-in laws whose compiled form exists
(:data:`LAWS`: the paper's ``fuzzy``, Kanayama's ``backstepping``, the ablations
``fuzzy_no_ff`` and ``backstepping_eq9``, and ``linear``; eq. (9) in both modes and with its
velocity filter), the kinematic plant of eq. (1) with its uncertainty Δ, the
``none`` and ``sinusoid`` disturbances, no ``[sensor]`` noise and no ``[actuator]``, and the
signals of :func:`wmrctl.controllers.step.loop_signals` (not a law's diagnostics); and a plug-in
that opts in with a compiled form of its law
(:class:`~wmrctl.controllers.compiledlaw.CompiledLaw`, compiled here with ``numba.cfunc`` and
called by the same loop through its address). Anything else runs on the NumPy loop.
"""

from __future__ import annotations

import functools
import importlib.util
import os

import numpy as np

from ..core.disturbance import NoDisturbance, Sinusoid

__all__ = [
    "ENV", "KERNELS", "LAWS", "KernelError", "available", "check_env", "check_kernel",
    "compile_law", "is_plugin_form", "resolve", "run", "why_not", "why_not_scenario",
]  # fmt: skip

KERNELS = ("auto", "numpy", "numba")
ENV = "WMRCTL_KERNEL"


class KernelError(ValueError):
    """An unknown kernel, or ``"numba"`` for a run the compiled loop does not cover (one line)."""


def check_kernel(kernel, where=""):
    """``kernel`` if it is one of :data:`KERNELS`, else :class:`KernelError` naming it."""
    if kernel not in KERNELS:
        raise KernelError(
            f"unknown kernel {kernel!r}{where} (expected one of: {', '.join(KERNELS)})"
        )
    return kernel


def check_env():
    """What ``$WMRCTL_KERNEL`` asks for (``"auto"`` when unset), or :class:`KernelError`."""
    return check_kernel(os.environ.get(ENV, "auto") or "auto", f" in ${ENV}")


@functools.cache
def available() -> bool:
    """True when numba can be imported (the ``fast`` extra is installed)."""
    return importlib.util.find_spec("numba") is not None


#: Built-in controllers with a compiled form (:func:`_laws` maps them to the kernel's codes).
LAWS = ("fuzzy", "backstepping", "fuzzy_no_ff", "backstepping_eq9", "linear")


def _laws():
    from ..controllers import backstepping, backstepping_eq9, fuzzy, fuzzy_no_ff, linear
    from . import kernels

    return {
        "fuzzy": (fuzzy, kernels.FUZZY),
        "backstepping": (backstepping, kernels.BACKSTEPPING),
        "fuzzy_no_ff": (fuzzy_no_ff, kernels.FUZZY_NO_FF),
        "backstepping_eq9": (backstepping_eq9, kernels.BACKSTEPPING_EQ9),
        "linear": (linear, kernels.LINEAR),
    }


def _law_code(spec):
    """The kernel's law code of ``spec``, or None.

    A built-in's own object has its code; a controller with a compiled form (a plug-in, or a
    copy of a built-in given one) is ``PLUGIN``; anything else, None.
    """
    from .kernels import PLUGIN

    module, code = _laws().get(spec.name, (None, None))
    if module is not None and spec is module.CONTROLLER:
        return code
    return PLUGIN if getattr(spec, "compiled", None) is not None else None


def is_plugin_form(spec):
    """True when ``spec`` runs through its own compiled form (not a built-in's code)."""
    from .kernels import PLUGIN

    return _law_code(spec) == PLUGIN


#: Compiled forms already made in this process: (step, update) -> (step cfunc, update cfunc).
_CFUNCS = {}


def _cfunc(function, signature, cache):
    from numba import cfunc

    # error_model="numpy", as the kernels: a division by zero is inf or NaN, as in the NumPy
    # law; Python's ZeroDivisionError cannot leave a cfunc (numba prints it and returns junk).
    try:
        return cfunc(signature, cache=cache, error_model="numpy")(function)
    except RuntimeError as exc:
        # A function without a file of its own (typed at a prompt) cannot be cached on disk.
        if cache and "cannot cache" in str(exc).lower():
            return cfunc(signature, cache=False, error_model="numpy")(function)
        raise


def compile_law(spec):
    """The ``(step, update)`` cfuncs of ``spec.compiled`` (made once per process).

    Raises
    ------
    KernelError
        If numba cannot compile them (naming the controller and numba's reason).
    """
    from . import kernels

    form = spec.compiled
    key = (form.step, form.update)
    if key not in _CFUNCS:
        update = kernels.no_update if form.update is None else form.update
        try:
            _CFUNCS[key] = (
                _cfunc(form.step, kernels.STEP_SIGNATURE, cache=True),
                _cfunc(update, kernels.UPDATE_SIGNATURE, cache=True),
            )
        except Exception as exc:
            raise KernelError(
                f"controller {spec.name!r}: its compiled form does not compile with numba: "
                f'{_numba_reason(exc)} (docs/engines.md, "A plug-in\'s compiled form")'
            ) from None
    return _CFUNCS[key]


def _numba_reason(exc):
    """numba's reason in one line: its first line that is not the pipeline's, and where."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    reasons = [ln for ln in lines if not ln.startswith(("Failed in", "-", "During:", "^"))]
    reason = reasons[0] if reasons else type(exc).__name__
    where = next((ln for ln in lines if ln.startswith("File ")), "")
    return f"{reason} ({where.rstrip(':')})" if where and where != reason else reason


@functools.cache
def _builtin_functions():
    """The placeholders a built-in's run passes for the plug-in functions (cached on disk)."""
    from . import kernels

    return (
        _cfunc(kernels.no_step, kernels.STEP_SIGNATURE, cache=True),
        _cfunc(kernels.no_update, kernels.UPDATE_SIGNATURE, cache=True),
    )


def why_not(spec, *, source, sensor, actuator, names):
    """Why the compiled loop does not apply to this run, or None when it does.

    Parameters
    ----------
    spec : wmrctl.controllers.Controller
    source : callable
        The disturbance source of the run.
    sensor : object or None
        Its pose noise.
    actuator : object or None
        Its actuator.
    names : iterable of str
        The signals to record.

    Returns
    -------
    str or None
    """
    if not available():
        return "numba is not installed (pip install 'wmrctl[fast]')"
    code = _law_code(spec)
    if code is None:
        return (
            f"controller {spec.name!r} has no compiled form (built-ins that have one: "
            f"{', '.join(LAWS)}; a plug-in opts in with compiled=CompiledLaw(...))"
        )
    if not isinstance(source, (NoDisturbance, Sinusoid)):
        return f"the disturbance {type(source).__name__} has none (only none and sinusoid)"
    if sensor is not None:
        return "a [sensor] with pose noise has none"
    if actuator is not None:
        return "an [actuator] has none"
    from .kernels import RECORD

    covered = set(RECORD) | set(spec.signals) | {"x_ref", "y_ref", "theta_ref", "v_ref", "w_ref"}
    missing = sorted(set(names) - covered)
    if missing:
        return f"the signal(s) {missing} are not recorded by it"
    from .kernels import PLUGIN

    if code == PLUGIN:
        # A compiled form that does not compile is its author's error, never a quiet NumPy run.
        compile_law(spec)
    return None


def why_not_scenario(spec, scenario, names):
    """:func:`why_not` for every run of ``scenario`` (a batch checks it before any run starts).

    A batch's runs share the scenario's disturbance kind, sensor kind and actuator kind; the
    values that vary per run (amplitudes, seeds, lags) do not change whether the compiled loop
    applies.
    """
    from ..controllers.step import is_actuated
    from ..core.disturbance import make_disturbance

    sensor = None if scenario.sensor.kind == "none" else scenario.sensor
    actuator = scenario.actuator if is_actuated(scenario) else None
    source = make_disturbance(scenario.disturbance)
    return why_not(spec, source=source, sensor=sensor, actuator=actuator, names=names)


def resolve(kernel, spec, **run):
    """``"numpy"`` or ``"numba"``: the loop that runs for ``kernel`` (module docstring).

    ``run`` are the keywords of :func:`why_not`.

    Raises
    ------
    KernelError
        For an unknown ``kernel`` or ``$WMRCTL_KERNEL``, or for ``"numba"`` where it does not
        apply (naming why).
    """
    if check_kernel(kernel) == "auto":
        kernel = check_env()
    if kernel == "numpy":
        return "numpy"
    reason = why_not(spec, **run)
    if reason is None:
        return "numba"
    if kernel == "numba":
        raise KernelError(f"kernel 'numba' does not apply to this run: {reason}")
    return "numpy"


def _rows(value, run_shape, n=None):
    """``value`` broadcast over the runs, as contiguous rows: (R,) or (R, n)."""
    shape = run_shape if n is None else run_shape + (n,)
    flat = np.broadcast_to(np.asarray(value, dtype=float), shape)
    flat = flat.reshape((-1,) + shape[len(run_shape) :])
    return np.ascontiguousarray(flat)


def _law_params(b, law, run_shape):
    """The law's parameter vectors (R, P), in the order of ``kernels.LAW_PARAMS[law]``."""
    from ..controllers.fuzzy import lowpass_alpha
    from .kernels import LAW_PARAMS

    g, s = b.gains, b.setup
    derived = {
        "integral_bound": lambda: g["integral_limit"] * g["input_scale_iex"],
        "alpha": lambda: lowpass_alpha(g["velocity_filter"], s.dt),
        "literal": lambda: 1.0 if s.mode == "literal" else 0.0,
        "dt": lambda: s.dt,
    }
    columns = [derived[k]() if k in derived else g[k] for k in LAW_PARAMS[law]]
    return np.stack([_rows(c, run_shape) for c in columns], axis=-1)


def run(b, q0, z0, source, bound_sq, run_shape, times, ref_rows, names):
    """Run the compiled loop; returns the recorded signals and the divergence times.

    Parameters
    ----------
    b : wmrctl.controllers.binding.Binding
        The run's binding, its parameters as arrays (``Binding.as_arrays``).
    q0 : numpy.ndarray, shape run_shape + (3,)
        Initial poses.
    z0 : numpy.ndarray, shape run_shape + (n,)
        Initial controller states (the controller's ``initial_state``).
    source : NoDisturbance or Sinusoid
        The disturbance.
    bound_sq : numpy.ndarray or None
        Squared position-error bound [m²] per run; None for none.
    run_shape : tuple of int
    times : numpy.ndarray, shape (K,)
    ref_rows : numpy.ndarray, shape (K, 5)
        The reference ``x, y, theta, v, w`` at the samples.
    names : iterable of str
        The signals to record (others of :data:`~wmrctl.compiled.kernels.RECORD` are not kept).

    Returns
    -------
    signals : dict of str -> numpy.ndarray, shape (K,) + run_shape
        Those of ``names`` that the kernel records (:data:`wmrctl.compiled.kernels.RECORD` and
        the law's own signals), NaN after a divergence.
    diverged_at : numpy.ndarray, shape run_shape
        Time [s] of each run's divergence, NaN where none.
    """
    from . import kernels

    spec, p = b.spec, b.params
    law = _law_code(spec)
    n_runs = int(np.prod(run_shape, dtype=int))
    if law == kernels.PLUGIN:
        plug_step, plug_update = compile_law(spec)
        keys = spec.compiled.params
        # A law without parameters reads none: one placeholder column keeps the rows' type.
        columns = [_rows(b.gains[k], run_shape) for k in keys] or [np.zeros(n_runs)]
        params = np.stack(columns, axis=-1)
    else:
        plug_step, plug_update = _builtin_functions()
        params = _law_params(b, law, run_shape)
    if law in (kernels.FUZZY, kernels.FUZZY_NO_FF):
        s = b.setup
        centres, u1, q1, loga1 = (np.ascontiguousarray(a, dtype=float) for a in s.flc_v.constants())
        _, u2, q2, loga2 = (np.ascontiguousarray(a, dtype=float) for a in s.flc_w.constants())
    else:
        # No FLC: typed placeholders (one compiled signature serves both laws).
        u1 = u2 = np.zeros((1, 1))
        centres = q1 = q2 = loga1 = loga2 = np.zeros(1)
    if isinstance(source, Sinusoid):
        a_cos, a_sin, omega = (_rows(c, run_shape, 3) for c in source.coefficients())
    else:
        a_cos = a_sin = omega = np.zeros((n_runs, 3))
    # Only the signals asked for get a row of the record.
    columns = list(kernels.RECORD) + list(spec.signals)
    wanted = [c for c in columns if c in set(names)]
    slots = np.array([wanted.index(c) if c in wanted else -1 for c in columns], dtype=np.int64)
    # Run-major: a run's samples are contiguous where the kernel writes them one by one. Not
    # filled (a twentieth of a batch's time): the kernel writes every sample it reaches and
    # NaN in those a diverged run does not (kernels.unwritten).
    rec = np.empty((len(wanted), n_runs, times.size))
    bound = np.inf if bound_sq is None else bound_sq
    # A stateless law reads no state: one placeholder column keeps the rows' type.
    nz = z0.shape[-1]
    z_rows = _rows(z0, run_shape, nz) if nz else np.zeros((n_runs, 1))
    diverged = kernels.run(
        law, np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(ref_rows),
        b.scenario.simulation.dt, int(b.scenario.simulation.substeps), _rows(q0, run_shape, 3),
        z_rows, params, _rows(1.0 + p["plant_uncertainty"], run_shape),
        a_cos, a_sin, omega, _rows(b.v_max, run_shape), _rows(b.w_max, run_shape),
        _rows(bound, run_shape), u1, u2, centres, q1, q2, loga1, loga2, slots, rec,
        len(spec.signals), plug_step, plug_update,
    )  # fmt: skip
    shape = (times.size,) + tuple(run_shape)
    signals = {name: rec[i].T.reshape(shape) for i, name in enumerate(wanted)}
    return signals, diverged.reshape(run_shape)
