"""A stand-in for ``numba.njit`` when numba is not installed (the ``fast`` extra is optional).

:mod:`wmrctl.compiled.kernels` then imports with plain Python functions, for the manual and the
docstring checks; they never run (:func:`wmrctl.compiled.loop.why_not` refuses without numba).
"""


def njit(*args, **kwargs):
    """Return the decorated function unchanged (``@njit(cache=True, ...)``'s stand-in)."""
    return lambda fn: fn
