"""Batch commands give every run the status ``wmrctl simulate`` gives its case (issue 18).

``montecarlo``, ``sweep``, ``bench`` and ``tune`` run the sampled-stability and integration checks
of :mod:`wmrctl.engines.checks` (:mod:`wmrctl.engines.batch_checks`): the stability check once
per class of runs, the integration check per run from a bound. Short runs (20 s) at coarse sample
times keep these fast.
"""

import numpy as np
import pytest

from wmrctl import load_scenario, simulate, with_overrides
from wmrctl.analysis.montecarlo import run_study
from wmrctl.analysis.sweep import run_sweep
from wmrctl.cli.main import main
from wmrctl.engines import batch_checks
from wmrctl.engines.batch import case_scenario, run_batch
from wmrctl.engines.checks import (
    disturbance_rates,
    integration_bound,
    plant_step_error,
)

SHORT = {"simulation.duration": 20.0}
#: dt = 1 s: fuzzy's sampled loop is unstable, backstepping's integration inaccurate.
UNSTABLE = {**SHORT, "simulation.dt": 1.0}
#: dt = 0.5 s with one RK4 substep: both controllers' integration inaccurate.
INACCURATE = {**SHORT, "simulation.dt": 0.5, "simulation.substeps": 1}
#: The paper's grid, 2 s: every run ok.
PAPER = {"simulation.duration": 2.0}
PAIR = ("fuzzy", "backstepping")


def _scenario(overrides):
    return with_overrides(load_scenario(), overrides)


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [(UNSTABLE, {"unstable", "inaccurate"}), (INACCURATE, {"inaccurate"}), (PAPER, {"ok"})],
    ids=["dt=1", "dt=0.5,substeps=1", "paper"],
)
def test_montecarlo_statuses_agree_with_simulate(overrides, expected):
    """Every run of a Monte Carlo study has the status ``simulate`` gives its case scenario
    (the study's own ``case_scenario``), for a dt too large for fuzzy's gains (unstable), a
    coarse integration (inaccurate) and the paper's grid (ok); was: all ``ok``."""
    study = run_study(_scenario(overrides), runs=3, controllers=PAIR)
    seen = set()
    for c, result in study.results.items():
        for i, status in enumerate(result.status):
            alone = simulate(case_scenario(study.scenario, study.cases, i), c, engine="direct")
            assert status == alone.status, (c, i, alone.message)
            seen.add(status)
    assert seen == expected


def test_sweep_statuses_agree_with_simulate():
    """Every point of a sweep over a gain (a class per gain value) and Δ (no new class) has the
    status ``simulate`` gives that point's scenario: backstepping's k_x = 4.2 at dt = 0.5 s
    makes its sampled loop unstable, k_x = 0.5 does not."""
    sc = _scenario({**SHORT, "simulation.dt": 0.5, "simulation.substeps": 8})
    sweep = run_sweep(sc, ["backstepping.kx=0.5,4.2", "plant.uncertainty=0,0.1"], controllers=PAIR)
    for row in sweep.points.itertuples(index=False):
        point = with_overrides(sc, {"backstepping.kx": row[1], "plant.uncertainty": row[2]})
        alone = simulate(point, row.controller, engine="direct")
        assert row.status == alone.status, (row, alone.message)
    assert {"ok", "unstable"} <= set(sweep.points["status"])


def test_bench_statuses_and_failures_agree_with_simulate(tmp_path):
    """A bench family at dt = 1 s scores runs with the statuses ``simulate`` gives each case
    (unstable, inaccurate), and the leaderboard's failures count every run that is not ok
    (was: 0 failures)."""
    from wmrctl.bench import load_suite, run_bench
    from wmrctl.bench.procedure import family_cases

    path = tmp_path / "coarse.toml"
    path.write_text(
        '[suite]\nname = "coarse"\nversion = "1"\ndescription = "dt = 1 s"\n'
        "[base.simulation]\nduration = 20.0\ndt = 1.0\n[base.montecarlo]\nruns = 2\nseed = 0\n"
        '[training]\ndescription = "training"\n'
        '[family.lemniscate]\ndescription = "the lemniscate"\n'
        "[family.lemniscate.montecarlo]\nseed = 1\n"
    )
    suite = load_suite(path)
    result = run_bench(suite, list(PAIR), tune_gains=False, bootstrap=20)
    family = suite.families[0]
    cases = family_cases(family)
    runs = result.runs
    for c in PAIR:
        mine = runs[runs["controller"] == c]
        for i, status in enumerate(mine["status"]):
            alone = simulate(case_scenario(family.scenario, cases, i), c, engine="direct")
            assert status == alone.status, (c, i, alone.message)
    board = result.scores.overall.set_index("controller")
    for c in PAIR:
        assert board.loc[c, "failures"] == int(
            (runs.loc[runs.controller == c, "status"] != "ok").sum()
        )
    assert set(runs["status"]) == {"unstable", "inaccurate"}


def test_montecarlo_command_exits_3_with_one_line_per_status(tmp_path, capsys):
    """``wmrctl montecarlo`` at dt = 1 s exits 3 and says, per controller and status, how many
    runs and why (the dt advice for the unstable fuzzy loop), the files written with the
    statuses (was: exit 0, every run ``ok``)."""
    text = tmp_path / "s.toml"
    text.write_text("[simulation]\nduration = 20.0\ndt = 1.0\n")
    out = tmp_path / "mc"
    code = main(["montecarlo", str(text), "--runs", "2", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 3, err
    assert "fuzzy: 2 of 2 runs unstable" in err and "dt is too large for the gains" in err
    assert "backstepping: 2 of 2 runs inaccurate" in err
    assert "Traceback" not in err
    assert "unstable" in (out / "runs.csv").read_text()


def test_stability_is_checked_once_per_class(monkeypatch):
    """The stability check runs once per class of runs sharing the controller's gains and
    limits: five Monte Carlo cases (Δ, d and the pose vary) are one class; a batch over two
    gain values two classes, and another controller's gain makes no class of its own."""
    calls = []
    real = batch_checks.stability_verdict

    def counting(scenario, controller, params=None):
        calls.append(controller)
        return real(scenario, controller, params)

    monkeypatch.setattr(batch_checks, "stability_verdict", counting)
    sc = _scenario(PAPER)
    run_study(sc, runs=5, controllers=["backstepping"], workers=1)
    assert calls == ["backstepping"]
    calls.clear()
    cases = {"backstepping.kx": [1.0, 2.0, 1.0, 2.0], "fuzzy.kv": [1.0, 1.0, 2.0, 2.0]}
    result = run_batch(sc, "backstepping", cases, workers=1)
    assert calls == ["backstepping", "backstepping"]
    rho = result.checks["rho_max"].to_numpy()
    assert rho[0] == rho[2] and rho[1] == rho[3] and rho[0] != rho[1]


def test_integration_bound_is_above_the_measured_error():
    """The per-run bound of the integration check is never below the error ``solve_ivp``
    measures (when it is below the tolerance the run is accurate without measuring it), over
    random held commands, Δ, sinusoidal disturbances, dt and substeps (seeded)."""
    from types import SimpleNamespace

    from wmrctl.core.disturbance import make_disturbance
    from wmrctl.core.plant import unicycle_step

    rng = np.random.default_rng(7)
    for _ in range(40):
        dt = float(rng.choice([0.01, 0.1, 0.5, 1.0]))
        substeps = int(rng.choice([1, 2, 4]))
        delta = float(rng.uniform(-0.5, 0.5))
        dist = SimpleNamespace(
            kind="sinusoid",
            amplitude=rng.uniform(0, 0.5, 3),
            frequency=rng.uniform(0, 2.0, 3),
            phase=rng.uniform(0, 6.3, 3),
        )
        source = make_disturbance(dist)
        n = 6
        t = np.arange(n + 1) * dt
        u = np.stack([rng.uniform(-3, 3, n + 1), rng.uniform(-20, 20, n + 1)], axis=1)
        pose = np.zeros((n + 1, 3))
        for k in range(n):
            pose[k + 1] = unicycle_step(t[k], pose[k], u[k], dt, delta, source, substeps)
        err, _ = plant_step_error(t, pose, u, dt, delta, source, n=3 * n)
        bound = integration_bound(u[:, 0], u[:, 1], dt, substeps, delta, disturbance_rates(dist))
        assert err <= bound * (1 + 1e-9) + 1e-12, (dt, substeps, err, bound)
