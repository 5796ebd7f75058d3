"""``"; did you mean 'x'?"``: the hint of every "unknown name" message (a leaf).

For controllers (:mod:`wmrctl.registry`), sections, keys and kinds (:mod:`wmrctl.scenario.io`).
"""

from __future__ import annotations


def suggest(name, choices):
    """``"; did you mean 'x'?"`` for the choice closest to ``name`` (case and typos), or "".

    For every "unknown name" message: controllers, sections, keys, kinds.
    """
    import difflib

    choices = [str(c) for c in choices]
    text = str(name)
    same_case = [c for c in choices if c.lower() == text.lower()]
    if same_case:
        return f"; did you mean {same_case[0]!r}?"
    lowered = {c.lower(): c for c in choices}
    close = difflib.get_close_matches(text.lower(), list(lowered), n=1, cutoff=0.7)
    return f"; did you mean {lowered[close[0]]!r}?" if close else ""
