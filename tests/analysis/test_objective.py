"""The tuning objective (wmrctl.analysis.objective): v1 unchanged, v2's known answers.

v2 charges every controller alike on what it sends: a law that saturates inside pays what a
linear law of the same small-signal gain clipped by the limiter pays; the heading term is the
ITAE of the wrapped heading error; the rate term is the integral of the squared normalised
rate of the sent command.
"""

from dataclasses import dataclass

import numpy as np
import pytest

from wmrctl.analysis.objective import (
    COST_COLUMNS,
    COST_COLUMNS_V2,
    Objective,
    ObjectiveV2,
    objective_from_settings,
    objective_settings,
    record_signals,
    run_costs,
)
from wmrctl.analysis.tuning import evaluate_cases
from wmrctl.controllers import Command, Controller
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.core.trajectory import make_reference
from wmrctl.registry import register_controller, unregister_controller
from wmrctl.scenario import with_overrides
from wmrctl.scenario.schema import Pair, Section, ge, key

V_MAX, W_MAX = 1.0, 4.0


@pytest.fixture(scope="module")
def scenario():
    """The paper scenario with a small robot's limits, 4 s, from an offset start (it saturates)."""
    return with_overrides(
        load_scenario(),
        {
            "simulation.duration": 4.0,
            "robot.v_max": V_MAX,
            "robot.w_max": W_MAX,
            "simulation.initial_pose": [0.3, -0.3, 0.5],
        },
    )


def _ideal(scenario, **change):
    """Signals of one run that tracks the reference exactly, with ``change`` overriding."""
    ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
    sig = {
        "x": ref.x, "y": ref.y, "theta": ref.theta, "v_cmd": ref.v, "w_cmd": ref.w,
        "v": ref.v, "w": ref.w,
    }  # fmt: skip
    sig.update(change)
    return ref, {k: np.asarray(v, dtype=float)[:, None] for k, v in sig.items()}


def _costs(scenario, sig, objective):
    return run_costs(scenario, scenario.times, sig, np.array([np.nan]), objective).iloc[0]


# ----------------------------------------------------------------------------------------------
# v1: unchanged


def test_v1_numbers_are_unchanged(scenario):
    """v1's cost of two backstepping runs (one saturating hard) equals the value computed by the
    code before the objective moved to its own module, to the last bit: v1 is byte-identical."""
    _, c = evaluate_cases(scenario, "backstepping", {"backstepping.kx": [1.0, 8.0]})
    assert list(c.columns) == ["status", *COST_COLUMNS]
    expected = {
        "cost": [0.9433081216536432, 138.49662974580838],
        "itae": [0.5391352571373255, 0.35768122294638754],
        "effort": [0.29407455111170433, 0.3988318640725345],
        "excess": [0.011009831340461344, 13.774011665878945],
    }
    for name, values in expected.items():
        np.testing.assert_allclose(c[name], values, rtol=1e-12, atol=0)


def test_v1_columns_and_signals_stay_v1(scenario):
    """v1 records the six signals it always did and returns only its columns; v2 adds the
    heading and (where the law declares them) its own saturation signals."""
    assert record_signals(Objective(), "backstepping") == ("x", "y", "v_cmd", "w_cmd", "v", "w")
    assert record_signals(ObjectiveV2(), "backstepping")[-1] == "theta"
    _, sig = _ideal(scenario)
    assert tuple(run_costs(scenario, scenario.times, sig, [np.nan]).columns) == COST_COLUMNS
    v2 = run_costs(scenario, scenario.times, sig, [np.nan], ObjectiveV2())
    assert tuple(v2.columns) == COST_COLUMNS_V2


# ----------------------------------------------------------------------------------------------
# v2: the same limit cost for a law clipped by the limiter and a law saturating inside


@dataclass(frozen=True)
class _GainConfig(Section):
    """Test laws' gains: v = v_r cos e_th + k_x e_x, w = w_r + v_r (k_y e_y + k_th sin e_th)."""

    k: Pair = key((6.0, 60.0), "1/s, 1/m^2", "gains on e_x and e_y", ge(0), components=("x", "y"))
    ktheta: float = key(6.0, "1/m", "gain on sin e_theta, times v_r", ge(0))


def _small_signal(step):
    """The linear law: its small-signal extension, unbounded."""
    g, r = step.gains, step.reference
    v = r.v * np.cos(step.e_theta) + g["k_x"] * step.e_x
    w = r.w + r.v * (g["k_y"] * step.e_y + g["ktheta"] * np.sin(step.e_theta))
    return v, w


def _linear_law(step):
    return Command(*_small_signal(step))


def _inside_law(step):
    """The same law saturating inside at the robot's limits, reporting how far beyond it went."""
    v, w = _small_signal(step)
    logged = {
        "own_excess_v": np.maximum(0.0, np.abs(v) - V_MAX),
        "own_excess_w": np.maximum(0.0, np.abs(w) - W_MAX),
    }
    return Command(np.clip(v, -V_MAX, V_MAX), np.clip(w, -W_MAX, W_MAX), logged)


@pytest.fixture(scope="module")
def twin_laws():
    """Two plug-in laws with the same small-signal gains: one clipped by the limiter, one that
    bounds its own output and logs own_excess_v, own_excess_w."""
    specs = [
        register_controller(Controller(name="obj_linear", config=_GainConfig, law=_linear_law)),
        register_controller(
            Controller(
                name="obj_inside",
                config=_GainConfig,
                law=_inside_law,
                signals=("own_excess_v", "own_excess_w"),
            )  # fmt: skip
        ),
    ]
    yield tuple(s.name for s in specs)
    for s in specs:
        unregister_controller(s.name)


def test_saturating_inside_pays_like_being_clipped(scenario, twin_laws):
    """A high-gain linear law clipped by the robot's limits and the same law saturating inside
    send the same command (so the runs are the same), and under v2 pay the same limit cost,
    amount (S + S_own) and time at the limits, hence the same J; under v1 only the linear law
    pays (its pre-limit command exceeds the limit, the other's never does)."""
    linear, inside = twin_laws
    cases = {"simulation.initial_pose": [[0.3, -0.3, 0.5], [-0.2, 0.4, -0.6]]}
    b_lin, c_lin = evaluate_cases(scenario, linear, cases, ObjectiveV2())
    b_in, c_in = evaluate_cases(scenario, inside, cases, ObjectiveV2())
    assert "own_excess_v" in b_in.signals and "own_excess_v" not in b_lin.signals
    np.testing.assert_array_equal(b_lin.signals["v"], b_in.signals["v"])
    np.testing.assert_array_equal(b_lin.signals["x"], b_in.signals["x"])
    assert (c_lin["excess"] > 0.05).all() and (c_lin["own_excess"] == 0).all()
    assert (c_in["excess"] == 0).all()
    np.testing.assert_allclose(c_in["own_excess"], c_lin["excess"], rtol=1e-12)
    np.testing.assert_array_equal(c_in["limit_time"], c_lin["limit_time"])
    assert (c_lin["limit_time"] > 0).all()
    np.testing.assert_allclose(c_in["cost"], c_lin["cost"], rtol=1e-12)
    # v1 charges the pre-limit command only: the law that saturates inside pays nothing.
    _, v1_lin = evaluate_cases(scenario, linear, cases)
    _, v1_in = evaluate_cases(scenario, inside, cases)
    assert (v1_in["excess"] == 0).all()
    np.testing.assert_allclose(
        v1_lin["cost"] - v1_in["cost"], Objective().limit_weight * v1_lin["excess"], rtol=1e-9
    )
    assert (v1_lin["cost"] > v1_in["cost"] + 0.5).all()


def test_a_law_at_its_own_bound_below_the_robots_is_at_a_limit(scenario):
    """A law whose own bound is below the robot's limit sends less than the limit but, while it
    reports an own excess, is at a limit: L counts those samples, S_own their squared excess."""
    ref, _ = _ideal(scenario)
    n = ref.v.size
    own = np.where(np.arange(n) < n // 4, 0.5, 0.0)  # saturated inside for a quarter of the run
    _, sig = _ideal(scenario, own_excess_v=own, own_excess_w=np.zeros(n))
    c = _costs(scenario, sig, ObjectiveV2())
    assert c["excess"] == 0
    assert c["limit_time"] == pytest.approx((n // 4) / n)
    assert c["own_excess"] > 0


# ----------------------------------------------------------------------------------------------
# v2: heading and rate known answers


def test_heading_term_is_the_itae_of_a_constant_offset(scenario):
    """With the position tracked exactly, the heading term is 0 for zero heading error and,
    for a constant offset c, ITAE_θ = ∫ t |c| dt = |c| T² / 2 (exact on the grid for a linear
    integrand), whatever the sign and however many turns the offset adds; J grows by
    w_θ · |c| T² / 2."""
    T = scenario.simulation.duration
    obj = ObjectiveV2()
    ref, sig = _ideal(scenario)
    zero = _costs(scenario, sig, obj)
    assert zero["heading"] == 0.0
    for c in (0.05, 0.2, -0.2):
        for turns in (0, 1, -2):
            _, sig = _ideal(scenario, theta=ref.theta + c + 2 * np.pi * turns)
            row = _costs(scenario, sig, obj)
            assert row["heading"] == pytest.approx(abs(c) * T**2 / 2, rel=1e-9)
            assert row["cost"] - zero["cost"] == pytest.approx(
                obj.heading_weight * abs(c) * T**2 / 2, rel=1e-9
            )
            assert row["itae"] == 0.0


def test_rate_term_of_a_constant_and_a_sinusoid(scenario):
    """The rate term R = ∫ ((dv/dt)/A)² + ((dw/dt)/Α)² dt with A = V/dt, Α = W/dt: 0 for a
    constant command; for v = v0 + a sin(ωt) (w constant) the analytic
    (a ω dt / V)² (T/2 + sin(2ωT) / (4ω)), to the sampling error O((ω dt)²)."""
    t = scenario.times
    dt, T = scenario.simulation.dt, scenario.simulation.duration
    n = t.size
    _, sig = _ideal(scenario, v=np.full(n, 0.4), w=np.full(n, -0.3))
    assert _costs(scenario, sig, ObjectiveV2())["rate"] == 0.0
    a, omega = 0.2, 2 * np.pi * 0.5
    _, sig = _ideal(scenario, v=0.4 + a * np.sin(omega * t), w=np.full(n, 0.1))
    analytic = (a * omega * dt / V_MAX) ** 2 * (T / 2 + np.sin(2 * omega * T) / (4 * omega))
    row = _costs(scenario, sig, ObjectiveV2())
    assert row["rate"] == pytest.approx(analytic, rel=1e-3)
    # The same on the w channel, normalised by W.
    _, sig = _ideal(scenario, v=np.full(n, 0.4), w=a * np.sin(omega * t))
    expected = (a * omega * dt / W_MAX) ** 2 * (T / 2 + np.sin(2 * omega * T) / (4 * omega))
    assert _costs(scenario, sig, ObjectiveV2())["rate"] == pytest.approx(expected, rel=1e-3)


def test_v2_cost_is_the_sum_of_its_weighted_parts(scenario):
    """J = ITAE + w_θ ITAE_θ + w_effort U + w_limit (S + S_own) + w_time L + w_rate R + penalty,
    with non-default weights, on real runs."""
    obj = ObjectiveV2(heading_weight=0.3, effort_weight=2.0, limit_weight=5.0,
                      limit_time_weight=7.0, rate_weight=11.0)  # fmt: skip
    _, c = evaluate_cases(scenario, "backstepping", {"backstepping.kx": [1.0, 8.0]}, obj)
    total = (
        c["itae"] + 0.3 * c["heading"] + 2.0 * c["effort"] + 5.0 * (c["excess"] + c["own_excess"])
        + 7.0 * c["limit_time"] + 11.0 * c["rate"] + c["penalty"]
    )  # fmt: skip
    np.testing.assert_allclose(c["cost"], total, rtol=1e-12)
    assert (c["heading"] > 0).all() and (c["rate"] > 0).all()


def test_a_diverged_run_costs_its_penalty_alone_under_v2():
    """A blown-up run: status diverged, J = the v1 penalty, every v2 part 0."""
    from wmrctl.controllers.scenarios import parse_scenario

    sc = parse_scenario(
        "[simulation]\nduration = 20.0\ndt = 0.5\n"
        "[backstepping]\nkx = 30.0\nky = 400.0\nktheta = 60.0\n"
    )
    _, v1 = evaluate_cases(sc, "backstepping", n_runs=1)
    _, v2 = evaluate_cases(sc, "backstepping", n_runs=1, objective=ObjectiveV2())
    row = v2.iloc[0]
    assert row["status"] == "diverged" and row["cost"] == v1.iloc[0]["cost"] == row["penalty"]
    assert (row[["heading", "own_excess", "limit_time", "rate"]] == 0).all()


# ----------------------------------------------------------------------------------------------
# The objects


def test_objective_v2_fields_text_and_settings():
    """Defaults with units are the documented ones, text() states every weight, and the
    settings a tuning or bench records give the objective back."""
    obj = ObjectiveV2()
    assert (obj.heading_weight, obj.effort_weight, obj.limit_weight) == (0.1, 1.0, 10.0)
    assert (obj.limit_time_weight, obj.rate_weight, obj.limit_tolerance) == (10.0, 1.0, 1e-3)
    text = ObjectiveV2(heading_weight=0.25, rate_weight=3.0).text()
    assert "0.25 m/rad·ITAE(|e_theta|)" in text and "3·R" in text and "(S + S_own)" in text
    for o in (Objective(), Objective(2.0, 3.0), obj, ObjectiveV2(rate_weight=4.0)):
        assert objective_from_settings(objective_settings(o)) == o
    assert objective_settings(Objective()) == {"effort_weight": 1.0, "limit_weight": 10.0}


@pytest.mark.parametrize(
    "field, value",
    [("heading_weight", -1.0), ("rate_weight", float("nan")), ("limit_time_weight", np.inf),
     ("effort_weight", True), ("limit_tolerance", 1.0), ("limit_tolerance", -0.1)],
)  # fmt: skip
def test_objective_v2_refuses_bad_weights(field, value):
    """A negative, non-finite or non-numeric weight, or a tolerance outside [0, 1), is one
    ValueError naming the field."""
    with pytest.raises(ValueError, match=rf"ObjectiveV2\.{field}:"):
        ObjectiveV2(**{field: value})


def test_an_unknown_objective_type_is_an_error(scenario):
    """Dispatch is on the type: anything but Objective or ObjectiveV2 (a look-alike, a subclass)
    is a TypeError naming it, in run_costs and evaluate_cases alike."""

    @dataclass(frozen=True)
    class Mine(Objective):
        pass

    _, sig = _ideal(scenario)
    for bad in (Mine(), {"effort_weight": 1.0}, None):
        with pytest.raises(TypeError, match="objective: expected Objective or ObjectiveV2"):
            run_costs(scenario, scenario.times, sig, [np.nan], bad)
    with pytest.raises(TypeError, match="got Mine"):
        evaluate_cases(scenario, "backstepping", n_runs=1, objective=Mine())
    with pytest.raises(ValueError, match="unknown objective 'v3'"):
        objective_from_settings({"objective": "v3"})


def test_tune_minimises_the_v2_objective(scenario):
    """tune() accepts ObjectiveV2: the objective of its first candidate (the scenario's own gains)
    is the mean v2 cost of those gains on the training cases, which differs from v1's."""
    from wmrctl.analysis.montecarlo import sample_cases
    from wmrctl.analysis.tuning import tune

    r = tune(scenario, "backstepping", budget=5, seed=1, population=5, training_runs=2,
             training_seed=4, objective=ObjectiveV2())  # fmt: skip
    train = sample_cases(scenario, runs=2, seed=4)
    _, v2 = evaluate_cases(scenario, "backstepping", train, ObjectiveV2(), checks=False)
    _, v1 = evaluate_cases(scenario, "backstepping", train, checks=False)
    assert r.start_objective == pytest.approx(v2["cost"].mean(), rel=1e-12)
    assert r.start_objective > v1["cost"].mean()
