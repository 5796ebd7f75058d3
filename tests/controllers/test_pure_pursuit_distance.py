"""Pure pursuit with a look-ahead distance (``lookahead_mode = "distance"``): the distance used is
the gain, never the L_min clamp; zero error stays zero and a circle is tracked; the engines
agree; the bounds keep the look-ahead above the minimum; the default (time) mode and its
search space are unchanged."""

import numpy as np
import pytest

import wmrctl
from wmrctl import simulate, with_overrides
from wmrctl.analysis.tuning import parameters
from wmrctl.controllers import get_controller
from wmrctl.controllers.pure_pursuit import MIN_LOOKAHEAD_DISTANCE, distance_point
from wmrctl.engines.batch import case_scenario, run_batch
from wmrctl.scenario import ScenarioError

from ..conftest import max_abs, nominal, on_reference

NAME = "pure_pursuit"
CIRCLE = {"kind": "circle", "center": [0.0, 0.0], "radius": 1.0, "period": 20.0}
DISTANCE = {"pure_pursuit.lookahead_mode": "distance", "pure_pursuit.lookahead_distance": 0.3}


def test_the_point_is_exactly_the_distance_away_on_a_polyline():
    """On a straight polyline the point is where the line is L from the robot: a robot at
    (0, 0.1) beside the x-axis sampled every 0.1 m, L = 0.5 → x = sqrt(0.25 − 0.01); a robot
    already farther than L from the first sample pursues that sample; a path that never gets L
    away gives its last sample."""
    xs = np.arange(0.0, 2.0, 0.1)
    path = np.stack([xs, 0 * xs, np.ones_like(xs), 0 * xs])
    q = np.array([[0.0, 0.1, 0.0], [-3.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    x, y = distance_point(q, path, np.array([0.5, 0.5, 5.0]), 0.1)
    np.testing.assert_allclose(x, [np.sqrt(0.24), 0.0, xs[-1]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(y, 0.0, atol=0)


@pytest.mark.parametrize("distance", [0.1, 0.3, 0.8])
def test_on_a_circle_the_distance_used_is_the_gain_and_zero_error_stays_zero(paper, distance):
    """From zero error on a circle (Δ = 0, d = 0) the logged look-ahead distance l_d equals
    lookahead_distance at every sample (to 1e-12 m: the point lies on the reference, found on
    its cubic Hermite interpolant), never the L_min clamp, and the chord through the robot and a
    point on the circle gives the circle's curvature: the errors stay below 1e-9."""
    overrides = {"simulation.duration": 10.0, **DISTANCE}
    overrides["pure_pursuit.lookahead_distance"] = distance
    sc = nominal(paper, reference=CIRCLE, **overrides)
    ts = simulate(on_reference(sc), NAME, engine="direct").timeseries
    np.testing.assert_allclose(ts["l_d"], distance, rtol=0, atol=1e-12)
    assert (ts["l_d"] > sc.pure_pursuit.min_distance).all()
    assert max_abs(ts, ["e_x", "e_y", "e_theta"]) < 1e-9
    np.testing.assert_allclose(ts["kappa"], 1.0, rtol=0, atol=1e-9)


def test_it_tracks_a_circle_from_an_offset(paper):
    """From the paper scenario's start (0.7 m off a 1 m circle, Δ = 0) the law converges to the
    circle: over the last 5 s of 20 s the position error is below 1 mm and the look-ahead is
    exactly L; while the robot is farther than L from its reference l_d exceeds L, and
    never falls below it."""
    sc = nominal(paper, reference=CIRCLE, **{"simulation.duration": 20.0, **DISTANCE})
    ts = simulate(sc, NAME, engine="direct").timeseries
    tail = ts[ts["time"] >= 15.0]
    assert max_abs(tail, ["err_x", "err_y"]) < 1e-3
    np.testing.assert_allclose(tail["l_d"], 0.3, rtol=0, atol=1e-12)
    assert ts["l_d"].min() >= 0.3 - 1e-12 and ts["l_d"].max() > 0.5


def test_the_distance_mode_never_uses_the_clamp_where_the_tuned_time_mode_always_does(paper):
    """On the paper's lemniscate with the v1 tuned look-ahead time (0.0963 s) the look-ahead
    distance is below L_min = 0.05 m at every sample after 5 s (pure pursuit reduced to a
    fixed-gain P law); with lookahead_distance at its lower bound 0.1 m it is 0.1 m at every
    such sample."""
    sc = with_overrides(paper, {"simulation.duration": 15.0, "pure_pursuit.lookahead": 0.0963,
                                "pure_pursuit.kv": 1.849})  # fmt: skip
    timed = simulate(sc, NAME, engine="direct").timeseries
    assert (timed.loc[timed["time"] >= 5.0, "l_d"] < sc.pure_pursuit.min_distance).all()
    lower = {**DISTANCE, "pure_pursuit.lookahead_distance": MIN_LOOKAHEAD_DISTANCE}
    sc = with_overrides(sc, lower)
    dist = simulate(sc, NAME, engine="direct").timeseries
    np.testing.assert_allclose(dist.loc[dist["time"] >= 5.0, "l_d"], 0.1, rtol=0, atol=1e-12)


def test_every_engine_gives_the_same_run_in_the_distance_mode(paper):
    """interconnect ≡ direct ≡ a batch run ≡ the step API, every logged signal to 1e-9, on 2 s
    of the paper scenario (Δ = 0.1, disturbance, off-reference start) in the distance mode."""
    sc = with_overrides(paper, {"simulation.duration": 2.0, **DISTANCE})
    spec = get_controller(NAME)
    ref = simulate(sc, NAME, engine="interconnect").timeseries
    direct = simulate(sc, NAME, engine="direct").timeseries
    batch = run_batch(sc, NAME, n_runs=2, record="all")
    for name in (*wmrctl.controllers.step.COMMON_SIGNALS, *spec.signals):
        np.testing.assert_allclose(direct[name], ref[name], rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(batch.signals[name][:, 1], ref[name], atol=1e-9, err_msg=name)
    ctrl = wmrctl.stepped_controller(sc, NAME)
    for t, x, y, theta, v, w in ref[["time", "x", "y", "theta", "v", "w"]].itertuples(index=False):
        np.testing.assert_allclose(ctrl.step(t, (x, y, theta)), (v, w), rtol=0, atol=1e-9)


def test_a_batch_of_distances_equals_the_runs_one_by_one(paper):
    """Runs of different look-ahead distances in one batch each equal their own simulation."""
    sc = with_overrides(paper, {"simulation.duration": 2.0, **DISTANCE})
    cases = {"pure_pursuit.lookahead_distance": [0.2, 0.5]}
    batch = run_batch(sc, NAME, cases, record="all")
    for i in range(2):
        one = simulate(case_scenario(sc, cases, i), NAME, engine="direct").timeseries
        for name in ("x", "y", "theta", "v", "w", "l_d"):
            np.testing.assert_allclose(batch.signals[name][:, i], one[name], rtol=0, atol=1e-12)


def test_the_lookahead_distance_cannot_go_below_the_minimum(paper):
    """The key's domain starts at 0.1 m, a distance below min_distance is refused in the
    distance mode (naming both keys), and the tunable's lower bound is the key's: a tuner
    cannot drive the look-ahead into the clamp."""
    with pytest.raises(ScenarioError, match=r"\[pure_pursuit\] lookahead_distance: must be >= 0.1"):
        with_overrides(paper, {"pure_pursuit.lookahead_distance": 0.05})
    with pytest.raises(ScenarioError, match=r"lookahead_distance: must be >= min_distance"):
        with_overrides(paper, {**DISTANCE, "pure_pursuit.lookahead_distance": 0.15,
                               "pure_pursuit.min_distance": 0.2})  # fmt: skip
    with pytest.raises(ScenarioError, match=r"lookahead_mode: must be one of: time, distance"):
        with_overrides(paper, {"pure_pursuit.lookahead_mode": "far"})
    tunable = {t.name: t for t in get_controller(NAME).tunables}["lookahead_distance"]
    assert tunable.lower == MIN_LOOKAHEAD_DISTANCE and not tunable.by_default


def test_the_default_search_space_is_unchanged():
    """``wmrctl tune`` searches what it searched before (v1): lookahead and kv; the distance
    gain is searched only when named."""
    assert [p.name for p in parameters(NAME)] == ["lookahead", "kv"]
