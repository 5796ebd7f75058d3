"""The verdict of a ratio proposed / baseline and its interval, shared by bench v1 and v2.

:func:`verdict` decides it (:mod:`wmrctl.bench.claims`, :mod:`wmrctl.bench.claims_v2`);
:class:`BenchReportError` is their one-line error for an unusable result folder.
"""

from __future__ import annotations

# Documented where they are exported, wmrctl.bench.claims (one manual entry for one name).
__all__: list[str] = []

#: The verdicts of the proposed controller against the baseline.
VERDICTS = ("better", "worse", "not distinguishable")


class BenchReportError(ValueError):
    """A ``--bench`` folder that is not a usable bench result (one line saying why)."""


def verdict(lo, hi) -> str:
    """The verdict of a ratio proposed / baseline with the interval ``[lo, hi]``.

    Returns
    -------
    str
        ``better`` when the whole interval lies below 1, ``worse`` when it lies above 1,
        ``not distinguishable`` otherwise.
    """
    if hi < 1.0:
        return "better"
    if lo > 1.0:
        return "worse"
    return "not distinguishable"


# Documented where they are exported (wmrctl.bench.claims, as before this module existed): one
# manual entry for one name.
BenchReportError.__module__ = "wmrctl.bench.claims"
verdict.__module__ = "wmrctl.bench.claims"
