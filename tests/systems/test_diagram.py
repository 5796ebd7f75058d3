"""The Fig. 3 interconnection: wiring, and equality with the direct loop over the same blocks."""

import io
from contextlib import redirect_stdout

import control as ct
import numpy as np
import pytest

from wmrctl import closed_loop, initial_state, simulate
from wmrctl.scenario import with_overrides


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_closed_loop_is_a_discrete_interconnection_with_named_signals(paper, controller):
    """The loop is an InterconnectedSystem at the controller's dt, wired by signal name."""
    loop = closed_loop(paper, controller)
    assert isinstance(loop, ct.InterconnectedSystem)
    assert loop.dt == paper.simulation.dt
    assert loop.ninputs == 0
    names = {s.name for s in loop.syslist}
    expected = {"reference", "disturbance", "plant", "error", "limiter"}
    expected |= {"feedforward", "fuzzy", "sum"} if controller == "fuzzy" else {"backstepping"}
    assert names == expected
    buf = io.StringIO()
    with redirect_stdout(buf):
        ct.connection_table(loop, show_names=True)
    table = buf.getvalue()
    assert "e_theta" in table and "plant" in table
    assert len(initial_state(paper, controller, loop)) == loop.nstates


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"fuzzy.velocity_error": "literal", "disturbance": {"kind": "noise", "seed": 3}},
        {"robot.v_max": 0.4, "robot.w_max": 1.5, "reference": {"kind": "circle"}},
    ],
    ids=["paper", "literal-noise", "saturated-circle"],
)
def test_interconnect_equals_direct_loop(paper, controller, overrides):
    """``control.input_output_response`` of the interconnection equals the direct loop (1e-9)."""
    sc = with_overrides(paper, {"simulation.duration": 4.0, **overrides})
    a = simulate(sc, controller, engine="interconnect").timeseries
    b = simulate(sc, controller, engine="direct").timeseries
    assert list(a.columns) == list(b.columns)
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy(), rtol=0, atol=1e-9)


def test_saturation_is_honoured(paper):
    """With robot limits the commands sent to the plant never exceed them."""
    sc = with_overrides(paper, {"simulation.duration": 4.0, "robot.v_max": 0.3, "robot.w_max": 1.0})
    ts = simulate(sc, "backstepping", engine="direct").timeseries
    assert ts["v"].abs().max() <= 0.3 and ts["w"].abs().max() <= 1.0
    assert ts["v_cmd"].abs().max() > 0.3  # the limit was actually active
