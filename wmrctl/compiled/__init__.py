"""The compiled kernel of the direct loop (numba, the optional ``fast`` extra).

``pip install "wmrctl[fast]"`` adds numba; the direct engine then runs the built-in
controllers that have a compiled form (``fuzzy``, ``backstepping``, the ablations
``fuzzy_no_ff`` and ``backstepping_eq9``, and ``linear``) through one compiled loop
(:mod:`wmrctl.compiled.kernels`) instead of one NumPy step per sample, about a hundred times
faster, with the same numbers to 1e-9 (tested on every signal). Without numba, or where the
compiled form does not apply (:func:`wmrctl.compiled.loop.why_not` says why), the NumPy loop
runs, which stays the reference. :mod:`wmrctl.compiled.loop` decides and runs; this package's
import does not import numba.
"""
