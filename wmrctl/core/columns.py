"""Block outputs stacked on the last axis, for one state or a leading axis of columns.

The python-control blocks (:mod:`wmrctl.systems.blocks`, the paper controller's Fig. 3 blocks)
return their outputs as one vector; the sampled-stability check passes a leading axis of
columns through the same functions (:meth:`wmrctl.systems.compat.ClosedLoop.columns_update`),
as the batch engine passes runs, and gets ``(k, n)`` back.
"""

from __future__ import annotations

import numpy as np


def rows(values):
    """Stack output values on the last axis: ``(n,)`` for scalars, ``(k, n)`` for k columns.

    For scalars the same numbers as ``np.array(values, dtype=float)``.
    """
    arrays = [np.asarray(v, dtype=float) for v in values]
    if all(a.ndim == 0 for a in arrays):
        # One state (the interconnect engine, every sample): skip the broadcast and stack.
        return np.array(arrays, dtype=float)
    return np.stack(np.broadcast_arrays(*arrays), axis=-1)
