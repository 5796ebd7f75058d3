"""python-control's private API that wmrctl relies on (wmrctl/systems/compat.py) still behaves.

If a python-control release renames or changes these, this file fails loudly, instead of the
simulation silently falling back to the slow path or giving other numbers.
"""

import control as ct
import numpy as np
import pytest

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


def _plain_gauss_seidel(loop, t, x, u):
    """The Gauss-Seidel passes as written before the skips: every block, every pass."""
    ninputs, noutputs = loop.connect_map.shape
    external = np.dot(loop.input_map, u)
    ulist = external.copy()
    ylist = np.zeros((noutputs + ninputs,))
    calls = 0
    for _ in range(len(loop.syslist) + 1):
        start = ulist.copy()
        state_index, input_index, output_index = 0, 0, 0
        for sys in loop.syslist:
            ysys = sys._out(
                t,
                x[state_index : state_index + sys.nstates],
                ulist[input_index : input_index + sys.ninputs],
            )
            calls += 1
            ylist[output_index : output_index + sys.noutputs] = ysys.reshape((-1,))
            if sys.noutputs:
                ulist = loop.connect_map @ ylist[:noutputs] + external
            state_index += sys.nstates
            input_index += sys.ninputs
            output_index += sys.noutputs
        if (ulist == start).all():
            ylist[noutputs:] = ulist
            return (ulist, ylist), calls
    raise RuntimeError("algebraic loop detected")


def test_the_solve_that_skips_unchanged_blocks_is_bit_for_bit_the_plain_passes(short):
    """Not calling a block whose inputs are bit for bit those of its last call (nor recomputing
    the inputs after a block whose outputs did not change) gives the signals of the plain
    Gauss-Seidel passes bit for bit, on perturbed states of both built-in loops, with fewer
    block calls."""
    rng = np.random.default_rng(7)
    for controller in ("fuzzy", "backstepping"):
        loop = closed_loop(short, controller)
        x0 = initial_state(short, controller, loop)
        calls = []
        for sys in loop.syslist:
            sys._out = _counted(sys._out, calls)
        for k in range(20):
            x = x0 + 0.05 * rng.standard_normal(x0.shape)
            t = 0.01 * k
            calls.clear()
            ours = loop._gauss_seidel(t, x, np.zeros(0))
            mine = len(calls)
            plain, n_plain = _plain_gauss_seidel(loop, t, x, np.zeros(0))
            for a, b in zip(ours, plain, strict=True):
                assert a.tobytes() == b.tobytes()
            assert mine < n_plain


def _counted(out, calls):
    def wrapped(t, x, u):
        calls.append(1)
        return out(t, x, u)

    return wrapped


def test_jacobians_are_control_linearize_bit_for_bit(short):
    """compat.jacobians (control.linearize's forward differences without its StateSpace) gives
    python-control's A, B, C, D bit for bit: on the closed loop (states only, no inputs) at a
    state off the operating point, and on a controller block (states and inputs); with
    outputs=False its A and B are the same arrays and C, D are not computed."""
    from wmrctl.systems import blocks

    loop = closed_loop(short, "fuzzy")
    x0 = initial_state(short, "fuzzy", loop) + 0.01 * np.arange(loop.nstates)
    lin = ct.linearize(loop, x0, [], t=0.5, params={"plant_uncertainty": 0.0})
    A, B, C, D = compat.jacobians(loop, x0, [], t=0.5, params={"plant_uncertainty": 0.0})
    for ours, theirs in zip((A, B, C, D), (lin.A, lin.B, lin.C, lin.D), strict=True):
        assert ours.shape == theirs.shape
        assert ours.tobytes() == np.asarray(theirs, float).tobytes()
    A2, B2, C2, D2 = compat.jacobians(loop, x0, [], t=0.5, params={"plant_uncertainty": 0.0},
                                      outputs=False)  # fmt: skip
    assert A2.tobytes() == A.tobytes() and B2.tobytes() == B.tobytes()
    assert C2 is None and D2 is None

    plant = next(b for b in loop.syslist if b.name == "plant")
    continuous = blocks.continuous_plant_block({"plant_uncertainty": 0.1})
    for sys in (plant, continuous):
        n, m = sys.nstates, sys.ninputs
        xs, us = 0.1 + 0.2 * np.arange(n), 0.3 + 0.1 * np.arange(m)
        lin = ct.linearize(sys, xs, us, t=1.25)
        got = compat.jacobians(sys, xs, us, t=1.25)
        for ours, theirs in zip(got, (lin.A, lin.B, lin.C, lin.D), strict=True):
            assert ours.tobytes() == np.asarray(theirs, float).tobytes()


def _checked_loop(scenario, controller):
    """The nominal closed loop the stability check linearises, and a state off perfect tracking."""
    from wmrctl.systems.stability import nominal

    loop = closed_loop(nominal(scenario), controller)
    x0 = initial_state(nominal(scenario), controller, loop) + 0.01 * np.arange(loop.nstates)
    return loop, x0


def test_the_column_jacobian_is_control_linearizes_for_every_builtin(short):
    """state_jacobian (all perturbed states in one solve) gives control.linearize's A to rounding
    (1e-8: a last-bit difference in an update, divided by eps = 1e-6) for every built-in
    controller, with and without a first-order actuator, and does so on the column path
    (the loop remembers that its blocks take columns), not by falling back to the plain one."""
    from wmrctl.registry import controllers
    from wmrctl.scenario import with_overrides

    lagged = with_overrides(short, {"actuator": {"kind": "first_order",
                                                 "time_constant": [0.05, 0.07]}})  # fmt: skip
    params = {"plant_uncertainty": 0.0}
    for scenario in (short, lagged):
        for spec in controllers():
            loop, x0 = _checked_loop(scenario, spec)
            for t in (0.5, 3.0):
                A = compat.jacobians(loop, x0, [], t=t, params=params, outputs=False)[0]
                A_columns = compat.state_jacobian(loop, x0, t=t, params=params)
                np.testing.assert_allclose(A_columns, A, rtol=0, atol=1e-8, err_msg=spec.name)
            assert loop._columns_checked is True, spec.name


@pytest.mark.parametrize("failure", ["raises", "wrong_numbers", "wrong_shape", "not_finite"])
def test_a_loop_whose_blocks_fail_on_columns_gets_the_plain_jacobian(short, monkeypatch, failure):
    """When the column solve raises, returns numbers that differ from the plain update (a block
    that mixes columns), another shape, or a non-finite column, state_jacobian returns
    control.linearize's A bit for bit and the loop does not try columns again. (A registered
    controller's law is checked to treat runs independently, docs/adding-a-controller.md, so
    this is the safety net, not the rule.)"""
    solve = compat.ClosedLoop.columns_update

    def broken(self, t, columns):
        if failure == "raises":
            raise ValueError("a block refuses columns")
        F = solve(self, t, columns)
        if failure == "wrong_numbers":
            return F + 1e-9
        if failure == "wrong_shape":
            return F[:, :-1]
        F[0, -1] = np.nan
        return F

    monkeypatch.setattr(compat.ClosedLoop, "columns_update", broken)
    loop, x0 = _checked_loop(short, "fuzzy")
    params = {"plant_uncertainty": 0.0}
    for t in (0.5, 1.0):
        A = compat.jacobians(loop, x0, [], t=t, params=params, outputs=False)[0]
        assert compat.state_jacobian(loop, x0, t=t, params=params).tobytes() == A.tobytes()
    assert loop._columns_checked is False
