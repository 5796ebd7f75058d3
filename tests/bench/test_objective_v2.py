"""``wmrctl bench`` under the v2 objective (wmrctl.analysis.objective.ObjectiveV2): the same
formulas score the batch families and the MuJoCo plant's runs, the result says which objective
it used, and a v1 result keeps its columns and settings.
"""

import numpy as np
import pytest

from wmrctl.analysis.objective import COST_COLUMNS, COST_COLUMNS_V2, Objective, ObjectiveV2
from wmrctl.bench import IncomparableError, compare_manifests, load_suite, run_bench
from wmrctl.bench.manifest import manifest
from wmrctl.reporting.bench_leaderboard import leaderboard_markdown

from .test_bench import FAST, HAS_MUJOCO, MUJOCO_FAMILY, TINY

V2_PARTS = ("heading", "own_excess", "limit_time", "rate")


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    """The tiny suite of test_bench (with its MuJoCo family where mujoco is installed)."""
    path = tmp_path_factory.mktemp("suite") / "tiny.toml"
    path.write_text(TINY.format(runs=3) + (MUJOCO_FAMILY if HAS_MUJOCO else ""))
    return load_suite(path)


def _parts_total(runs, obj):
    return (
        runs["itae"] + obj.heading_weight * runs["heading"] + obj.effort_weight * runs["effort"]
        + obj.limit_weight * (runs["excess"] + runs["own_excess"])
        + obj.limit_time_weight * runs["limit_time"] + obj.rate_weight * runs["rate"]
        + runs["penalty"]
    )  # fmt: skip


def test_bench_scores_every_family_with_the_v2_objective(suite):
    """Every scored run (batch families and, where installed, the MuJoCo plant) carries the v2
    parts, and its cost is their weighted sum; the settings, the manifest and the leaderboard
    state the v2 objective and its weights, and a v1 result is not comparable with it."""
    obj = ObjectiveV2(rate_weight=2.0)
    result = run_bench(suite, ["backstepping", "linear"], tune_gains=False, objective=obj, **FAST)
    runs = result.runs
    assert set(COST_COLUMNS_V2) <= set(runs.columns)
    ok = runs["status"] != "diverged"
    assert ok.all()
    np.testing.assert_allclose(runs["cost"], _parts_total(runs, obj), rtol=1e-12)
    assert (runs["heading"] > 0).all() and (runs["rate"] > 0).all()
    if HAS_MUJOCO:
        mj = runs[runs["family"] == "mujoco"]
        assert len(mj) == 2 * 2 and np.isfinite(mj[list(V2_PARTS)].to_numpy()).all()
    settings = result.settings.as_dict()
    assert settings["objective"] == "v2" and settings["rate_weight"] == 2.0
    assert settings["heading_weight"] == obj.heading_weight
    assert "objective v2" in leaderboard_markdown(result)
    v1 = run_bench(suite, ["backstepping"], tune_gains=False, **FAST)
    with pytest.raises(IncomparableError, match="objective = 'v2' and 'v1'"):
        compare_manifests(manifest(result), manifest(v1))


def test_a_v1_bench_keeps_its_columns_and_settings(suite):
    """With the default objective, no v2 column and no v2 key appear (v1 stays byte-identical)."""
    result = run_bench(suite, ["backstepping"], tune_gains=False, **FAST)
    assert not set(V2_PARTS) & set(result.runs.columns)
    assert set(COST_COLUMNS) <= set(result.runs.columns)
    assert list(result.settings.as_dict()) == [
        "budget", "population", "seed", "tune", "bootstrap", "effort_weight", "limit_weight",
    ]  # fmt: skip
    assert "objective v2" not in leaderboard_markdown(result)


def test_bench_tunes_with_the_v2_objective(suite):
    """The tuning is driven by the v2 objective too: the tuned gains' header states it."""
    obj = ObjectiveV2()
    result = run_bench(suite, ["backstepping"], objective=obj, **FAST)
    tuned = result.tuned["backstepping"]
    assert tuned.tuned and "objective v2" in tuned.header
    assert np.isfinite(tuned.best_objective) and tuned.best_objective <= tuned.start_objective


def test_bench_refuses_an_unknown_objective(suite):
    """An objective of another type is refused before anything runs."""
    with pytest.raises(TypeError, match="objective: expected Objective or ObjectiveV2"):
        run_bench(suite, ["backstepping"], tune_gains=False, objective=object(), **FAST)
    assert Objective() == Objective(1.0, 10.0)
