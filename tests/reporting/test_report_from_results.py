"""The report's writer takes computed results and computes nothing itself (issue 19).

``wmrctl report`` simulates, judges the claims (:func:`wmrctl.analysis.claims.judge`), runs
the studies and the other plant's runs, then hands the results to
:func:`wmrctl.reporting.report.write_report`, which only draws and writes.
"""

import pytest

from wmrctl.analysis import claims, physics_report, studies
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.engines import simulate as simulate_module
from wmrctl.registry import paper_roles
from wmrctl.reporting import report
from wmrctl.scenario import with_overrides


def _boom(*args, **kwargs):
    raise AssertionError("the report's writer computed something")


@pytest.fixture(scope="module")
def computed():
    """The paper's pair for 1 s, its verdicts, its runs on the other plant, and the studies of
    a short line with one controller (all computed before the writer runs)."""
    sc = report.quick_scenario(load_scenario(), duration=1.0)
    runs = {n: simulate_module.simulate(sc, n, engine="direct") for n in paper_roles().values()}
    line = with_overrides(sc, {"reference": {"kind": "line"}, "simulation.duration": 4.0})
    found = studies.run_all(line, quick=True, engine="direct", controllers=["backstepping"])
    verdicts = claims.judge(runs, report.provisional_reason(sc))
    return runs, verdicts, found, physics_report.compare_plants(list(runs.values()))


def test_the_writer_given_results_runs_no_simulation_study_or_judgement(
    computed, tmp_path, monkeypatch
):
    """With simulate, every study, the claim judgement and the other plant's runs made to
    fail, write_report still writes the whole report (README, the studies' folder, the
    physics section) from the results it is given, and its README shows the given verdicts."""
    runs, verdicts, found, plants = computed
    monkeypatch.setattr(simulate_module, "simulate", _boom)
    for module, names in (
        (studies, ("run_all", "plant_study", "error_dynamics_study", "closed_loop_study",
                   "sampled_data_study", "perturbation_growth")),
        (claims, ("judge", "assess_claims", "claim_numbers")),
        (physics_report, ("compare_plants", "run_comparison")),
    ):  # fmt: skip
        for name in names:
            monkeypatch.setattr(module, name, _boom)
    report.write_report(tmp_path, runs, verdicts, quick=True, studies=found, plants=plants)
    text = (tmp_path / "README.md").read_text(encoding="utf-8")
    assert "## Linearisation studies" in text and "## Kinematic vs MuJoCo physics plant" in text
    assert (tmp_path / report.LINEARIZATION_DIR / "sampled_rho.csv").is_file()
    for c in verdicts.claims:
        assert f"**{c.verdict}**" in text


def test_the_verdicts_are_typed_and_the_same_as_the_claim_rules(computed):
    """judge returns a frozen Verdicts: the three claims of assess_claims (provisional for quick
    runs), the claim numbers of every run, and no opponents when only the pair is shown."""
    runs, verdicts, _, _ = computed
    assert isinstance(verdicts, claims.Verdicts)
    assert list(verdicts.claims) == claims.assess_claims(runs, verdicts.provisional)
    assert all(isinstance(c, claims.Claim) for c in verdicts.claims)
    assert set(verdicts.numbers) == set(runs) and verdicts.opponents == {}
    assert verdicts.provisional and all("provisional" in c.verdict for c in verdicts.claims)
    with pytest.raises(AttributeError):
        verdicts.claims = ()
