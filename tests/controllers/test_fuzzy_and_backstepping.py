"""Control laws and the closed loops they make."""

import numpy as np
import pytest

from wmrctl.controllers import fuzzy as law
from wmrctl.controllers.fuzzy import make_flcs
from wmrctl.engines.simulate import simulate

from ..conftest import max_abs, nominal, on_reference


def test_pose_velocity_recovers_the_held_command_exactly():
    """For a held (v, w) the pose change over a sample gives back v and w (arc, not chord)."""
    from wmrctl.core.plant import unicycle_step

    q0 = np.array([0.3, -0.1, 2.9])
    for v, w in [(0.4, 0.0), (0.5, 2.0), (-0.2, -3.0)]:
        q1 = unicycle_step(0.0, q0, np.array([v, w]), 0.01, 0.0, None, 4)
        v_hat, w_hat = law.pose_velocity(q0, q1, 0.01)
        assert v_hat == pytest.approx(v, abs=1e-12)
        assert w_hat == pytest.approx(w, abs=1e-12)


def test_fuzzy_feedback_sign_is_stabilising(paper):
    """Reference ahead (e_x > 0) speeds up; reference to its left (e_y > 0) turns it left."""
    flc_v, flc_w = make_flcs(paper.fuzzy)
    scale = paper.fuzzy.input_scale
    v, _ = law.fuzzy_feedback(np.array([0.1, 0, 0]), 0.0, flc_v, flc_w, 1.0, 1.0, scale)
    _, w = law.fuzzy_feedback(np.array([0, 0.1, 0]), 0.0, flc_v, flc_w, 1.0, 1.0, scale)
    _, w2 = law.fuzzy_feedback(np.array([0, 0, 0.1]), 0.0, flc_v, flc_w, 1.0, 1.0, scale)
    assert v > 0 and w > 0 and w2 > 0


def test_literal_velocity_error_is_the_previous_feedforward():
    """Read literally, v_e(k−1) = v_k(k−1) − v_fb(k−1) = v_ff(k−1) (eq. 8), as the notes say."""
    state = law.feedforward_update(np.zeros(3), np.array([0.7, 0.1]), np.array([0.5, 0.2]))
    assert law.velocity_error(state, np.zeros(3), 0.01, "literal") == (0.5, 0.2)


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
@pytest.mark.parametrize("kind", ["circle", "line"])
def test_zero_initial_error_stays_zero(paper, controller, kind):
    """Starting on the reference with Δ = 0 and d = 0, the error stays below 1e-6.

    With constant reference velocities the held command reproduces the reference motion exactly,
    so nothing but rounding can create an error. (On the lemniscate v_r and w_r vary within a
    sample and zero-order hold alone leaves a ~v_r·dt/2 lag, about 2 mm here: a property of
    sampled control, not of either law.)
    """
    sc = on_reference(nominal(paper, **{"reference": {"kind": kind}, "simulation.duration": 20.0}))
    result = simulate(sc, controller, engine="direct")
    assert result.ok
    assert max_abs(result.timeseries, ["e_x", "e_y", "e_theta"]) < 1e-6


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_both_controllers_converge_on_the_builtin_scenario(paper, controller):
    """From q(0) = 0 both laws pull the 0.7 m initial offset down to a few cm of tracking error.

    With the persistent disturbance and Δ = 0.1 the error cannot vanish; over the last 20 % of
    the run the world-frame RMS error must be below 5 cm and far below the initial offset.
    """
    result = simulate(paper, controller, engine="direct")
    m = result.metrics
    assert result.ok
    assert m["rmse_ss_err_x"] < 0.05 and m["rmse_ss_err_y"] < 0.05
    assert m["maxabs_err_x"] >= 0.5 - 1e-9
