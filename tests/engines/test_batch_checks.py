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
from wmrctl.engines.execution import Execution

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
    run_study(sc, runs=5, controllers=["backstepping"], execution=Execution(workers=1))
    assert calls == ["backstepping"]
    calls.clear()
    cases = {"backstepping.kx": [1.0, 2.0, 1.0, 2.0], "fuzzy.kv": [1.0, 1.0, 2.0, 2.0]}
    result = run_batch(sc, "backstepping", cases, execution=Execution(workers=1))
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


# ----------------------------------------------------------------------------------------------
# Item 4: extreme gains end as a status


def test_extreme_fuzzy_gains_diverge_on_every_engine():
    """``[fuzzy] gamma = [1e300, 0.5]`` (valid) is a diverged run on the interconnect engine
    (python-control fed the FLC the NaN of inf - inf: was ``ValueError: FLC input is NaN``), the
    direct engine and the batch engine alike."""
    sc = _scenario({"simulation.duration": 1.0, "fuzzy.gamma": [1e300, 0.5]})
    for engine in ("interconnect", "direct"):
        assert simulate(sc, "fuzzy", engine=engine).status == "diverged", engine
    assert list(run_batch(sc, "fuzzy", n_runs=2).status) == ["diverged", "diverged"]


def test_extreme_fuzzy_gains_exit_3_on_simulate(tmp_path, capsys):
    """``wmrctl simulate`` with ``gamma = [1e300, 0.5]`` exits 3 with one line per controller,
    no traceback (was exit 1 with a ``ChunkError`` traceback)."""
    path = tmp_path / "g.toml"
    path.write_text("[simulation]\nduration = 1.0\n[fuzzy]\ngamma = [1e300, 0.5]\n")
    code = main(["simulate", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 3 and "diverged" in err and "Traceback" not in err, err


# ----------------------------------------------------------------------------------------------
# Item 14: the dt advice only where it is right


def test_dt_advice_only_when_a_smaller_dt_is_stable():
    """dt = 1 s with fuzzy's gains: the message says dt is too large (at dt = 0.1 s the map is
    stable). A negative gain (backstepping's k_x = -1 as a block parameter) is unstable at any
    dt: no dt advice, the message says the gains make it unstable."""
    coarse = simulate(_scenario(UNSTABLE), "fuzzy", engine="direct")
    assert coarse.status == "unstable" and "dt is too large for the gains" in coarse.message
    negative = simulate(_scenario(PAPER), "backstepping", engine="direct", params={"bs_kx": -1.0})
    assert negative.status in ("unstable", "diverged"), negative.message
    assert "UNSTABLE" in negative.message
    assert "dt is too large" not in negative.message
    assert "not dt alone" in negative.message


NAN_PLUGIN = '''
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import Command, Controller
from wmrctl.scenario import Section, key


@dataclass(frozen=True)
class NanConfig(Section):
    """A law that returns NaN."""

    k: float = key(1.0, "1/s", "a gain")


def law(step):
    return Command(np.full(np.shape(step.e_x), np.nan), step.reference.w + 0.0 * step.e_x)


CONTROLLER = Controller(name="nanlaw", config=NanConfig, law=law)
'''


def test_a_nan_law_says_what_is_not_finite(tmp_path):
    """A law returning NaN from t = 0 diverges; its message says the linearised map is not
    finite and gives no dt advice (was: "spectral radius inf ... dt is too large")."""
    from wmrctl.registry import controller_names, load_plugin, unregister_controller

    path = tmp_path / "nanlaw.py"
    path.write_text(NAN_PLUGIN)
    load_plugin(path)
    try:
        run = simulate(_scenario(PAPER), "nanlaw", engine="direct")
    finally:
        if "nanlaw" in controller_names():
            unregister_controller("nanlaw")
    assert run.status == "diverged"
    assert "not finite" in run.message and "dt is too large" not in run.message, run.message


# ----------------------------------------------------------------------------------------------
# Item 7: estimates and refusals


def _tiny_memory(monkeypatch, nbytes=1_000_000):
    from wmrctl.engines import budget

    monkeypatch.setattr(budget, "available_memory", lambda: nbytes)


@pytest.mark.parametrize(
    "argv",
    [
        ["montecarlo", "--runs", "1000"],
        ["sweep", "--grid", "plant.uncertainty=0:0.1:100", "--grid", "fuzzy.kv=1:2:100"],
        ["tune", "--controller", "backstepping", "--budget", "1000"],
    ],
    ids=["montecarlo", "sweep", "tune"],
)
def test_work_that_cannot_fit_is_refused_in_one_line(tmp_path, capsys, monkeypatch, argv):
    """With 1 MB of memory available, a Monte Carlo study, a sweep and a tuning that need more
    are refused before any run: exit 2, one line with the estimate (run-steps, memory and what
    is available), no output folder (was: a MemoryError traceback or an unbounded run)."""
    _tiny_memory(monkeypatch)
    path = tmp_path / "s.toml"
    path.write_text("[simulation]\nduration = 2.0\n")
    out = tmp_path / "o"
    code = main([argv[0], str(path), *argv[1:], "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1 and "does not fit in memory" in err[0] and "run-steps" in err[0], err
    assert "available" in err[0] and not out.exists()


def test_huge_bootstrap_and_grid_are_refused(tmp_path, capsys):
    """``--bootstrap 10000000000`` (tens of TB) and a grid of 10^12 values are refused in one
    line naming the option, on this machine's real memory, before any simulation."""
    code = main(["bench", "--bootstrap", "10000000000", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "10000000000 bootstrap resamples" in err[0], err
    path = tmp_path / "s.toml"
    path.write_text("[simulation]\nduration = 2.0\n")
    code = main(["sweep", str(path), "--grid", "plant.uncertainty=0:0.1:1000000000000",
                 "--grid", "fuzzy.kv=1,2", "--out", str(tmp_path / "s")])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "plant.uncertainty" in err[0], err
    assert "does not fit in memory" in err[0]


def test_long_work_prints_its_estimate(tmp_path, capsys, monkeypatch):
    """Work above the announcement threshold prints, on a terminal, one stderr line with its
    estimate (``wmrctl: estimate: montecarlo: ... run-steps, about ... of memory``) and runs;
    when stderr is not a terminal (a log, a pipe) the estimate is not printed."""
    from wmrctl.cli import common
    from wmrctl.engines import budget

    monkeypatch.setattr(budget, "LONG_RUN_STEPS", 10)
    path = tmp_path / "s.toml"
    path.write_text("[simulation]\nduration = 1.0\n")
    code = main(["montecarlo", str(path), "--runs", "2", "--controllers", "backstepping",
                 "--out", str(tmp_path / "p")])  # fmt: skip
    assert code == 0 and "estimate" not in capsys.readouterr().err
    monkeypatch.setattr(common, "_is_terminal", lambda stream: True)
    path = tmp_path / "s.toml"
    path.write_text("[simulation]\nduration = 1.0\n")
    code = main(["montecarlo", str(path), "--runs", "2", "--controllers", "backstepping",
                 "--out", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    lines = [x for x in err.splitlines() if x.startswith("wmrctl: estimate:")]
    assert len(lines) == 1 and "1 controllers x 2 runs x 100 samples" in lines[0], err
    assert "run-steps" in lines[0] and "of memory" in lines[0]


def test_tuned_gains_are_checked():
    """``tune`` does not check its candidates but checks the gains it returns: at dt = 1 s the
    tuned backstepping gains' training runs are not all ok, and the result says which status
    and why (``wmrctl tune`` then exits 3)."""
    from wmrctl.analysis.tuning import tune

    result = tune(_scenario(UNSTABLE), "backstepping", 5, population=5, training_runs=2)
    assert result.status_counts and set(result.status_counts) <= {"unstable", "inaccurate"}
    assert set(result.messages) == set(result.status_counts)
