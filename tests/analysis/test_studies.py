"""The linearisation studies never crash on a valid scenario (issue 18, items 3 and 15).

Every reference kind x every built-in controller x a spread of periods, radii, speeds and
sample times: each analysis the studies run (the ZOH dt sweep and its boundary, the controller
model and the continuous loop at the scenario's dt, the one linearisation of the sampled loop)
ends as a number, NaN with a recorded finding, or a one-line :class:`NoDesignError` — never
another exception. A dt at which the sampled model is not stabilisable (no LQR gain exists) is
a finding ("no stabilising LQR at dt = ..."), and a missing boundary reads "no boundary found
up to ... s", never "nan". The grid is deterministic and small (a few points and dt per case),
so that the whole file stays in the quick suite; the whole-command runs of ``report --quick``
on every controller are marked slow.
"""

import math
import pickle
import re

import numpy as np
import pandas as pd
import pytest

from wmrctl import load_scenario, with_overrides
from wmrctl.analysis import linearize as L
from wmrctl.analysis import studies
from wmrctl.analysis.stability import stability_boundary
from wmrctl.cli.main import main
from wmrctl.cli.report import boundary_lines
from wmrctl.controllers import lqr
from wmrctl.registry import get_controller
from wmrctl.reporting import studies as written
from wmrctl.scenario.schema import NoDesignError, ScenarioError
from wmrctl.systems import stability as S

BUILTIN = ("fuzzy", "backstepping", "linear", "pure_pursuit", "lqr", "integral_backstepping")

#: (reference section, scenario dt [s]): a spread of periods, radii, speeds and sample times,
#: including the issue's circle (r = 1 m, T = 20 s: w_r·dt = π at dt = 10 s, the end of the
#: study's sweep) and a fast circle sampled exactly at w_r·dt = π (no LQR at the scenario's dt).
CASES = (
    ({"kind": "lemniscate", "period": 8.0, "amplitude": [1.5, 1.0]}, 0.05),
    ({"kind": "lemniscate", "period": 90.0, "amplitude": [0.2, 3.0]}, 0.5),
    ({"kind": "circle", "radius": 1.0, "period": 20.0}, 0.01),
    ({"kind": "circle", "radius": 0.1, "period": 2.0, "clockwise": True}, 0.2),
    ({"kind": "circle", "radius": 1.0, "period": 2.0}, 1.0),
    ({"kind": "circle", "radius": 5.0, "period": 7.0}, 0.1),
    ({"kind": "line", "speed": 5.0, "heading": 2.0}, 0.3),
    # 2 m/s: the reference stops at 1.5 s (v_r = w_r = 0, where linear controllability is lost).
    ({"kind": "waypoints", "speed": 2.0}, 0.01),
)
DURATION = 6.0


def scenario_of(reference, dt):
    base = load_scenario()
    n = max(2, round(DURATION / dt))
    return with_overrides(
        base,
        {"reference": reference, "simulation.dt": dt, "simulation.duration": n * dt},
    )


def _is_finding(exc):
    """A NoDesignError is an outcome (a finding) if it is one line that says what it is."""
    text = str(exc)
    return "\n" not in text and text.startswith("no stabilising")


def _case_outcomes(sc, controller):
    """Every analysis of the studies on one case, at a few points and dt; returns problems."""
    problems = []
    times = np.linspace(0.0, sc.simulation.duration, 3)
    # The sweep's own grid shape (geomspace up to the study's maximum), 5 dt instead of 25.
    grid = np.geomspace(min(0.005, sc.simulation.dt), studies.DT_SEARCH_MAX, 5)

    def attempt(what, fn):
        try:
            return fn()
        except NoDesignError as exc:
            if not _is_finding(exc):
                problems.append(f"{what}: NoDesignError is not one line: {exc!r}")
        except Exception as exc:  # noqa: BLE001 - the fuzz records every crash
            problems.append(f"{what}: {type(exc).__name__}: {exc}")
        return None

    out = attempt("ZOH sweep", lambda: L.stability_boundary(sc, controller, times, grid))
    if out is not None:
        dt_star, rho = out
        if np.isinf(rho).any():
            problems.append(f"ZOH sweep: infinite rho {rho}")
        missing = grid[np.isnan(rho)]
        failures = attempt("design_failures",
                           lambda: L.design_failures(sc, controller, times, missing))  # fmt: skip
        if failures is not None and sorted(failures) != sorted(missing.tolist()):
            problems.append(f"rho NaN at {missing} but design failures at {sorted(failures)}")
        text = written.boundary_text(dt_star, grid[-1])
        if "nan" in text:
            problems.append(f"boundary text {text!r}")

    def continuous():
        lam = L.sorted_eigenvalues(L.closed_loop_matrix(sc, controller, times))
        L.modes(lam)
        return L.equilibrium_residual(sc, controller, times[:2])

    attempt("closed loop at the scenario's dt", continuous)
    # One sample mid-run (the check's own code path; its default checks 16 and the extremes).
    mid = [sc.n_samples // 2]
    stab = attempt("sampled stability", lambda: S.sampled_stability(sc, controller, samples=mid))
    if stab is not None and "\n" in stab.describe():
        problems.append("sampled stability: describe() is not one line")
    return problems


def _case_id(case):
    reference, dt = case
    values = "-".join(f"{v:g}" for k, v in reference.items() if isinstance(v, float))
    return f"{reference['kind']}-{values}-dt{dt:g}"


@pytest.mark.parametrize("reference, dt", CASES, ids=[_case_id(c) for c in CASES])
def test_every_analysis_of_the_studies_ends_as_a_result(reference, dt):
    """For each generated valid scenario and every built-in controller, the studies' analyses
    end as numbers, NaN with a recorded no-design finding, or a one-line ``NoDesignError``
    ("no stabilising LQR at dt = ..."); never another exception (was: ``LinAlgError`` from
    ``control.dlqr`` at a large dt of the stability-boundary search)."""
    sc = scenario_of(reference, dt)
    problems = {c: p for c in BUILTIN if (p := _case_outcomes(sc, c))}
    assert not problems, problems


def test_no_stabilising_lqr_is_a_finding_with_the_dt():
    """At w_r·dt = π the ZOH error model has no stabilising LQR gain: ``dlqr_gain`` raises a
    ``NoDesignError`` (a ``ValueError``) naming the dt and the reference's velocities, not
    scipy's ``LinAlgError: Failed to find a finite solution``."""
    w = 2 * np.pi / 20.0
    with pytest.raises(NoDesignError, match=r"no stabilising LQR at dt = 10 s: .*w_r·dt") as info:
        lqr.dlqr_gain(1.0 * w, w, (1.0, 10.0, 1.0, 1.0, 1.0), 10.0, 0.05)
    assert info.value.dt == 10.0
    # It crosses worker processes as itself (a ScenarioError: one line, exit 2 at the CLI).
    again = pickle.loads(pickle.dumps(info.value))
    assert isinstance(again, ScenarioError) and again.dt == 10.0
    assert str(again) == str(info.value)
    # Away from the pathological dt the design is the one it always was.
    assert np.isfinite(lqr.dlqr_gain(1.0 * w, w, (1.0, 10.0, 1.0, 1.0, 1.0), 9.0, 0.05)).all()


def test_the_issue_circle_sweep_records_no_lqr_at_ten_seconds():
    """The sweep of the issue's circle (r = 1 m, T = 20 s, 6 s) on study 4's grid: ρ is NaN at
    dt = 10 s only (no design there), finite elsewhere, and no boundary is invented from it."""
    sc = scenario_of({"kind": "circle", "radius": 1.0, "period": 20.0}, 0.01)
    grid = np.geomspace(0.005, studies.DT_SEARCH_MAX, 25)
    times = np.linspace(0.0, 6.0, 2)
    dt_star, rho = L.stability_boundary(sc, "lqr", times, grid)
    assert np.isnan(rho[-1]) and np.isfinite(rho[:-1]).all()
    assert math.isnan(dt_star)
    (message,) = L.design_failures(sc, "lqr", times, grid[np.isnan(rho)]).values()
    assert message.startswith("no stabilising LQR at dt = 10 s")


def test_loop_boundary_search_across_a_dt_without_design_gives_no_boundary():
    """The loop map's boundary search whose bracket ends at a dt without an LQR design returns
    NaN (no boundary found), not a traceback."""
    sc = scenario_of({"kind": "circle", "radius": 1.0, "period": 2.0}, 0.05)
    assert math.isnan(stability_boundary(sc, "lqr", [2.0], 0.5, 1.0))


def _sampled_summary(boundary, missing, **fields):
    """A study 4 result with the given findings and empty tables."""
    values = {
        "kind": "circle", "names": list(boundary), "dt": 0.01, "dt_max": 10.0,
        "rho": pd.DataFrame(), "bounds": pd.DataFrame(), "loop_check": pd.DataFrame(),
        "confirm": pd.DataFrame(), "traces": [], "boundary": boundary,
        "boundary_missing": missing, "boundary_zoh": dict.fromkeys(boundary, float("nan")),
        "rho_at_dt": dict.fromkeys(boundary, 0.99), "rho_zoh_at_dt": {}, "notes": {},
        "no_design": {"lqr": {10.0: "no stabilising LQR at dt = 10 s: the ZOH error model ..."}},
        "loop_check_worst": float("nan"), "loop_check_worst_small_dt": float("nan"),
    }  # fmt: skip
    return studies.SampledDataStudy(**(values | fields))


def test_a_missing_boundary_never_reads_nan():
    """``linearize``'s lines: a missing boundary is "no boundary found up to 10 s" (was "stable
    for dt < nan s"), a found one "stable for dt < ... s", and each dt without a design is said
    in one line; the Markdown and figure texts say "none found up to" / "no dt* up to"."""
    s = _sampled_summary(
        {"lqr": float("nan"), "fuzzy": 0.93},
        {"lqr": "no boundary found up to 10 s"},
    )
    lines = boundary_lines(s)
    assert lines[0].startswith("lqr: sampled loop, linearised about zero error, no boundary "
                               "found up to 10 s")  # fmt: skip
    assert "stable for dt < 0.93 s" in lines[1]
    assert lines[2].startswith("lqr: no stabilising LQR at dt = 10 s")
    assert not any(re.search(r"\bnan\b", line) for line in lines)
    assert written.boundary_text(float("nan"), 10.0) == "none found up to 10 s"
    assert written.boundary_text(0.1234567, 10.0) == "0.1235 s"
    assert written._dt_star_text(float("nan")) == "no dt* up to 10 s"


def test_the_markdown_says_no_boundary_and_no_design_never_nan():
    """``summary_markdown`` of a study where no boundary was found and LQR has no design at the
    scenario's dt: the table says "none found up to 10 s" and the search that failed, study 3
    and study 4 say "no stabilising LQR at dt = 1 s"; "nan" appears nowhere."""
    nan = float("nan")
    why = "no stabilising LQR at dt = 1 s: the ZOH error model at ... is not stabilisable"
    summary = studies.Studies(
        scenario_name="fast circle",
        plant=studies.PlantStudy(
            table=pd.DataFrame(), points=13, within_tolerance=True,
            worst={"max_abs_dA": 1e-9, "max_abs_dB": 1e-9, "max_abs_dBd": 0.0},
        ),
        error_dynamics=studies.ErrorDynamicsStudy(
            kind="circle", main=pd.DataFrame(), stop=pd.DataFrame(), min_rank_main=3,
            min_sv_main=0.1, stop_points=31, stop_dropped=3, stop_still=3,
            drop_exactly_where_still=True, stop_time=10.0, stop_direction=None,
            fd_worst_A=1e-6, fd_worst_B=1e-6,
        ),
        closed_loop=studies.ClosedLoopStudy(
            kind="circle", table=pd.DataFrame(), controllers={}, ct_check={},
            no_design={"lqr": why},
        ),
        sampled=_sampled_summary(
            {"lqr": nan, "backstepping": nan},
            {
                "lqr": "no boundary found up to 10 s",
                "backstepping": "no boundary found within 0.5–2 × the ZOH model's dt* = 1.92 s",
            },
            dt=1.0,
            boundary_zoh={"lqr": nan, "backstepping": 1.92},
            rho_at_dt={"lqr": nan, "backstepping": 0.99},
            bounds=pd.DataFrame({"controller": ["lqr", "backstepping"],
                                 "gain_scale": [1.0, 1.0], "dt_star": [nan, 1.92]}),
            confirm=pd.DataFrame(columns=["controller", "factor", "growth", "observed",
                                          "agrees"]),
            no_design={"lqr": {1.0: why}},
        ),
    )  # fmt: skip
    text = written.summary_markdown(summary)
    assert not re.search(r"\bnan\b", text), text
    label = get_controller("lqr").label
    assert f"| {label} | {why} at the scenario's dt: no loop to linearise |" in text
    assert f"| {label} | n/a | no boundary found up to 10 s | none found up to 10 s |" in text
    assert "no boundary found within 0.5–2 × the ZOH model's dt* = 1.92 s | 1.92 s" in text
    assert f"**No design**: {label} at dt = 1 s ({why})" in text
    assert "g = 1 → none found up to 10 s" in text


def _fast_circle(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        'name = "fast circle"\n[simulation]\nduration = 6.0\ndt = 1.0\n'
        '[reference]\nkind = "circle"\nradius = 1.0\nperiod = 2.0\n',
        encoding="utf-8",
    )
    return path


def test_simulate_without_an_lqr_design_at_the_scenario_dt_is_one_line(tmp_path, capsys):
    """``wmrctl simulate`` of LQR on a circle sampled exactly at w_r·dt = π: exit 2, one line
    "no stabilising LQR at dt = 1 s: ...", nothing written (was: a ``LinAlgError`` as
    "law failed", or a ``ChunkError`` traceback)."""
    out = tmp_path / "sim"
    code = main(["simulate", str(_fast_circle(tmp_path)), "--controller", "lqr", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "no stabilising LQR at dt = 1 s" in err[0], err
    assert not out.exists()


@pytest.mark.slow
def test_linearize_on_the_issue_circle(tmp_path, capsys):
    """``wmrctl linearize`` on the issue's circle (r = 1 m, T = 20 s, 6 s), LQR only: exit 0,
    the boundary line says "no boundary found up to 10 s", a line says "no stabilising LQR at
    dt = 10 s", the README says it too; no "nan", no traceback (was: ``LinAlgError``)."""
    path = tmp_path / "c.toml"
    path.write_text(
        'name = "circle"\n[simulation]\nduration = 6.0\n'
        '[reference]\nkind = "circle"\nradius = 1.0\nperiod = 20.0\n',
        encoding="utf-8",
    )
    out = tmp_path / "lin"
    code = main(["linearize", str(path), "--quick", "--controllers", "lqr", "--out", str(out)])
    r = capsys.readouterr()
    assert code == 0, r.err
    assert "lqr: sampled loop, linearised about zero error, no boundary found up to 10 s" in r.out
    assert "lqr: no stabilising LQR at dt = 10 s" in r.out
    assert not re.search(r"\bnan\b", r.out)
    readme = (out / "README.md").read_text(encoding="utf-8")
    assert "**No design**: LQR" in readme and "no stabilising LQR at dt = 10 s" in readme
    assert not re.search(r"\bnan\b", readme)


@pytest.mark.slow
def test_linearize_with_no_lqr_at_the_scenario_dt(tmp_path, capsys):
    """A scenario sampled exactly where LQR has no design (w_r·dt = π): ``linearize`` still
    exits 0 and says so in one line; study 3 and 4 record it instead of crashing."""
    path = _fast_circle(tmp_path)
    out = tmp_path / "lin"
    code = main(["linearize", str(path), "--quick", "--controllers", "lqr", "--out", str(out)])
    r = capsys.readouterr()
    assert code == 0, r.err
    assert "lqr: no stabilising LQR at dt = 1 s" in r.out
    assert "rho_max at dt = 1 s: n/a" in r.out
    readme = (out / "README.md").read_text(encoding="utf-8")
    assert "at the scenario's dt: no loop to linearise" in readme


@pytest.mark.slow
@pytest.mark.parametrize("reference", [c[0] for c in CASES], ids=[_case_id(c) for c in CASES])
def test_report_quick_on_generated_scenarios(tmp_path, capsys, reference):
    """``wmrctl report --quick`` with every built-in controller on the generated scenarios (at
    dt = 0.05 s): exit 0 or 3 (a run that is not a result), never a traceback; "nan" never
    stands for a boundary in the README."""
    from wmrctl.scenario.io import scenario_to_toml

    path = tmp_path / "s.toml"
    path.write_text(scenario_to_toml(scenario_of(reference, 0.05)), encoding="utf-8")
    out = tmp_path / "rep"
    code = main(["report", str(path), "--quick", "--out", str(out)])
    r = capsys.readouterr()
    assert code in (0, 3), r.err
    text = (out / "linearization" / "README.md").read_text(encoding="utf-8")
    assert "nan s" not in text
    assert get_controller("lqr").label in text
