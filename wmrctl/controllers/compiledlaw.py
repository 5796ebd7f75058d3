"""A controller's law in a form numba compiles: how a plug-in opts into the compiled loop.

The compiled direct loop (:mod:`wmrctl.compiled`, the ``fast`` extra) runs the built-ins it
knows by their own numba transcriptions. A plug-in opts in by giving its
:class:`~wmrctl.controllers.Controller` a ``compiled=CompiledLaw(...)``: two plain Python
functions of scalars and flat float arrays, written in the subset of Python numba compiles
(``math``, NumPy on arrays, no dicts, objects or closures), which wmrctl compiles with
``numba.cfunc`` when numba is installed (cached on disk beside the plug-in's file). The NumPy
``law``/``update`` stay the reference and every other engine's law: the compiled form must give
the same numbers (docs/engines.md, "A plug-in's compiled form", shows the test to write).

This module only describes and checks the form; it never imports numba, so a plug-in with a
compiled form loads, and runs on NumPy, where numba is not installed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["STEP_ARGUMENTS", "UPDATE_ARGUMENTS", "CompiledLaw"]

#: Arguments of ``step`` in order: time [s], sample period [s], the pose the law reads
#: (x [m], y [m], θ [rad]), the posture error of eq. (4) (e_x [m], e_y [m], e_θ [rad]), the
#: reference's velocities (v_r [m/s], w_r [rad/s]) and three float64 arrays: the state ``z``,
#: the parameters ``p`` (``params`` in order) and ``out`` (one slot per logged signal).
STEP_ARGUMENTS = ("t", "dt", "x", "y", "theta", "e_x", "e_y", "e_theta", "v_ref", "w_ref",
                  "z", "p", "out")  # fmt: skip

#: Arguments of ``update``: as ``step``'s, with the command sent (after the ``[robot]``
#: limits: v [m/s], w [rad/s]) instead of the reference's velocities.
UPDATE_ARGUMENTS = ("t", "dt", "x", "y", "theta", "e_x", "e_y", "e_theta", "v", "w",
                    "z", "p", "out")  # fmt: skip


@dataclass(frozen=True)
class CompiledLaw:
    """The numba form of a controller's ``law`` and ``update`` (opt-in; see the module).

    Parameters
    ----------
    step : callable
        ``step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out) -> (v, w)``:
        the command [m/s], [rad/s] at one sample, as ``law`` computes it. It writes each of
        the controller's ``signals`` into ``out`` (in their order) and reads its state from
        ``z`` (``states`` in order; one unused slot for a stateless law).
    update : callable, optional
        ``update(t, dt, x, y, theta, e_x, e_y, e_theta, v, w, z, p, out)``: writes the state
        after the sample into ``z``, in place, from the command ``v, w`` actually sent and
        ``out`` as ``step`` left it. Required when the controller has ``states``.
    params : tuple of str, optional
        The gains ``p`` holds, in order: names of the controller's per-run gains (its
        config's numeric keys, ``{key}_{component}`` for an array key's component). They may
        differ run by run in a batch, as the NumPy law's gains do.

    Notes
    -----
    Functions ``step`` calls must be ``numba.njit`` functions themselves. Without numba
    installed nothing is compiled and the controller runs on NumPy.
    """

    step: Callable
    update: Callable | None = None
    params: tuple[str, ...] = ()

    def problems(self, *, states, gains):
        """What breaks the contract, for :class:`~wmrctl.controllers.Controller` to refuse.

        Parameters
        ----------
        states : tuple of str
            The controller's state names.
        gains : collection of str
            Its per-run gain names.

        Returns
        -------
        list of str
            One phrase per problem (empty when the form is well made).
        """
        found = []
        if not callable(self.step):
            found.append("compiled.step must be a function step(t, dt, x, y, ...) -> (v, w)")
        if self.update is not None and not callable(self.update):
            found.append("compiled.update must be a function or None")
        if states and self.update is None:
            found.append("compiled.update is required for a controller with states")
        params = self.params
        if not isinstance(params, (tuple, list)) or not all(isinstance(k, str) for k in params):
            found.append(f"compiled.params must be a tuple of gain names, got {params!r}")
        else:
            unknown = [k for k in params if k not in gains]
            if unknown:
                found.append(
                    f"compiled.params {unknown} are not per-run gains (those are: "
                    f"{', '.join(sorted(gains)) or 'none'})"
                )
        return found
