"""Bench v2 (issue 20): suite format 2, tracks, seeds, hierarchical intervals, flags, files.

The tiny format-2 suite (tests/bench/data/tiny-v2.toml: two tracks of two families of 4 cases,
5 s runs at dt = 0.05 s, two optimiser seeds, tiny budgets) keeps these fast. The known-answer
cases check results whose outcome is known before anything runs: a controller and its exact
copy are indistinguishable, a tuning stopped early is wider and flagged, a tunable pinned at
its bound is flagged. Features of other helpers of issue 20 (tuning v2, objective v2, the
actuator) are skipped here when this wmrctl does not have them.
"""

import dataclasses
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wmrctl.bench import SuiteError, load_suite
from wmrctl.bench.bootstrap import hierarchical_indices, hierarchical_means, interval
from wmrctl.bench.claims import bench_claims, result_claims
from wmrctl.bench.procedure_v2 import at_bound, run_bench_v2
from wmrctl.bench.suite_v2 import SuiteV2
from wmrctl.cli.main import main
from wmrctl.registry import get_controller

from ..helpers import one_line_error, plugin_registered

ROOT = Path(__file__).resolve().parents[2]
TINY_V2 = ROOT / "tests" / "bench" / "data" / "tiny-v2.toml"
COPIES = ROOT / "tests" / "plugins" / "bench_copies.py"
PINNED = ROOT / "tests" / "plugins" / "bench_pinned.py"
FAST = {"bootstrap": 200}


def _text(controllers="", run='["backstepping", "linear"]'):
    """The tiny v2 suite with another controller list and controller tables appended."""
    text = TINY_V2.read_text()
    text = text.replace('run = ["backstepping", "linear"]', f"run = {run}\n{controllers}")
    return text


def _write(tmp_path, text, name="suite.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def plugins():
    """bs_copy, bs_half (tests/plugins/bench_copies.py) and bs_pinned, for the module."""
    with plugin_registered(COPIES), plugin_registered(PINNED):
        yield


@pytest.fixture(scope="module")
def copies(plugins):
    """backstepping and its exact copy, the same plan, two seeds, both tracks."""
    suite = load_suite(TINY_V2)
    return run_bench_v2(suite, ["backstepping", "bs_copy"], **FAST)


# A start far from the optimum (k = 0.06) so that the search has somewhere to go; the copy
# stops after 10 candidates (two generations of 5), backstepping runs 60.
EARLY = """
[controllers.backstepping]
budget = 60
kx = 0.06
ky = 0.12
ktheta = 0.06
[controllers.bs_copy]
budget = 10
kx = 0.06
ky = 0.12
ktheta = 0.06
[controllers.bs_pinned]
budget = 30
"""


@pytest.fixture(scope="module")
def early(plugins, tmp_path_factory):
    """backstepping (budget 60), bs_copy stopped early (budget 10), bs_pinned; 3 seeds."""
    path = _write(tmp_path_factory.mktemp("early"),
                  _text(EARLY, '["backstepping", "bs_copy", "bs_pinned"]'))  # fmt: skip
    suite = load_suite(path)
    return run_bench_v2(suite, seeds=[0, 1, 2], population=5, **FAST)


# ----------------------------------------------------------------------------------------------
# Suite format 2


def test_format2_suite_has_tracks_seeds_plans_and_verdicts(tmp_path):
    """A format-2 suite loads as SuiteV2: two tracks, each with its own training family and
    held-out families (their scenarios the [base] tables, then the track's, then the family's:
    pose noise and actuator lag on the realistic track only), the [tuning] seeds, the headline
    track, the verdict thresholds, and a controller's structural key set in its section of
    every family of both tracks (so that it runs the same way everywhere)."""
    path = _write(tmp_path, _text("[controllers.linear]\nzeta = 0.9\n"))
    suite = load_suite(path)
    assert isinstance(suite, SuiteV2)
    assert [t.name for t in suite.tracks] == ["ideal", "realistic"]
    assert suite.headline.name == "realistic"
    assert suite.tuning.seeds == (0, 1) and suite.controllers == ("backstepping", "linear")
    assert suite.verdicts.steady_state_floor == 0.001 and suite.verdicts.steady_state_zoh
    for t in suite.tracks:
        noisy = t.name == "realistic"
        for f in (t.training, *t.families):
            assert (f.scenario.sensor.kind == "noise") == noisy, (t.name, f.name)
            assert (f.scenario.actuator.kind == "first_order") == noisy, (t.name, f.name)
            assert f.scenario.controller_config(get_controller("linear")).zeta == 0.9
    assert suite.plan("linear").structural == {"zeta": 0.9}


def test_format1_suites_still_load_as_before():
    """wmr-track-v1 (no [suite] format) loads as the v1 Suite: the v1 path is untouched."""
    from wmrctl.bench.suite import Suite

    assert type(load_suite("wmr-track-v1")) is Suite


@pytest.mark.parametrize(
    "edit, needles",
    [
        (("seeds = [0, 1]", "seeds = [0, 0]"), ["[tuning] seeds", "repeats a seed"]),
        (("budget = 10", "budget = 10\nbudgte = 3"), ["[tuning] budgte", "unknown key"]),
        (('run = ["backstepping", "linear"]', 'run = ["backstepping", "nope"]'),
         ["[controllers] run", "'nope' not registered"]),
        (('run = ["backstepping", "linear"]',
          'run = ["linear"]\n[controllers.linear.bounds]\nkx = [0.1, 1.0]'),
         ["[controllers.linear]", "'kx' is not a tunable of linear"]),
        (("steady_state_zoh = true", 'steady_state_zoh = true\nfair_exclude = ["nope"]'),
         ["[verdicts] fair_exclude", "no family 'nope'"]),
        (('kind = "v1"', 'kind = "v3"'), ["[objective] kind", "v3"]),
        (("[track.ideal.family.circle.montecarlo]\nseed = 2",
          "[track.ideal.family.circle.montecarlo]\nseed = 0"),
         ["[track.ideal.family.circle.montecarlo] seed", "training family's seed"]),
    ],
)  # fmt: skip
def test_a_bad_v2_suite_is_one_line_naming_the_table_and_key(tmp_path, capsys, edit, needles):
    """Every mistake in a format-2 suite is one SuiteError line naming the table and key, and
    on the command line exit 2 with no output folder."""
    text = _text()
    assert edit[0] in text
    path = _write(tmp_path, text.replace(edit[0], edit[1], 1))
    with pytest.raises(SuiteError) as exc:
        load_suite(path)
    for n in needles:
        assert n in str(exc.value), str(exc.value)
    out = tmp_path / "out"
    assert main(["bench", "--suite", str(path), "--out", str(out)]) == 2
    one_line_error(capsys, *needles)
    assert not out.exists()


def test_shipped_v2_suite_covers_the_issue():
    """wmr-track-v2 ships beside v1: two tracks (realistic the headline, with pose noise and
    actuator lag on every family), at least 5 optimiser seeds, population "auto", objective v2,
    every built-in controller and the two ablations, and a comment on every bound."""
    text = (ROOT / "wmrctl" / "data" / "suites" / "wmr-track-v2" / "suite.toml").read_text()
    data = tomllib.loads(text)
    assert data["suite"]["format"] == 2
    assert len(data["tuning"]["seeds"]) >= 5 and data["tuning"]["population"] == "auto"
    assert data["objective"]["kind"] == "v2"
    run = data["controllers"]["run"]
    for c in ("fuzzy", "backstepping", "linear", "pure_pursuit", "lqr", "lqi",
              "integral_backstepping", "fuzzy_no_ff", "backstepping_eq9"):  # fmt: skip
        assert c in run
    assert set(data["track"]) == {"ideal", "realistic"} and data["track"]["realistic"]["headline"]
    assert data["track"]["realistic"]["base"]["actuator"]["kind"] == "first_order"
    assert data["track"]["realistic"]["base"]["sensor"]["kind"] == "noise"
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("[controllers.") and line.endswith(".bounds]"):
            for entry in lines[i + 1 :]:
                if not entry.strip() or entry.startswith("["):
                    break
                assert "#" in entry, f"bound without a comment: {entry}"
    try:
        suite = load_suite("wmr-track-v2")
    except SuiteError as exc:
        pytest.skip(f"wmr-track-v2 needs a feature of issue 20 not merged yet: {exc}")
    assert suite.headline.name == "realistic"


# ----------------------------------------------------------------------------------------------
# The hierarchical bootstrap


def test_hierarchical_means_resample_seeds_then_cases():
    """A resample's family score is the mean of the costs over the drawn seeds and the drawn
    cases (known answer on a small cube), and the draws are reproducible from the seed."""
    rng = np.random.default_rng(3)
    cube = rng.uniform(size=(3, 5, 2))  # 3 seeds, 5 cases, 2 controllers
    s_idx, c_idx = hierarchical_indices(7, 0, 2, 3, [5, 4], 50)
    assert s_idx.shape == (50, 3) and [c.shape for c in c_idx] == [(50, 5), (50, 4)]
    got = hierarchical_means(cube, s_idx, c_idx[0])
    for b in (0, 17, 49):
        want = cube[np.ix_(s_idx[b], c_idx[0][b])].mean(axis=(0, 1))
        np.testing.assert_allclose(got[b], want, rtol=1e-12)
    again = hierarchical_indices(7, 0, 2, 3, [5, 4], 50)
    assert np.array_equal(again[0], s_idx) and np.array_equal(again[1][1], c_idx[1])


def test_the_tuning_seeds_spread_is_in_the_interval():
    """Costs that differ only between seeds (every case the same): a case-only bootstrap
    would give a zero-width interval; the hierarchical one spans the seeds' spread."""
    cube = np.repeat(np.array([1.0, 2.0, 3.0, 4.0, 5.0])[:, None, None], 6, axis=1)
    s_idx, c_idx = hierarchical_indices(0, 0, 1, 5, [6], 500)
    lo, hi = interval(hierarchical_means(cube, s_idx, c_idx[0])[:, 0])
    assert lo < 3.0 < hi and hi - lo > 1.0


def test_at_bound_flags_within_two_percent_of_the_search_range():
    """A value within 2 % of the search range (log10 for a log tunable) from a bound is
    flagged with the side; one further in is not."""
    from wmrctl.analysis.tuning import parameters

    kx, ky, kt = parameters("backstepping")  # kx in [0.05, 20] log
    lo, hi = kx.search_bounds
    near = 10 ** (hi - 0.01 * (hi - lo))
    inside = 10 ** (hi - 0.05 * (hi - lo))
    assert at_bound((kx, ky, kt), [near, 10.0, 3.0]) == {"kx": "upper"}
    assert at_bound((kx, ky, kt), [inside, 10.0, 0.05]) == {"ktheta": "lower"}


# ----------------------------------------------------------------------------------------------
# Known answers


def test_a_controller_and_its_copy_are_indistinguishable(copies):
    """bs_copy is backstepping's law under another name: every seed's tuning and every scored
    run are the same, so on both tracks every resample of the hierarchical bootstrap gives a
    pairwise ratio of exactly 1 and the pair is not distinguishable."""
    r = copies
    assert r.seeds == (0, 1) and {"track", "seed"} <= set(r.runs.columns)
    for t in ("ideal", "realistic"):
        pairs = r.scores.pairs[r.scores.pairs["track"] == t]
        row = pairs[(pairs["a"] == "backstepping") & (pairs["b"] == "bs_copy")].iloc[0]
        assert row["ratio"] == 1.0 and row["ratio_lo"] == 1.0 and row["ratio_hi"] == 1.0
        assert not row["distinguishable"]
        assert [tuple(p[:2]) for p in r.scores.indistinguishable(t)] in (
            [("backstepping", "bs_copy")], [("bs_copy", "backstepping")])  # fmt: skip


def test_a_tuning_stopped_early_is_wider_and_flagged_not_converged(early):
    """bs_copy (backstepping's law) stopped after 10 candidates from a poor start ends at
    other gains for every seed; backstepping, given 60, ends nearer one optimum. The early one's
    seed spread and hierarchical interval are wider, and it is flagged as not converged."""
    r = early
    for t in ("ideal", "realistic"):
        board = r.scores.board(t).set_index("controller")
        wide = board.loc["bs_copy", "overall_hi"] - board.loc["bs_copy", "overall_lo"]
        narrow = board.loc["backstepping", "overall_hi"] - board.loc["backstepping", "overall_lo"]
        assert wide > narrow
        assert board.loc["bs_copy", "seed_sd"] > board.loc["backstepping", "seed_sd"]
        assert r.converged(t, "bs_copy") == (0, 3)
        for s in r.seeds:
            assert r.tuned[(t, "bs_copy", s)].evaluations == 10


def test_a_tunable_pinned_at_its_bound_is_flagged(early, tmp_path):
    """bs_pinned may search k_x only up to 0.2 1/s (the objective wants about 1; it starts
    there): every seed's tuning ends within 2 % of the upper bound, and the flag is in the
    result, the leaderboard and the tuned file."""
    from wmrctl.reporting.bench_leaderboard_v2 import bounds_text
    from wmrctl.reporting.bench_v2 import write_bench_v2

    r = early
    for t in ("ideal", "realistic"):
        for s in r.seeds:
            assert r.tuned[(t, "bs_pinned", s)].at_bound.get("kx") == "upper"
        assert bounds_text(r, t, "bs_pinned").startswith("kx upper 3/3")
        assert bounds_text(r, t, "backstepping") == "none"
    out = tmp_path / "out"
    out.mkdir()
    write_bench_v2(r, out)
    assert "kx = upper" in (out / "tuned" / "ideal" / "bs_pinned-seed0.toml").read_text()
    board = pd.read_csv(out / "leaderboard.csv")
    assert board.loc[board["controller"] == "bs_pinned", "at_bound"].str.contains("kx").all()
    assert "kx upper 3/3" in (out / "leaderboard.md").read_text()


# ----------------------------------------------------------------------------------------------
# Files, command line, claims


def _files(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*"))
            if p.is_file() and p.suffix != ".png" and not p.name.startswith(".")}  # fmt: skip


def test_v2_files_of_the_command_line(tmp_path, capsys):
    """`wmrctl bench --suite <format 2>` writes every file of a v2 result (both tracks'
    leaderboards, tuning.csv, a history and a tuned file per track, controller and seed, the
    manifest with format 2), the same bytes as the library's result written by
    write_bench_v2."""
    from wmrctl.reporting.bench_v2 import write_bench_v2

    out = tmp_path / "out"
    argv = ["bench", "--suite", str(TINY_V2), "--bootstrap", "200", "--out", str(out)]
    assert main(argv) == 0
    lib = tmp_path / "lib"
    lib.mkdir()
    write_bench_v2(run_bench_v2(load_suite(TINY_V2), **FAST), lib)
    outs = [out, lib]
    text = capsys.readouterr().out
    assert "track realistic (headline)" in text and "track ideal" in text
    files = _files(outs[0])
    names = ("leaderboard.md", "leaderboard.csv", "families.csv", "pairs.csv", "seeds.csv",
             "runs.csv", "tuning.csv", "suite.toml", "bench.toml",
             "history/realistic/linear-seed1.csv",
             "tuned/ideal/backstepping-seed0.toml")  # fmt: skip
    for name in names:
        assert name in files, name
    assert (outs[0] / "ranking-realistic.png").is_file()
    assert files == _files(outs[1])
    m = tomllib.loads(files["bench.toml"].decode())
    assert m["bench"]["format"] == 2 and m["bench"]["seeds"] == [0, 1]
    assert m["tracks"]["realistic"]["headline"] is True
    runs = pd.read_csv(outs[0] / "runs.csv")
    assert set(runs["track"]) == {"ideal", "realistic"} and set(runs["seed"]) == {0, 1}
    # the realistic track's actuator time constants are drawn per case, in their ranges
    tau = runs.loc[runs["track"] == "realistic", "actuator.time_constant[v]"]
    assert tau.between(0.03, 0.08).all() and tau.nunique() > 1
    hist = pd.read_csv(outs[0] / "history" / "ideal" / "linear-seed0.csv")
    assert {"generation", "best", "median", "spread"} <= set(hist.columns)


def test_estimate_prints_the_cost_and_runs_nothing(tmp_path, capsys):
    """`--estimate` prints the run-steps (tuning at its caps, scoring), the CPU time by part
    (the stability checks counted: one per seed and class of a family's runs), the memory and
    the estimated wall time, exits 0 and writes nothing (no --out needed)."""
    from wmrctl.bench.procedure_v2 import STABILITY_SECONDS, time_model_v2

    assert main(["bench", "--suite", str(TINY_V2), "--estimate"]) == 0
    out = capsys.readouterr().out
    assert "run-steps: tuning 1.6e+04" in out and "estimated wall time" in out
    model = time_model_v2(load_suite(TINY_V2))
    assert model["checks"] > 0 and model["stability"] == model["checks"] * STABILITY_SECONDS
    assert f"({model['checks']} checks)" in out and "CPU time: tuning" in out
    assert not list(tmp_path.iterdir())


def test_claims_on_both_tracks_with_the_suites_thresholds(tmp_path):
    """The claims of a v2 result are judged on both tracks with the hierarchical intervals;
    "zero steady-state error" holds only when every family's steady-state RMS error is below
    the suite's threshold (floor or ZOH bound v_r,max·dt/2) and says "does not hold" above it;
    the fair comparison names the families it leaves out."""
    from wmrctl.registry import paper_roles

    roles = paper_roles()
    text = _text(run=f'["{roles["proposed"]}", "{roles["baseline"]}"]')
    text = text.replace(
        "steady_state_zoh = true", 'steady_state_zoh = true\nfair_exclude = ["circle"]'
    )
    suite = load_suite(_write(tmp_path, text))
    result = run_bench_v2(suite, tune_gains=False, **FAST)  # the verdicts' rules, not tuning
    c = result_claims(result)
    assert set(c.tracks) == {"ideal", "realistic"} and c.headline == "realistic"
    assert c.verdict == c.tracks["realistic"].verdict
    for t in c.tracks.values():
        f = t.families
        dt = 0.05
        assert (f["threshold"] >= 0.001).all() and (f["threshold"] <= 1.0 * dt / 2 + 1e-12).all()
        outcome, _ = t.steady_state
        below = bool((f["proposed_rmse_ss_pos"] < f["threshold"]).all())
        assert outcome == ("holds" if below else "does not hold")
        assert t.fair_excluded == ("circle",)
        assert sum(t.fair_counts.values()) == len(f) - 1
    loose = dataclasses.replace(suite, verdicts=dataclasses.replace(
        suite.verdicts, steady_state_floor=10.0))  # fmt: skip
    assert result_claims(dataclasses.replace(result, suite=loose)).tracks[
        "ideal"].steady_state[0] == "holds"  # fmt: skip
    # The same judgement from the folder, and the report's section names both tracks.
    from wmrctl.reporting.bench_claims import bench_section
    from wmrctl.reporting.bench_v2 import write_bench_v2

    out = tmp_path / "out"
    out.mkdir()
    write_bench_v2(result, out)
    again = bench_claims(out)
    assert again.tracks["ideal"].overall == pytest.approx(c.tracks["ideal"].overall, rel=1e-10)
    report = tmp_path / "report"
    report.mkdir()
    section, _ = bench_section(report, out, again)
    assert "### Track realistic (headline)" in section and "### Track ideal" in section
    assert "leaving out circle" in section and "Zero steady-state error" in section
    assert (report / "bench_leaderboard.md").is_file()


def test_ablation_lines_when_the_variants_are_registered():
    """With fuzzy_no_ff and backstepping_eq9 registered, the claims carry the four ablation
    ratios (feed-forward's share, FLC's share) with their intervals."""
    from wmrctl.bench.claims_v2 import ABLATIONS
    from wmrctl.registry import controller_names

    names = ("fuzzy", "fuzzy_no_ff", "backstepping", "backstepping_eq9")
    if not set(names) <= set(controller_names()):
        pytest.skip("needs the ablation variants fuzzy_no_ff and backstepping_eq9 (issue 20)")
    suite = load_suite(TINY_V2)
    result = run_bench_v2(suite, list(names), seeds=[0], tune_gains=False, **FAST)
    abl = result_claims(result).tracks["realistic"].ablations
    assert [tuple(r) for r in abl[["a", "b"]].itertuples(index=False)] == [
        (a, b) for a, b, _ in ABLATIONS]  # fmt: skip


def test_verdict_flips_are_pairs_distinguishable_in_opposite_orders():
    """Two results' pairwise verdicts: a pair distinguishable one way in the first and the
    other way in the second is a flip; one that becomes not distinguishable is not."""
    from wmrctl.bench.claims_v2 import verdict_flips

    cols = ["track", "a", "b", "ratio", "ratio_lo", "ratio_hi", "distinguishable"]
    first = pd.DataFrame(
        [["t", "x", "y", 0.8, 0.7, 0.9, True], ["t", "x", "z", 0.8, 0.7, 0.9, True]], columns=cols
    )
    second = pd.DataFrame(
        [["t", "x", "y", 1.2, 1.1, 1.3, True], ["t", "x", "z", 1.0, 0.9, 1.1, False]], columns=cols
    )
    flips = verdict_flips(first, second)
    assert list(zip(flips["a"], flips["b"], strict=True)) == [("x", "y")]
    assert verdict_flips(first, first).empty


def test_a_tuning_that_meets_the_convergence_rule_stops_before_its_cap(tmp_path):
    """With tuning v2's rule in [tuning.convergence] (here a loose one: any stall of two
    generations with the population within 10x of the best), population "auto" and objective
    v2, every tuning stops before the cap of 200 and is flagged converged; the leaderboard and
    tuning.csv say so."""
    import wmrctl.analysis.tuning as T

    if not hasattr(T, "Convergence"):
        pytest.skip("needs tuning v2 (Convergence)")
    text = _text(run='["backstepping"]')
    text = text.replace('kind = "v1"\neffort_weight = 1.0', 'kind = "v2"\nheading_weight = 0.1')
    text = text.replace("limit_weight = 10.0\n", "")
    rule = "[tuning.convergence]\nwindow = 2\nrel_improvement = 0.5\nspread = 10.0"
    text = text.replace("population = 5\nbudget = 10", f'population = "auto"\nbudget = 200\n{rule}')
    result = run_bench_v2(load_suite(_write(tmp_path, text)), **FAST)
    for t in ("ideal", "realistic"):
        assert result.converged(t, "backstepping") == (2, 2)
        for s in result.seeds:
            tk = result.tuned[(t, "backstepping", s)]
            assert tk.evaluations < 200 and tk.stop_reason == "converged"
    from wmrctl.reporting.bench_leaderboard_v2 import format_leaderboard_v2

    assert "yes (2/2)" in format_leaderboard_v2(result, "realistic")
