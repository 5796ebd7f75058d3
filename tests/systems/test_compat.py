"""python-control's private API that wmrctl relies on (wmrctl/systems/compat.py) still behaves.

If a python-control release renames or changes these, this file fails loudly, instead of the
simulation silently falling back to the slow path or giving other numbers.
"""

import control as ct
import numpy as np

from wmrctl.systems import compat
from wmrctl.systems.diagram import closed_loop, initial_state


def test_the_private_names_exist():
    """InterconnectedSystem still has _compute_static_io and _update_params; blocks have _out."""
    for name in ("_compute_static_io", "_update_params"):
        assert callable(getattr(ct.InterconnectedSystem, name, None)), name
    sys = ct.nlsys(None, lambda t, x, u, p: u, inputs=1, outputs=1, dt=0.1)
    assert callable(getattr(sys, "_out", None))


def test_the_gauss_seidel_solve_equals_python_controls_own(short):
    """ClosedLoop's one-pass solve returns the same signals as python-control's fixed point."""
    loop = closed_loop(short, "fuzzy")
    assert isinstance(loop, compat.ClosedLoop)
    x0 = initial_state(short, "fuzzy", loop)
    ours = loop._compute_static_io(0.0, x0, np.zeros(0))
    theirs = ct.InterconnectedSystem._compute_static_io(loop, 0.0, x0, np.zeros(0))
    for a, b in zip(ours, theirs, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_system_names_made_from_free_text_are_valid():
    """Any text becomes a name python-control accepts (no '.', bounded length, non-empty)."""
    for text in ("run 1.5", "a/b.c", "ünïcode ✓", "", "x" * 500, "line\nbreak", "..."):
        name = compat.system_name(text)
        assert name and "." not in name and len(name) <= 80
        ct.nlsys(None, lambda t, x, u, p: u, inputs=1, outputs=1, name=name)
