"""A one-entry cache for pure block outputs (python-control evaluates them repeatedly)."""

from __future__ import annotations

import operator


class LastValue:
    """One-entry cache of a pure block output keyed by ``(t, x, u[:n_used], own params)``.

    ``n_used`` leaves out trailing inputs that only the state update reads (the feed-forward's
    ``v, w``), so that their settling during python-control's fixed-point passes does not
    force a recomputation.
    """

    def __init__(self, fn, keys=(), n_used=None):
        self.fn = fn
        self._params = operator.itemgetter(*keys) if keys else (lambda p: ())
        self.n_used = n_used
        self.key = None
        self.value = None

    def __call__(self, t, x, u, params):
        key = (t, x.shape, x.tobytes(), u[..., : self.n_used].tobytes(), self._params(params))
        if key != self.key:
            self.value = self.fn(t, x, u, params)
            self.key = key
        return self.value
