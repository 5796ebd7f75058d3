"""Tuning that converges (issue 20): the defaults unchanged, the stop rule, the population rule,
search-space overrides, bound flags and several optimiser seeds (wmrctl.analysis.tuning,
wmrctl.analysis.tuning_convergence, wmrctl.analysis.tuning_seeds)."""

import math

import numpy as np
import pytest

from wmrctl.analysis.tuning import Convergence, header, parameter_values, parameters, tune
from wmrctl.analysis.tuning_convergence import GenerationLog, auto_population, bound_flags
from wmrctl.analysis.tuning_seeds import seed_spread, tune_seeds
from wmrctl.controllers.scenarios import load_scenario, parse_scenario
from wmrctl.reporting.tuning import format_tuning, write_tuning
from wmrctl.scenario import scenario_to_toml, with_overrides

# The tiny training setup of tests/analysis/test_tuning.py (robot limits of
# analyses/tuning.toml), and its settings for the byte-identity check below.
SETUP = {"robot.v_max": 1.0, "robot.w_max": 4.0}
TINY = {"seed": 3, "population": 5, "training_runs": 2, "training_seed": 7}


@pytest.fixture(scope="module")
def four_seconds():
    """The paper scenario cut to 4 s, as test_tuning.py's ``training`` fixture."""
    return with_overrides(load_scenario(), {"simulation.duration": 4.0, **SETUP})


@pytest.fixture(scope="module")
def short():
    """The same, cut to 2 s: the convergence runs below take a few seconds each."""
    return with_overrides(load_scenario(), {"simulation.duration": 2.0, **SETUP})


# Measured with the code before issue 20 (commit f8f9f53) on test_tuning.py's fixture.
BEFORE = {
    "fuzzy": (
        0.8655964359691848,
        [0.8136150345160523, 6.160336709049393, 1.1411734058015637, 0.4410711445061908,
         0.03422441573287709, 3.1295357103586356, 0.5902730455296695, 0.1347511503708256],
    ),
    "backstepping": (0.6842893622490083, [1.0, 10.0, 0.19211271427993598]),
}  # fmt: skip


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_defaults_reproduce_the_numbers_from_before(four_seconds, controller):
    """With population an int and no convergence rule, tune finds exactly (==, not approx) the
    best objective and values it found before issue 20, evaluates the whole budget, writes the
    three header lines of before and flags the result as not extended (so that tuned.toml,
    history.csv and the summary keep their bytes)."""
    r = tune(four_seconds, controller, budget=13, **TINY)
    best, values = BEFORE[controller]
    assert r.best_objective == best
    assert r.best.tolist() == values
    assert len(r.history) == 13 and r.stop_reason == "budget" and not r.converged
    assert not r.extended
    assert len(header(r).splitlines()) == 3 and "converged" not in header(r)
    assert "bound" not in format_tuning(r).splitlines()[-1]
    # The generation record reads the same search: the population's best is the best so far.
    g = r.generations
    assert g["generation"].tolist() == [0, 1, 2]
    assert g["evaluations"].tolist() == [5, 10, 13]
    last = r.history.groupby("generation")["best_so_far"].last().to_numpy()
    np.testing.assert_array_equal(g["best"].to_numpy(), last)
    assert (g["median"] >= g["best"]).all()


def test_a_convergence_run_stops_before_the_cap(short, tmp_path):
    """Backstepping (3 gains) on 2 training cases settles within a few generations: with the
    default rule the search stops well before a cap of 400 candidates, says "converged", and
    the generation it stops at is the first at which both parts of the rule hold (the best
    stalled over the window AND the population's median within `spread` of its best)."""
    rule = Convergence()
    r = tune(short, "backstepping", 400, 0, population=10, training_runs=2, training_seed=7,
             convergence=rule)  # fmt: skip
    assert r.converged and r.stop_reason == "converged"
    assert len(r.history) < 400
    g = r.generations
    assert g["evaluations"].iloc[-1] == len(r.history)
    both = (g["improvement"] < rule.rel_improvement) & (g["spread"] < rule.spread)
    assert both.iloc[-1] and not both.iloc[:-1].any()
    assert g["converged"].tolist() == both.tolist()
    assert "converged at generation" in header(r) and "NOT" not in header(r)
    # The writer adds the per-generation file and the header to the tuned scenario.
    write_tuning(r, tmp_path)
    text = (tmp_path / "tuned.toml").read_text()
    assert "# converged at generation" in text
    parse_scenario(text)  # the comments leave a valid scenario
    assert (tmp_path / "generations.csv").read_text().startswith("generation,evaluations,best")


def test_a_budget_of_20_with_convergence_on_is_not_converged(short):
    """20 candidates at population 5 are 3 generations: fewer than the rule's window of 5, so
    the search cannot be judged converged; it spends the cap and says so."""
    r = tune(short, "backstepping", 20, 0, population=5, training_runs=2, training_seed=7,
             convergence=Convergence())  # fmt: skip
    assert not r.converged and r.stop_reason == "budget"
    assert len(r.history) == 20
    assert "NOT converged" in header(r) and "NOT converged" in format_tuning(r)


def test_auto_population_is_ten_per_parameter_and_at_least_twenty(short):
    """``population="auto"`` is max(10·D, 20): 20 for 1-2 parameters, 30 for backstepping's 3,
    80 for the fuzzy controller's 8; tune uses it for the generation size."""
    assert [auto_population(d) for d in (1, 2, 3, 8)] == [20, 20, 30, 80]
    r = tune(short, "backstepping", 30, 0, population="auto", training_runs=2)
    assert r.settings["population"] == 30 and r.settings["population_rule"] == "auto"
    assert r.history["generation"].tolist() == [0] * 30
    assert "--population auto" in header(r)
    r = tune(short, "backstepping", 20, 0, population="auto", training_runs=2, tunables=("kx",))
    assert r.settings["population"] == 20
    with pytest.raises(ValueError, match="population: must be 'auto'"):
        tune(short, "backstepping", 30, population="many")


def test_a_tunables_subset_leaves_the_other_gains_untouched(short):
    """Tuning only kv and gamma_w (the second element of the array key gamma) searches those
    two, and the tuned scenario keeps every other fuzzy value, gamma_v included, exactly as the
    scenario gave it."""
    r = tune(short, "fuzzy", 10, 0, population=5, training_runs=2, tunables=("gamma_w", "kv"))
    assert [p.name for p in r.parameters] == ["kv", "gamma_w"]  # the controller's order
    assert {"kv", "gamma_w"} <= set(r.history.columns)
    assert not {"kw", "gamma_v", "scale_ex"} & set(r.history.columns)
    base = short.fuzzy
    tuned = r.scenario.fuzzy
    assert tuned.kv == r.best[0] and tuned.gamma[1] == r.best[1]
    assert tuned.gamma[0] == base.gamma[0] and tuned.kw == base.kw
    assert tuned.input_scale == base.input_scale
    assert r.history["kv"].nunique() > 1  # it did search
    values = parameter_values(r.scenario, "fuzzy")
    names = [p.name for p in parameters("fuzzy")]
    untouched = [n for n in names if n not in ("kv", "gamma_w")]
    start = dict(zip(names, parameter_values(short, "fuzzy"), strict=True))
    assert all(dict(zip(names, values, strict=True))[n] == start[n] for n in untouched)


def test_a_bound_put_past_the_optimum_is_flagged(short, tmp_path):
    """Backstepping's training objective falls with k_theta up to about 1 1/m: with its upper
    bound moved down to 0.3 (and the search started inside, at 0.1) the tuner ends within 2 %
    of the log range of that bound and flags it "upper"; with its lower bound moved up to
    kx = 2 1/s (above its optimum near 1) kx is flagged "lower". The flags reach the summary
    and tuned.toml (as a comment: the scenario stays valid)."""
    inside = with_overrides(short, {"backstepping.ktheta": 0.1})
    up = tune(inside, "backstepping", 30, 0, population=5, training_runs=2, training_seed=7,
              tunables=("ktheta",), bounds={"ktheta": (0.05, 0.3)})  # fmt: skip
    assert up.parameters[0].upper == 0.3 and up.start[0] == 0.1
    assert up.at_bound == {"ktheta": "upper"}
    assert math.log10(0.3 / up.best[0]) <= 0.02 * math.log10(0.3 / 0.05)
    assert "AT UPPER BOUND" in format_tuning(up)
    low = tune(short, "backstepping", 20, 0, population=5, training_runs=2, training_seed=7,
               tunables=("kx",), bounds={"kx": (2.0, 20.0)})  # fmt: skip
    assert low.at_bound == {"kx": "lower"}
    write_tuning(low, tmp_path)
    text = (tmp_path / "tuned.toml").read_text()
    assert "# at a bound (within 2 % of the search range): kx at its lower bound 2" in text
    assert "--bound kx=2:20" in text
    parse_scenario(text)


def test_bound_flags_use_the_search_scale():
    """2 % of the range in the search scale: for a log parameter on [0.05, 20] (2.6 decades)
    0.055 is within 0.052 decades (a factor 1.127) of the lower bound (flagged), 0.06 is not,
    although it is within 2 % of the linear range (0.4); for a linear one on [0, 1.5] 1.48 is
    within 0.03 of the upper bound, 1.46 is not."""
    kx = parameters("backstepping")[0]
    gamma_v = parameters("fuzzy")[2]
    assert (kx.lower, kx.upper, kx.log, gamma_v.upper, gamma_v.log) == (0.05, 20, True, 1.5, False)
    assert bound_flags([kx, gamma_v], [0.055, 1.48]) == {"kx": "lower", "gamma_v": "upper"}
    assert bound_flags([kx, gamma_v], [0.06, 1.46]) == {}


BAD_OVERRIDES = [
    ({"tunables": ("kx", "kv")}, "no tunable 'kv'"),
    ({"tunables": "kx"}, "sequence of names"),
    ({"tunables": ()}, "at least one"),
    ({"bounds": {"kv": (1, 2)}}, "is no tunable"),
    ({"tunables": ("kx",), "bounds": {"ky": (1, 2)}}, "is not tuned"),
    ({"bounds": {"kx": (3, 1)}}, "lower < upper"),
    ({"bounds": {"kx": (0, 1)}}, "lower must be > 0"),
    ({"bounds": {"kx": (1, math.inf)}}, "finite"),
    ({"bounds": {"kx": "1:2"}}, "pair"),
]


@pytest.mark.parametrize(("options", "needle"), BAD_OVERRIDES, ids=[n for _, n in BAD_OVERRIDES])
def test_bad_overrides_are_one_line_errors(short, options, needle):
    """Every bad tunables/bounds override is refused before any simulation, in one line
    naming the tunable."""
    with pytest.raises(ValueError, match=needle) as err:
        tune(short, "backstepping", 10, population=5, **options)
    assert "\n" not in str(err.value)


def test_bounds_outside_the_key_domain_are_refused(short):
    """A bound the key's schema refuses (gamma >= 0) is an error naming the key."""
    with pytest.raises(ValueError, match=r"bounds\['gamma_v'\]: -0.5 is not a valid fuzzy.gamma"):
        parameters("fuzzy", bounds={"gamma_v": (-0.5, 1.0)}, scenario=short)


def test_convergence_refuses_bad_rules():
    """A rule needs a window of at least one generation and positive thresholds."""
    for bad in ({"window": 0}, {"window": 2.5}, {"rel_improvement": 0}, {"spread": -1},
                {"spread": math.nan}):  # fmt: skip
        with pytest.raises(ValueError, match="Convergence"):
            Convergence(**bad)


def test_generation_log_stops_only_when_both_parts_hold():
    """Known answer on synthetic generations (window 2, rel 1e-3, spread 0.05): a stalled best
    with a spread-out population does not stop (generations 2-3); a gathered population whose
    best still improves does not stop (4); the first generation with both does (6)."""
    log = GenerationLog([0.0], [1.0], Convergence(window=2, rel_improvement=1e-3, spread=0.05))
    pop = np.array([[0.1], [0.9], [0.5]])
    bests_medians = [(2.0, 4.0), (1.0, 3.0), (1.0, 3.0), (1.0, 2.0), (0.9, 0.91), (0.9, 0.91),
                     (0.9, 0.92)]  # fmt: skip
    stops = [log.add(3 * (g + 1), [b, m, m + 1], pop) for g, (b, m) in enumerate(bests_medians)]
    assert stops == [False, False, False, False, False, False, True]
    t = log.table
    assert t["param_spread"].iloc[0] == pytest.approx(0.8)
    assert math.isnan(t["improvement"].iloc[1]) and t["improvement"].iloc[2] == 1.0
    # Without a rule: recorded, never stopped.
    free = GenerationLog([0.0], [1.0])
    assert not any(free.add(1, [1.0, 1.0], [[0.5], [0.5]]) for _ in range(10))


def test_seeds_share_the_training_set_and_their_spread_is_reported(short):
    """tune_seeds runs one search per optimiser seed on the SAME training cases (only the
    optimiser's draws differ), and seed_spread reports each seed's best J and
    (max − min)/median."""
    results = tune_seeds(short, "backstepping", 10, (0, 1), population=5, training_runs=2)
    assert [r.settings["seed"] for r in results] == [0, 1]
    for key, value in results[0].training_cases.items():
        np.testing.assert_array_equal(results[1].training_cases[key], value)
    assert not results[0].history.equals(results[1].history)
    s = seed_spread(results)
    best = [r.best_objective for r in results]
    assert s.best == tuple(best) and s.seeds == (0, 1) and s.converged == (False, False)
    assert s.min == min(best) and s.max == max(best) and s.median == np.median(best)
    assert s.relative_spread == pytest.approx((max(best) - min(best)) / np.median(best))
    assert "2 optimiser seeds" in s.text()
    for bad in ((), (1, 1), (-1,), ("0",)):
        with pytest.raises(ValueError, match="seeds"):
            tune_seeds(short, "backstepping", 10, bad, population=5)


def test_tuned_scenario_text_round_trips_with_a_subset(short):
    """The tuned scenario of a subset tuning is written and parsed back with the same values."""
    r = tune(short, "backstepping", 5, 0, population=5, training_runs=2, tunables=("ky",))
    again = parse_scenario(header(r) + scenario_to_toml(r.scenario))
    want = parameter_values(r.scenario, "backstepping")
    np.testing.assert_allclose(parameter_values(again, "backstepping"), want, rtol=1e-12)
