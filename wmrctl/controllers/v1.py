"""The v1 plug-in signatures, kept working for one release through adapters.

v1 wrote ``law(t, e, r, q, z, g, s) -> (v_cmd, w_cmd, logged)`` and ``update(t, e, r, q, z, u,
logged, g, s) -> z_next`` with the reference as a bare ``(5,)`` array; v2 writes
``law(step) -> Command`` and ``update(step, sent) -> new state`` (:mod:`.signals`). Which one a
function is follows from its signature (seven, resp. nine, positional parameters: v1); a v1
function is wrapped here, and :class:`~wmrctl.controllers.Controller` warns once
(``FutureWarning``) naming what to change.
"""

from __future__ import annotations

import inspect

import numpy as np

from .signals import Command

__all__ = ["V1_LAW", "V1_UPDATE", "is_v1", "law_from_v1", "update_from_v1"]

#: What a v1 function looks like, for the warning.
V1_LAW = "law(t, e, r, q, z, g, s)"
V1_UPDATE = "update(t, e, r, q, z, u, logged, g, s)"


def is_v1(fn, n_v1):
    """Whether ``fn`` takes the v1 arguments: ``n_v1`` positional parameters (or more).

    A function whose signature cannot be read (a built-in) or that takes ``*args`` is v2.
    """
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):
        return False
    kinds = [p.kind for p in params]
    if inspect.Parameter.VAR_POSITIONAL in kinds:
        return False
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(k in positional for k in kinds) >= n_v1


def _row(reference):
    # The engine's row itself when the step was built from one (v1's r, read-only).
    row = reference.__dict__.get("_row")
    if row is not None:
        out = row.view()
        out.setflags(write=False)
        return out
    row = np.array(
        [reference.x, reference.y, reference.theta, reference.v, reference.w], dtype=float
    )
    row.setflags(write=False)
    return row


def law_from_v1(law):
    """``law(step) -> Command`` calling the v1 ``law(t, e, r, q, z, g, s)``."""

    def v1_law(step):
        out = law(step.t, step.error, _row(step.reference), step.pose, step.state.array,
                  step.gains, step.setup)  # fmt: skip
        # Anything but (v, w, logged) goes on unchanged: the check of every sample names it.
        return Command(*out) if type(out) is tuple and len(out) == 3 else out

    v1_law.__wrapped__ = law
    return v1_law


def update_from_v1(update):
    """``update(step, sent) -> z_next`` calling the v1 :data:`V1_UPDATE`."""

    def v1_update(step, sent):
        return update(step.t, step.error, _row(step.reference), step.pose, step.state.array,
                      (sent.v, sent.w), sent.logged, step.gains, step.setup)  # fmt: skip

    v1_update.__wrapped__ = update
    return v1_update
