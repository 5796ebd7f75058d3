"""The reproduction report, the animation and the linearize command: every file, every link,
the claim rules by role, every registered controller beside the paper's pair, provisional quick
verdicts, figures without pyplot state, and bad input (the claims under equal tuning from a
bench result: tests/reporting/test_report_bench.py)."""

import dataclasses
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from wmrctl.analysis import claims as judged
from wmrctl.cli.main import main
from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.controllers.scenarios import SECTIONS, load_scenario
from wmrctl.core.metrics import trapezoid
from wmrctl.engines.simulate import SimulationResult, simulate
from wmrctl.registry import (
    UnknownControllerError,
    paper_roles,
    register_controller,
    unregister_controller,
)
from wmrctl.reporting import figures, plots, report
from wmrctl.scenario import Section, key, with_overrides

REPORTS = Path(__file__).resolve().parents[2] / "reports"
STUDY_FILES = {
    "README.md", "plant_jacobian.csv", "plant_jacobian.png", "error_dynamics.csv",
    "error_dynamics.png", "closed_loop_eigenvalues.csv", "closed_loop_modes.csv",
    "closed_loop_eigenvalues.png", "sampled_rho.csv", "sampled_boundary.csv",
    "sampled_loop_check.csv", "sampled_confirmation.csv", "sampled_rho.png",
    "sampled_confirmation.png",
}  # fmt: skip
SHORT = 'name = "short"\n[simulation]\nduration = 2.0\n'


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    """``wmrctl report --quick`` of the built-in scenario, regenerated into a temporary folder."""
    out = tmp_path_factory.mktemp("rep") / "reports"
    code = main(["report", "--out", str(out), "--quick", "--engine", "direct", "--quiet"])
    return code, out


def _files(folder):
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}


def test_report_writes_every_file(quick_report):
    """Every figure, the GIF, comparison.csv, scenario.toml, README.md and every study file."""
    code, out = quick_report
    assert code == 0
    names = _files(out)
    expected = {name for name, _ in report.FIGURES}
    expected |= {report.ANIMATION, report.COMPARISON, "README.md", "scenario.toml"}
    expected |= {f"{report.LINEARIZATION_DIR}/{f}" for f in STUDY_FILES}
    assert expected <= names
    for name in names:
        if name.endswith(".png"):
            with Image.open(out / name) as im:
                assert im.format == "PNG" and min(im.size) > 200
    with Image.open(out / report.ANIMATION) as gif:
        assert gif.format == "GIF" and gif.n_frames > 5
    table = pd.read_csv(out / report.COMPARISON)
    # Every registered controller, the paper's pair first in its roles (the default of report).
    from wmrctl.registry import controller_names, default_controllers

    assert list(table["controller"]) == list(controller_names())
    assert list(table["controller"])[:2] == list(default_controllers())
    assert list(table["role"])[:2] == ["proposed", "baseline"]


def test_report_readme_links_every_file_and_prints_every_key(quick_report):
    """README.md links every figure and study file that exists, and lists every scenario key."""
    _, out = quick_report
    text = (out / "README.md").read_text(encoding="utf-8")
    links = set(re.findall(r"\]\(([^)]+)\)", text))
    assert links, "no links"
    assert all((out / link).is_file() for link in links)
    produced = {n for n in _files(out) if n.endswith((".png", ".csv", ".gif"))}
    assert produced <= links
    scenario = load_scenario()
    for name in SECTIONS:
        for f in dataclasses.fields(getattr(scenario, name)):
            assert f"| [{name}] | {f.name} |" in text
    for claim in ("better transient behaviour", "faster error convergence", "zero steady-state"):
        assert claim in text


def test_committed_reports_hold_what_the_command_writes(quick_report):
    """The committed reports/ has every file that `wmrctl report` produces (same names)."""
    _, out = quick_report
    produced = _files(out) - {".wmrctl-output"}
    missing = produced - _files(REPORTS)
    assert not missing, f"reports/ lacks {sorted(missing)}: regenerate it with wmrctl report"


def _fake(controller, err_x, err_y, settle):
    """A result with prescribed position errors (the claim rules read only these)."""
    t = np.linspace(0.0, 10.0, err_x.size)
    ts = pd.DataFrame({"time": t, "err_x": err_x, "err_y": err_y})
    metrics = {
        "iae_err_x": float(trapezoid(np.abs(err_x), t)),  # np.trapz on NumPy < 2.0
        "iae_err_y": float(trapezoid(np.abs(err_y), t)),
        "settle_err_x": settle, "settle_err_y": settle,
        "rmse_ss_err_x": 0.0, "rmse_ss_err_y": 0.0,
    }  # fmt: skip
    return SimulationResult(load_scenario(), controller, ts, metrics)


def test_claim_rules():
    """A proposed run that decays faster, without overshoot, to zero: all three claims hold;
    swapping the two runs turns "holds" into "does not hold"; a residual error inside the band
    but above 1 mm does not hold either (it is not zero: no "approximately")."""
    t = np.linspace(0.0, 10.0, 1001)
    fast = 0.5 * np.exp(-2.0 * t)
    slow = 0.5 * np.exp(-0.5 * t) * np.cos(1.5 * t)
    roles = paper_roles()
    proposed, baseline = roles["proposed"], roles["baseline"]
    good, bad = _fake(proposed, fast, fast, 2.0), _fake(baseline, slow, slow, 6.0)
    assert [c.verdict for c in judged.assess_claims([good, bad])] == ["holds"] * 3
    swapped = [dataclasses.replace(bad, controller=proposed),
               dataclasses.replace(good, controller=baseline)]  # fmt: skip
    verdicts = [c.verdict for c in judged.assess_claims(swapped)]
    assert verdicts[:2] == ["does not hold", "does not hold"]
    assert verdicts[2] == "does not hold"
    residual = 0.5 * np.exp(-2.0 * t) + 0.01  # 10 mm left, inside the 5 cm band
    small = [_fake(proposed, residual, residual, 2.0), bad]
    assert (
        max(judged.claim_numbers(small[0])[k] for k in ("steady_max_err_x", "steady_max_err_y"))
        < 0.05
    )
    assert [c.verdict for c in judged.assess_claims(small)][2] == "does not hold"


def test_animate_writes_a_gif_and_refuses_bad_output(tmp_path, capsys):
    """animate writes a multi-frame GIF; a non-.gif name or an existing file is one-line exit 2."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT)
    gif = tmp_path / "run.gif"
    args = ["animate", str(scenario), "--out", str(gif), "--engine", "direct", "--every", "20"]
    assert main(args) == 0
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 11
    capsys.readouterr()
    assert main(args) == 2  # exists, no --force
    assert main(["animate", str(scenario), "--out", str(tmp_path / "run.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("wmrctl: error: --out") for line in err)
    assert not (tmp_path / "run.png").exists()


def test_linearize_refuses_a_bad_scenario_in_one_line(tmp_path, capsys):
    """A malformed scenario is exit 2, one line, and no output folder."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\ndt = -1.0\n")
    out = tmp_path / "lin"
    assert main(["linearize", str(bad), "--out", str(out), "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "dt" in err[0]
    assert not out.exists()


# ----------------------------------------------------------------------------------------------
# Every registered controller beside the paper's pair


@dataclass(frozen=True)
class _LinearConfig(Section):
    """Linear feedback on the posture error (test plug-in of the report)."""

    k1: float = key(2.0, "1/s", "gain on e_x")
    k2: float = key(10.0, "1/m^2", "gain on e_y, times v_r")
    k3: float = key(3.0, "1/s", "gain on e_theta")


def _linear_law(step):
    # v = v_r cos e_θ + k1 e_x, w = w_r + k2 v_r e_y + k3 e_θ (Klančar et al. 2017, §3.3 form).
    g, r = step.gains, step.reference
    v = r.v * np.cos(step.e_theta) + g["k1"] * step.e_x
    w = r.w + g["k2"] * r.v * step.e_y + g["k3"] * step.e_theta
    return Command(v, w)


@pytest.fixture
def extra():
    """A style-less plug-in controller, registered for one test through the public path."""
    spec = register_controller(
        Controller(
            name="report_linear",
            config=_LinearConfig,
            law=_linear_law,
            presentation=Presentation(
                label="linear (report test)",
                citation="linear posture-error feedback, Klancar et al. 2017 §3.3",
            ),
        )  # fmt: skip
    )
    try:
        yield spec
    finally:
        unregister_controller(spec.name)


def _short():
    return with_overrides(load_scenario(), {"simulation.duration": 2.0})


def _runs(scenario, names):
    return {n: simulate(scenario, n, engine="direct") for n in names}


def test_every_controller_is_shown_beside_the_pair_and_claims_are_about_the_roles(tmp_path, extra):
    """A third controller appears in comparison.csv (in the runs' order, with no role), in the
    README's tables and controller list (label and reference), and in the path legend; the
    claims' numbers are those of the two roles only, whatever else is shown, and a quick
    report's verdicts are provisional. Nothing of another scenario (the repository's own fair
    comparison) is included unless passed."""
    sc = report.quick_scenario(load_scenario(), duration=1.0)
    roles = paper_roles()
    names = [extra.name, roles["proposed"], roles["baseline"]]
    runs = _runs(sc, names)
    reason = report.provisional_reason(sc)
    report.write_report(tmp_path, runs, judged.judge(runs, reason), quick=True)
    claims = judged.judge(runs, reason).claims
    table = pd.read_csv(tmp_path / report.COMPARISON)
    assert list(table["controller"]) == names
    assert list(table["role"].fillna("")) == ["", "proposed", "baseline"]
    text = (tmp_path / "README.md").read_text(encoding="utf-8")
    assert extra.label in text and extra.presentation.citation in text and "shown beside" in text
    assert f"| {extra.label} (`{extra.name}`) |" in text  # its row of the claim numbers
    assert all((tmp_path / link).is_file() for link in re.findall(r"\]\(([^)]+)\)", text))
    assert "Provisional verdicts" in text and "Fair comparison" not in text
    assert all("provisional" in c.verdict and "--quick" in str(c) for c in claims)
    pair = {n: runs[n] for n in (roles["proposed"], roles["baseline"])}
    assert list(claims) == judged.assess_claims(pair, reason)
    fig = plots.path_figure(list(runs.values()))
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {plots.label(n) for n in names} <= set(legend)


def test_style_of_a_controller_without_one_is_a_fixed_free_colour(extra):
    """A plug-in without a style gets a colour no registered controller declares, the same at
    every call; the mappings STYLE/LABELS follow the registry; an unknown name is an error."""
    declared = {spec.style.get("color") for spec in map(plots.get_controller, plots.LABELS)}
    colour = plots.style(extra.name)["color"]
    assert colour not in declared and plots.style(extra.name) == plots.style(extra.name)
    assert plots.STYLE[extra.name]["color"] == colour
    assert plots.LABELS[extra.name] == extra.label and "reference" in plots.STYLE
    with pytest.raises(UnknownControllerError, match="no_such_law"):
        plots.style("no_such_law")
    assert "no_such_law" not in plots.LABELS


def test_paper_figures_are_left_out_when_the_proposed_role_is_another_controller(
    tmp_path, extra, monkeypatch
):
    """With a proposed role that is not the paper's controller, the FLC figures and the
    feed-forward/feedback split are skipped (not drawn from another controller's section), and
    the README says so; the other figures are still written."""
    baseline = paper_roles()["baseline"]
    roles = {"proposed": extra.name, "baseline": baseline}
    monkeypatch.setattr(report, "paper_roles", lambda: roles)
    monkeypatch.setattr(judged, "paper_roles", lambda: roles)
    runs = _runs(_short(), [extra.name, baseline])
    written = report.write_figures(tmp_path, runs)
    assert set(written) == {n for n, _ in report.FIGURES} - report.PAPER_FIGURES
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(written)
    text = report.readme_text(runs[baseline].scenario, runs, judged.judge(runs), written, "a.gif")
    assert "they are left out" in text and "Table sign" not in text


def test_runs_without_a_role_or_of_two_scenarios_are_refused_in_one_line():
    """The report needs both roles of the paper's claims, one scenario, and keys that name their
    runs: each violation is a ReportError (a ValueError) naming the problem, in one line."""
    roles = paper_roles()
    sc = _short()
    base = simulate(sc, roles["baseline"], engine="direct")
    with pytest.raises(judged.ReportError, match=f"no run of '{roles['proposed']}'") as err:
        judged.assess_claims([base])
    assert "\n" not in str(err.value) and isinstance(err.value, ValueError)
    with pytest.raises(judged.ReportError, match="holds a run of"):
        judged.as_runs({roles["proposed"]: base})
    other = simulate(with_overrides(sc, {"simulation.duration": 1.0}), roles["proposed"],
                     engine="direct")  # fmt: skip
    with pytest.raises(judged.ReportError, match="one scenario"):
        judged.as_runs([other, base])
    with pytest.raises(judged.ReportError, match="folder must be a path"):
        report.write_report({base.controller: base}, "out", None)


# ----------------------------------------------------------------------------------------------
# Quick verdicts are provisional


def test_only_quick_verdicts_are_marked_provisional():
    """A quick report's claims print as provisional (the terminal line is str(claim) or
    "claim: verdict") and its README says so; a full report's claims and README do not."""
    sc = report.quick_scenario(load_scenario(), duration=1.0)
    runs = _runs(sc, paper_roles().values())
    reason = report.provisional_reason(sc)
    quick = judged.assess_claims(runs, reason)
    assert all(f"{c.claim}: {c.verdict}" == str(c) and reason in str(c) for c in quick)
    text = report.readme_text(sc, runs, judged.judge(runs, reason), [], "a.gif")
    assert "Provisional verdicts" in text
    final = judged.assess_claims(runs)
    assert [c.outcome for c in final] == [c.outcome for c in quick]
    assert not any("provisional" in str(c) for c in final)
    assert "rovisional" not in report.readme_text(sc, runs, judged.judge(runs), [], "a.gif")


# ----------------------------------------------------------------------------------------------
# Figures: no global state, limits drawn, clipped FLC inputs labelled as such


def test_figures_leave_the_backend_and_pyplot_alone(tmp_path):
    """Importing the reporting modules selects no backend, and the figures (PNG and GIF) are
    made outside pyplot: under a non-Agg backend (svg) the backend is unchanged and pyplot holds
    no figure afterwards."""
    code = f"""
import matplotlib
before = matplotlib.get_backend()
from wmrctl.reporting import animation, figures, plots, report
from wmrctl.engines.simulate import simulate
from wmrctl.scenario import with_overrides
from wmrctl.controllers.scenarios import load_scenario
sc = with_overrides(load_scenario(), {{"simulation.duration": 0.5}})
runs = [simulate(sc, "backstepping", engine="direct")]
plots.save(plots.path_figure(runs), r"{tmp_path / "p.png"}")
animation.animate(runs, r"{tmp_path / "a.gif"}", every=10)
import matplotlib.pyplot as plt
assert matplotlib.get_backend() == before == "svg", (before, matplotlib.get_backend())
assert plt.get_fignums() == [], plt.get_fignums()
"""
    env = {**__import__("os").environ, "MPLBACKEND": "svg"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with Image.open(tmp_path / "p.png") as im:
        assert im.format == "PNG"
    with Image.open(tmp_path / "a.gif") as im:
        assert im.format == "GIF"


def test_commands_figure_draws_the_robot_limits():
    """With [robot] v_max, w_max set, the commands figure has dotted lines at ±v_max and ±w_max
    (the commands sit on them while saturated) and a legend entry for them."""
    sc = with_overrides(_short(), {"robot.v_max": 0.8, "robot.w_max": 2.5})
    runs = [simulate(sc, n, engine="direct") for n in paper_roles().values()]
    fig = plots.commands_figure(runs)
    for ax, limit in zip(fig.axes[:2], (0.8, 2.5), strict=True):
        dotted = [ln for ln in ax.lines if ln.get_linestyle() == ":" and len(ln.get_ydata())]
        levels = {round(float(ln.get_ydata()[0]), 12) for ln in dotted}
        assert {limit, -limit} <= levels
        assert max(np.abs(ax.lines[1].get_ydata())) <= limit + 1e-12  # sent, after the limits
    assert "[robot] limits" in [t.get_text() for t in fig.legends[0].get_texts()]


def test_firing_figure_labels_a_clipped_input_as_clipped():
    """An FLC input beyond the universe is fuzzified at ±1: the axis label shows the clipped
    value and the value before the clip, never a normalised input outside [-1, 1] as if used."""
    config = load_scenario().controller_config(paper_roles()["proposed"])
    scale_ex = config.input_scale[0]
    fig = figures.firing_figure(config, [1.24 * scale_ex, 0.0, 0.0], 0.0, 1.0)
    ylabel = fig.axes[0].get_ylabel()
    assert "clipped to +1 normalised" in ylabel and "+1.24" in ylabel
    assert "clipped" not in fig.axes[0].get_xlabel()  # ∫e_x = 0 is inside the universe


def test_the_claims_are_also_judged_against_every_other_opponent(paper):
    """Each controller shown beside the pair gets a row of verdicts by the same rules, with it as
    the opponent; the steady-state claim (about the proposed controller alone) cannot move."""
    from wmrctl.analysis.claims import assess_claims, judge
    from wmrctl.cli.common import run_controllers
    from wmrctl.reporting.report import opponent_table

    sc = with_overrides(paper, {"simulation.duration": 6.0})
    pair = run_controllers(sc, ["fuzzy", "backstepping"], "direct", parallel=False)
    assert opponent_table(judge(pair)) == ""
    runs = run_controllers(sc, ["fuzzy", "backstepping", "integral_backstepping", "lqr"],
                           "direct", parallel=False)  # fmt: skip
    verdicts = judge(runs)
    claims = verdicts.claims
    assert list(verdicts.opponents) == ["integral_backstepping", "lqr"]
    text = opponent_table(verdicts)
    rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(rows) == 1 + 3  # header, the paper's baseline, two other opponents
    assert "`integral_backstepping`" in text and "`lqr`" in text
    steady = {c.claim: c.outcome for c in claims}["zero steady-state error"]
    for name in ("integral_backstepping", "lqr"):
        mine = {c.claim: c.outcome for c in assess_claims(runs, baseline=name)}
        assert mine["zero steady-state error"] == steady
