"""What a controller's law reads and returns at one sample: :class:`Step` and :class:`Command`.

A law is ``law(step) -> Command`` and a state update ``update(step, sent) -> new state``. The
step holds every input of the sample under a name a control engineer reads without the docs;
everything broadcasts over a leading run axis (one run: ``error`` has shape (3,); a batch of R
runs: (R, 3)). The arrays are read-only views of the engine's own (a law that wrote into them
would change one engine's next sample only).

Both types are tuples underneath (:class:`typing.NamedTuple`): the engines build one step per
sample, and a tuple is the cheapest immutable object Python builds (a frozen dataclass costs
several times more per sample, measured). The reference sample reads the engine's row lazily.
Measured against the v1 calls on the shared 2-core machine (load 6-23, old and new alternated
in one session): ``control_step`` per call and the batch engine (fuzzy and backstepping, 1 and
1000 runs of 10 s) differ by less than the measurement's own scatter (±30 %), in both
directions.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from ..core.trajectory import ReferenceSample

__all__ = ["Command", "State", "Step", "reference_sample"]

_EMPTY: Mapping[str, Any] = MappingProxyType({})


class State:
    """A controller's state at one sample: the ``(..., n)`` array, its columns by name.

    ``state["int_e_x"]`` is the column named ``int_e_x`` in the controller's ``states``, a
    ``(...,)`` array; ``state.span("x_prev", "w_ff_prev")`` the columns from one name to
    another, both included, a ``(..., k)`` array; ``state.array`` the whole ``(..., n)`` array.

    Parameters
    ----------
    array : numpy.ndarray, shape (..., n)
        The state (read-only).
    index : mapping
        State name -> column (the controller's ``states``, in order).
    """

    __slots__ = ("array", "_index")

    def __init__(self, array, index):
        self.array = array
        self._index = index

    def __getitem__(self, name):
        return self.array[..., self._column(name)]

    def span(self, first, last):
        """Columns ``first`` to ``last`` (names, both included), shape (..., k)."""
        return self.array[..., self._column(first) : self._column(last) + 1]

    def _column(self, name):
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no state {name!r}; the states are {list(self._index)}") from None

    @property
    def names(self):
        """The state names, in column order."""
        return tuple(self._index)

    def __len__(self):
        return len(self._index)

    def __repr__(self):
        return f"State({dict(zip(self._index, np.moveaxis(self.array, -1, 0), strict=True))})"


class Step(NamedTuple):
    """The inputs of a controller's law at one sample.

    Attributes
    ----------
    t : float
        Sample time [s].
    dt : float
        Controller sample period [s] (0 for a continuous-time block, in a linearisation).
    error : numpy.ndarray, shape (..., 3)
        Posture error of eq. (4) in the robot frame: ``e_x`` along the robot's heading and
        ``e_y`` to its left [m] (the reference's position seen from the robot), ``e_theta`` =
        θ_r − θ wrapped to (−π, π] [rad].
    reference : wmrctl.core.trajectory.ReferenceSample
        The reference sample: ``x, y`` [m], ``theta`` [rad] (world frame), ``v`` [m/s], ``w``
        [rad/s] (floats: one reference for every run).
    pose : numpy.ndarray, shape (..., 3)
        Measured pose ``x, y`` [m], ``theta`` [rad] in the world frame.
    state : State
        The controller's state, columns by the names of its ``states``.
    gains : mapping
        The controller's gains: key -> float (one run) or (R,) array (a batch).
    setup : object
        What the controller's ``setup`` returned for this run.
    """

    t: float
    dt: float
    error: np.ndarray
    reference: ReferenceSample
    pose: np.ndarray
    state: State
    gains: Mapping[str, Any]
    setup: Any

    @property
    def e_x(self):
        """Along-track error [m] (positive: the reference is ahead), shape (...,)."""
        return self.error[..., 0]

    @property
    def e_y(self):
        """Cross-track error [m] (positive: the reference is to the left), shape (...,)."""
        return self.error[..., 1]

    @property
    def e_theta(self):
        """Heading error θ_r − θ [rad], shape (...,)."""
        return self.error[..., 2]


class Command(NamedTuple):
    """What a law returns: the commanded velocities and its logged signals.

    Attributes
    ----------
    v : float or numpy.ndarray
        Linear velocity [m/s], shape () or (R,) (one per run).
    w : float or numpy.ndarray
        Angular velocity [rad/s], shape () or (R,).
    logged : mapping
        The controller's own ``signals`` by name, each of shape () or (R,); every declared
        signal, no other.
    """

    v: Any
    w: Any
    logged: Mapping[str, Any] = _EMPTY


class _ReferenceRow(ReferenceSample):
    """A :class:`ReferenceSample` read from a ``(5,)`` row ``(x_r, y_r, θ_r, v_r, w_r)``.

    The fields are read from the row when asked for: building a sample per sample time costs
    one attribute write instead of five (this runs at every sample of every engine), and a law
    pays only for the fields it reads (each ``row[i]``, as v1's ``r[3]``, the same numbers).
    """

    x = property(lambda self: self.__dict__["_row"][0])
    y = property(lambda self: self.__dict__["_row"][1])
    theta = property(lambda self: self.__dict__["_row"][2])
    v = property(lambda self: self.__dict__["_row"][3])
    w = property(lambda self: self.__dict__["_row"][4])


def reference_sample(r, _new=object.__new__, _cls=_ReferenceRow):
    """The :class:`ReferenceSample` of a read-only ``(5,)`` row ``(x_r, y_r, θ_r, v_r, w_r)``."""
    sample = _new(_cls)
    sample.__dict__["_row"] = r
    return sample
