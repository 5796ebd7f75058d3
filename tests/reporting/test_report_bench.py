"""``wmrctl report --bench DIR``: the paper's claims judged on a bench result.

A tiny bench (two families of 5 s runs at dt = 0.05 s, the paper's two roles, untuned) is made
once; the tests check that the report's numbers are the bench's own (nothing re-simulated),
that the verdicts follow the intervals, and that an unusable folder is refused in one line
before anything is simulated or written.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wmrctl.analysis.claims import judge
from wmrctl.bench import claims as bc
from wmrctl.cli.main import main
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.registry import paper_roles
from wmrctl.reporting import report
from wmrctl.reporting.bench_claims import LEADERBOARD, RANKING

from ..bench.test_bench import TINY

# The tiny suite of tests/bench/test_bench.py (two held-out families), 8 cases each.
SUITE = TINY.format(runs=8)


def _bench(folder: Path, controllers) -> Path:
    suite = folder.parent / f"{folder.name}.toml"
    suite.write_text(SUITE)
    code = main(
        ["bench", "--suite", str(suite), "--controllers", ",".join(controllers), "--no-tune",
         "--bootstrap", "200", "--out", str(folder)]
    )  # fmt: skip
    assert code == 0
    return folder


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """A bench result of the paper's two roles (untuned)."""
    roles = paper_roles()
    return _bench(tmp_path_factory.mktemp("bench") / "pair", [roles["proposed"], roles["baseline"]])


def test_the_judged_numbers_are_the_bench_own(bench):
    """The overall ratio is the bench's pairs.csv row proposed / baseline; each family's ratio
    is the ratio of the two family scores in families.csv, inside its own bootstrap interval;
    the verdict follows the interval (better: all below 1, worse: all above, else none)."""
    c = bc.bench_claims(bench)
    pairs = pd.read_csv(bench / "pairs.csv")
    row = pairs[(pairs["a"] == c.proposed) & (pairs["b"] == c.baseline)].iloc[0]
    assert c.overall == (row["ratio"], row["ratio_lo"], row["ratio_hi"])
    fam = pd.read_csv(bench / "families.csv").set_index(["family", "controller"])
    assert list(c.families["family"]) == ["line_offset", "circle"]
    for r in c.families.itertuples(index=False):
        p, b = fam.loc[(r.family, c.proposed), "score"], fam.loc[(r.family, c.baseline), "score"]
        assert r.proposed_score == pytest.approx(p, rel=1e-10)
        assert r.ratio == pytest.approx(p / b, rel=1e-10)
        assert r.ratio_lo <= r.ratio <= r.ratio_hi
        want = "better" if r.ratio_hi < 1 else "worse" if r.ratio_lo > 1 else "not distinguishable"
        assert r.verdict == want
    assert not c.tuned and c.condition == "the suite's gains, not tuned"
    assert c.ranks["of"] == 2 and {c.ranks[c.proposed], c.ranks[c.baseline]} == {1, 2}


def test_the_family_interval_is_the_paired_bootstrap_of_the_runs(bench):
    """Recomputing one family's interval from runs.csv with the bench's resampling (same seed,
    same stream per family, the same cases drawn for both controllers) gives the judged one."""
    from wmrctl.bench.bootstrap import draw_indices, interval

    c = bc.bench_claims(bench)
    runs = pd.read_csv(bench / "runs.csv")
    mine = runs[runs["family"] == "circle"]
    p = mine.loc[mine["controller"] == c.proposed, "cost"].to_numpy()
    b = mine.loc[mine["controller"] == c.baseline, "cost"].to_numpy()
    idx = draw_indices(0, 1, 2, p.size, 200)
    lo, hi = interval(p[idx].mean(axis=1) / b[idx].mean(axis=1))
    row = c.families.set_index("family").loc["circle"]
    assert (row["ratio_lo"], row["ratio_hi"]) == (pytest.approx(lo), pytest.approx(hi))


def test_the_report_includes_the_bench_section_and_one_more_claim(bench, tmp_path):
    """write_report(bench=DIR) adds the section (suite and version named, every family a row),
    copies the ranking figure and leaderboard beside the README, and returns one more claim:
    the overall comparison, its outcome following the verdict."""
    from wmrctl.engines.simulate import simulate

    sc = report.quick_scenario(load_scenario(), duration=1.0)
    runs = {n: simulate(sc, n) for n in paper_roles().values()}
    folder = tmp_path / "report"
    folder.mkdir()
    verdicts = judge(runs, bench=bc.bench_claims(bench))
    report.write_report(folder, runs, verdicts, bench=bench)
    claims = verdicts.claims
    text = (folder / "README.md").read_text()
    assert "## The claims under the suite's gains: bench tiny (version 1)" in text
    assert "| line_offset |" in text and "| circle |" in text
    assert (folder / RANKING).is_file() and (folder / LEADERBOARD).is_file()
    assert f"]({RANKING})" in text and f"]({LEADERBOARD})" in text
    last = claims[-1]
    verdict = bc.bench_claims(bench).verdict
    assert "bench suite tiny, version 1" in last.claim
    assert last.outcome == {"better": "holds", "worse": "does not hold"}.get(
        verdict, "cannot be decided (not distinguishable)"
    )
    assert np.isfinite([float(v) for v in bc.bench_claims(bench).overall]).all()


def test_a_folder_that_is_no_bench_or_lacks_a_role_is_one_line_before_anything_runs(
    bench, tmp_path, capsys
):
    """Not a folder, a folder without the bench's files, and a bench without the proposed
    controller are one-line errors (exit 2 on the command line), and the report command
    refuses before it simulates or writes anything."""
    with pytest.raises(bc.BenchReportError, match="no such folder"):
        bc.bench_claims(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(bc.BenchReportError, match="not a wmrctl bench result") as e:
        bc.bench_claims(empty)
    assert "\n" not in str(e.value)
    baseline = paper_roles()["baseline"]
    others = _bench(tmp_path / "others", [baseline, "linear"])
    with pytest.raises(bc.BenchReportError, match="proposed controller") as e:
        bc.bench_claims(others)
    assert "\n" not in str(e.value)
    out = tmp_path / "report"
    argv = ["report", "--quick", "--no-linearization", "--bench", str(others), "--out", str(out)]
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "proposed controller" in err
    assert not out.exists()


def _edited(bench, tmp_path, line):
    """A copy of the bench result whose bench.toml has ``bootstrap = ...`` replaced by ``line``."""
    import re
    import shutil

    copy = tmp_path / "edited"
    shutil.copytree(bench, copy)
    manifest = copy / "bench.toml"
    text, n = re.subn(r"(?m)^bootstrap = .*$", line, manifest.read_text(encoding="utf-8"))
    assert n == 1
    manifest.write_text(text, encoding="utf-8")
    return copy


def test_an_edited_bootstrap_count_too_large_for_memory_is_one_line_before_any_work(
    bench, tmp_path, capsys, monkeypatch
):
    """Issue 18, item 7: ``report --bench`` resamples as many times as bench.toml says; a
    count whose arrays cannot fit in memory (the bench's own estimate, ``bootstrap_bytes``) is
    refused in one line with the estimate, before any resampling (the resampler is never
    called), and the report command exits 2 having simulated and written nothing."""
    from wmrctl.bench import bootstrap

    def never(*args, **kwargs):
        raise AssertionError("resampled despite the memory check")

    monkeypatch.setattr(bootstrap, "draw_indices", never)
    huge = _edited(bench, tmp_path, "bootstrap = 100000000000000")
    with pytest.raises(bc.BenchReportError, match="does not fit in memory") as e:
        bc.bench_claims(huge)
    assert "\n" not in str(e.value) and "100000000000000 resamples" in str(e.value)
    out = tmp_path / "report"
    argv = ["report", "--quick", "--no-linearization", "--bench", str(huge), "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not fit in memory" in err
    assert not out.exists()


@pytest.mark.parametrize("line", ['bootstrap = "many"', "bootstrap = 0", "bootstrap = 2.5"])
def test_an_edited_bootstrap_count_that_is_no_count_is_one_line(bench, tmp_path, line):
    """A bench.toml ``bootstrap`` that is not a positive integer is refused in one line naming
    the key and the value (was: ``int()`` of it, a ValueError or a silent truncation)."""
    with pytest.raises(bc.BenchReportError, match=r"\[bench\] bootstrap must be an integer") as e:
        bc.bench_claims(_edited(bench, tmp_path, line))
    assert "\n" not in str(e.value)
