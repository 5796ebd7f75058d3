"""Everything wmrctl relies on in python-control beyond its public API, in one place.

* :class:`ClosedLoop` overrides ``InterconnectedSystem._compute_static_io`` and calls each
  subsystem's ``_out``, to solve the interconnection once per (t, x, u) with Gauss-Seidel passes
  (several times faster than python-control's Jacobi iteration, which dominates simulation time).
* :func:`as_closed_loop` turns the system ``control.interconnect`` returns into a ClosedLoop by
  assigning ``__class__`` (``interconnect`` has no hook for a subclass).
* :func:`jacobians` is ``control.linearize``'s finite-difference Jacobians (A, B, C, D) as
  arrays, computed by the same calls in the same order, without building the two
  ``StateSpace`` objects it returns (a tenth of its time), and with ``outputs=False`` without
  the output evaluations that a caller of A and B alone does not need.
* :func:`state_jacobian` is the same A with every perturbed state evaluated in one solve of
  the interconnection (:meth:`ClosedLoop.columns_update`: each block called once per pass on
  all columns), for loops whose blocks accept a trailing axis of columns, as the batch
  engine's do; other loops get :func:`jacobians`.

``tests/systems/test_compat.py`` checks that these private names still exist and behave as
assumed, so that a python-control upgrade that changes them fails loudly there, not with wrong
numbers.
"""

from __future__ import annotations

import re

import control as ct
import numpy as np

__all__ = [
    "COLUMNS_TOLERANCE",
    "ClosedLoop",
    "ColumnsUnsupported",
    "as_closed_loop",
    "jacobians",
    "state_jacobian",
    "system_name",
]

#: python-control (0.10) attributes this module uses.
PRIVATE_API = ("_compute_static_io", "_update_params", "_out", "_rhs", "_current_params")


def as_closed_loop(loop):
    """Make an ``InterconnectedSystem`` from ``control.interconnect`` a :class:`ClosedLoop`."""
    if not isinstance(loop, ct.InterconnectedSystem):
        raise TypeError(f"expected a control.InterconnectedSystem, got {type(loop).__name__}")
    loop.__class__ = ClosedLoop
    return loop


def jacobians(sys, x0, u0=0, t=0.0, params=None, eps=1e-6, outputs=True):
    """``control.linearize(sys, x0, u0, t=t, params=params, eps=eps)``'s matrices, as arrays.

    The same forward differences as python-control's ``NonlinearIOSystem.linearize`` (0.10),
    of the same ``_rhs`` / ``_out`` calls at the same points, so every entry is bit for bit
    that of ``control.linearize`` (``tests/systems/test_compat.py``); the two ``StateSpace``
    objects that ``control.linearize`` builds around them are not built. A system with its own
    ``linearize`` (a linear one) is linearised by it.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
    x0, u0 : array_like or scalar
        Operating point (states, inputs), as ``control.linearize`` takes them.
    t : float
        Time [s] of the operating point.
    params : dict, optional
        Parameter overrides, as for ``control.linearize``.
    eps : float
        Finite-difference step (python-control's default).
    outputs : bool
        False: only A and B (C and D are None). The blocks are pure, so the state-update
        differences do not depend on the output evaluations python-control makes between them.

    Returns
    -------
    A, B, C, D : numpy.ndarray or None
    """
    try:
        from control.nlsys import _find_size, _process_vector_argument
    except ImportError:  # python-control 0.10.0 has neither helper: its own linearize, whole
        lin = ct.linearize(sys, x0, u0, t=t, params=params, eps=eps)
        return lin.A, lin.B, (lin.C if outputs else None), (lin.D if outputs else None)

    if type(sys).linearize is not ct.NonlinearIOSystem.linearize:
        lin = sys.linearize(x0, u0, t=t, params=params, eps=eps)
        return lin.A, lin.B, (lin.C if outputs else None), (lin.D if outputs else None)
    x0, nstates = _process_vector_argument(x0, "x0", sys.nstates)
    u0, ninputs = _process_vector_argument(0 if u0 is None else u0, "u0", sys.ninputs)
    sys._update_params(params)
    if outputs:
        noutputs = _find_size(sys.noutputs, sys._out(t, x0, u0), "outputs")
    F0 = sys._rhs(t, x0, u0)
    H0 = sys._out(t, x0, u0) if outputs else None
    A = np.zeros((nstates, nstates))
    B = np.zeros((nstates, ninputs))
    C = np.zeros((noutputs, nstates)) if outputs else None
    D = np.zeros((noutputs, ninputs)) if outputs else None
    for i in range(nstates):
        dx = np.zeros((nstates,))
        dx[i] = eps
        A[:, i] = (sys._rhs(t, x0 + dx, u0) - F0) / eps
        if outputs:
            C[:, i] = (sys._out(t, x0 + dx, u0) - H0) / eps
    for i in range(ninputs):
        du = np.zeros((ninputs,))
        du[i] = eps
        B[:, i] = (sys._rhs(t, x0, u0 + du) - F0) / eps
        if outputs:
            D[:, i] = (sys._out(t, x0, u0 + du) - H0) / eps
    return A, B, C, D


#: Largest relative difference allowed between a column solve's base column and the plain
#: solve (:func:`state_jacobian`'s check that the blocks really work column by column).
COLUMNS_TOLERANCE = 1e-12


class ColumnsUnsupported(Exception):
    """A block of the loop does not evaluate a trailing axis of columns correctly."""


def state_jacobian(loop, x0, t=0.0, params=None, eps=1e-6):
    """``jacobians(loop, x0, [], t, params, eps, outputs=False)[0]``, all columns at once.

    The same forward differences at the same points: the state ``x0`` and ``x0 + eps e_i``
    for every i, stacked as the columns of one (n, n + 1) array and passed through the
    interconnection in one Gauss-Seidel solve and one state update
    (:meth:`ClosedLoop.columns_update`), instead of n + 1 solves of one state each. Every
    block is called once per pass on all columns, which is what makes it an order of
    magnitude faster for the sampled-stability check (a 15-state loop: 16 solves per
    sample in one).

    The blocks must treat a leading axis as independent columns, as they treat runs in the
    batch engine. That is checked, not assumed: on a loop's first call the base column must
    equal the plain one-state update (:data:`COLUMNS_TOLERANCE`, relative), and the loop
    remembers the outcome. When it does not, when a block raises or returns another shape,
    when a column is not finite, or when the loop cannot be solved by columns (a block that
    is not a ``NonlinearIOSystem``, a user plug-in written for one run), the result is
    :func:`jacobians`' own A, so that :class:`~wmrctl.core.exceptions.DivergedError` is raised
    only where the plain path raises it.

    The entries equal :func:`jacobians`' to rounding: NumPy's vectorised transcendental
    functions and BLAS sums may differ in the last bit of an update from the one-state call,
    i.e. ~1e-10 in an entry of A after the division by ``eps``
    (``tests/systems/test_compat.py``).

    Parameters
    ----------
    loop : ClosedLoop
    x0 : array_like
        The loop's state (n,) at the operating point (no external inputs).
    t : float
        Time [s].
    params : dict, optional
        Parameter overrides, as for ``control.linearize``.
    eps : float
        Finite-difference step (python-control's default).

    Returns
    -------
    numpy.ndarray, shape (n, n)
    """
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    n = x0.size
    if not isinstance(loop, ClosedLoop) or loop.ninputs:
        return jacobians(loop, x0, [], t=t, params=params, eps=eps, outputs=False)[0]
    loop._update_params(params)
    columns = x0[:, None] + np.hstack([np.zeros((n, 1)), np.diag(np.full(n, eps))])
    checked = loop._columns_checked
    try:
        with np.errstate(all="ignore"):
            F = None if checked is False else loop.columns_update(t, columns)
    except Exception:  # noqa: BLE001 - any failure on columns: the plain path decides
        F = None
    if F is not None and F.shape == (n, n + 1) and np.isfinite(F).all():
        if checked:
            return (F[:, 1:] - F[:, :1]) / eps
        F0 = loop._rhs(t, x0, np.zeros(0))
        if np.all(np.abs(F[:, 0] - F0) <= COLUMNS_TOLERANCE * (1.0 + np.abs(F0))):
            loop._columns_checked = True
            return (F[:, 1:] - F[:, :1]) / eps
    if checked is None:
        loop._columns_checked = False  # this loop's blocks do not take columns: do not retry
    return jacobians(loop, x0, [], t=t, params=params, eps=eps, outputs=False)[0]


def _columns(values, rows, k):
    """A block's outputs as (k, rows); a column-free (rows,) result is broadcast."""
    values = np.asarray(values, dtype=float)
    if values.shape == (k, rows):
        return values
    if values.shape == (rows,):
        # Only a block that does not depend on x and u answers so (the reference).
        return np.broadcast_to(values, (k, rows))
    raise ColumnsUnsupported(f"block output of shape {values.shape}, expected ({k}, {rows})")


def system_name(text):
    """A valid python-control system name made from free text (a scenario's name, say).

    python-control refuses a ``.`` in a system name (it separates system and signal) and
    prints names in tables; keep letters, digits, ``_`` and ``-``, map everything else to ``_``,
    and bound the length.
    """
    name = re.sub(r"[^0-9A-Za-z_-]+", "_", str(text)).strip("_") or "loop"
    return name[:80]


class ClosedLoop(ct.InterconnectedSystem):
    """An ``InterconnectedSystem`` that solves its interconnection once per (t, x, u).

    For a discrete system ``control.input_output_response`` asks for the output and then the
    state update at the same (t, x, u); each call re-runs the fixed-point pass over all blocks
    (python-control's ``_compute_static_io``), which dominates the simulation time. The blocks
    are pure, so the second solve would return the first one's signals: reuse them. Parameter
    updates clear the cache.
    """

    _static_key = None
    _static_value = None

    def _update_params(self, params):
        self._static_key = None
        super()._update_params(params)

    def _compute_static_io(self, t, x, u):
        key = (t, np.asarray(x).tobytes(), np.asarray(u).tobytes())
        if key != self._static_key:
            self._static_value = self._gauss_seidel(t, x, u)
            self._static_key = key
        return self._static_value

    def _gauss_seidel(self, t, x, u):
        """Solve the interconnection like python-control, but propagate within a pass.

        python-control's fixed-point iteration (Jacobi: every block sees the previous pass's
        signals) needs depth + 1 passes over all blocks; updating the inputs after each block
        (Gauss-Seidel) settles a loop whose blocks are listed in causal order in one pass, plus
        one pass to confirm nothing changes. Without an algebraic loop both reach the same
        unique solution; with one, both raise the same error.

        The blocks are pure, so a block whose inputs are bit for bit those of its last call in
        this solve would return the same outputs: it is not called again, and the inputs are
        not recomputed after a block whose outputs did not change. The signals are those of
        the plain Gauss-Seidel passes, bit for bit; the confirmation pass then calls only the
        blocks fed back from later ones (the plant), not all of them.
        """
        layout = self._layout
        if layout is None or layout.syslist is not self.syslist:
            layout = self._layout = _block_layout(self)
        noutputs = layout.noutputs
        connect_map = self.connect_map
        external = np.dot(self.input_map, u)
        ulist = external.copy()
        ylist = np.zeros((noutputs + layout.ninputs,))
        seen = [None] * len(layout.blocks)  # the input bytes of each block's last call
        # True once ulist is connect_map @ ylist + external of the current ylist (the plain
        # passes recompute it after every block with outputs; then it would not change).
        fresh = False
        for _ in range(len(layout.blocks) + 1):
            start = ulist.copy()
            for k, (sys, xs, us, ys) in enumerate(layout.blocks):
                ui = ulist[us]
                key = ui.tobytes()
                if key == seen[k]:
                    if ys is not None and not fresh:
                        ulist = connect_map @ ylist[:noutputs] + external
                        fresh = True
                    continue
                seen[k] = key
                ysys = sys._out(t, x[xs], ui).reshape((-1,))
                if ys is None:
                    continue
                if fresh and ylist[ys].tobytes() == ysys.tobytes():
                    continue
                ylist[ys] = ysys
                ulist = connect_map @ ylist[:noutputs] + external
                fresh = True
            if (ulist == start).all():
                ylist[noutputs:] = ulist
                return ulist, ylist
        raise RuntimeError("algebraic loop detected")

    def columns_update(self, t, columns):
        """The state update ``_rhs(t, x, [])`` of every column x of ``columns`` (n, k) at once.

        Plain Gauss-Seidel passes (as :meth:`_gauss_seidel`, without its skipping, which
        changes no value) over the blocks' own update and output functions, each called once
        per pass with states and inputs of shape (k, rows): the columns on the leading axis,
        as the batch engine puts its runs. For :func:`state_jacobian`, which checks the
        result; raises :class:`ColumnsUnsupported` for a block it cannot call so.
        """
        layout = self._layout
        if layout is None or layout.syslist is not self.syslist:
            layout = self._layout = _block_layout(self)
        for sys, _, _, _ in layout.blocks:
            if not isinstance(sys, ct.NonlinearIOSystem) or isinstance(
                sys, ct.InterconnectedSystem
            ):
                raise ColumnsUnsupported(f"block {sys.name!r} is not a NonlinearIOSystem")
        states = np.ascontiguousarray(np.asarray(columns, dtype=float).T)
        k = states.shape[0]
        to_inputs = np.ascontiguousarray(self.connect_map.T)
        ylist = np.zeros((k, layout.noutputs))
        # No external inputs; added as _gauss_seidel adds them (0.0 + -0.0 is 0.0).
        external = np.zeros((k, layout.ninputs))
        ulist = external.copy()
        for _ in range(len(layout.blocks) + 1):
            start = ulist.copy()
            for sys, xs, us, ys in layout.blocks:
                if ys is None:
                    continue
                x, u = states[:, xs], ulist[:, us]
                if sys.outfcn is None:
                    y = x[:, : sys.noutputs]
                else:
                    y = sys.outfcn(t, x, u, sys._current_params)
                ylist[:, ys] = _columns(y, sys.noutputs, k)
                ulist = ylist @ to_inputs + external
            if (ulist == start).all():
                break
        else:
            raise RuntimeError("algebraic loop detected")
        update = np.empty_like(states)
        for sys, xs, us, _ in layout.blocks:
            if sys.nstates:
                value = sys.updfcn(t, states[:, xs], ulist[:, us], sys._current_params)
                update[:, xs] = _columns(value, sys.nstates, k)
        return update.T

    _layout = None
    #: :func:`state_jacobian`'s verdict on this loop: None (not tried), True, False.
    _columns_checked = None


class _Layout:
    """Where each subsystem's states, inputs and outputs sit in the interconnection's vectors."""

    def __init__(self, syslist, blocks, ninputs, noutputs):
        self.syslist = syslist
        self.blocks = blocks
        self.ninputs = ninputs
        self.noutputs = noutputs


def _block_layout(loop):
    """The slices of :meth:`ClosedLoop._gauss_seidel`, once per system (they never change)."""
    ninputs, noutputs = loop.connect_map.shape
    blocks = []
    state_index, input_index, output_index = 0, 0, 0
    for sys in loop.syslist:
        xs = slice(state_index, state_index + sys.nstates)
        us = slice(input_index, input_index + sys.ninputs)
        ys = slice(output_index, output_index + sys.noutputs) if sys.noutputs else None
        blocks.append((sys, xs, us, ys))
        state_index += sys.nstates
        input_index += sys.ninputs
        output_index += sys.noutputs
    return _Layout(loop.syslist, tuple(blocks), ninputs, noutputs)
