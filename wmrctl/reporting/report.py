"""The paper-reproduction report (``wmrctl report``): figures, tables and verdicts from real runs.

:func:`write_report` takes the simulated runs of every controller to show on one scenario, the
verdicts on the paper's claims, the linearisation studies and the runs on the other plant, all
computed beforehand (``wmrctl report`` computes them), and writes, into a folder: the paper's
Figs. 4-7 and the extra signals as PNG (:mod:`wmrctl.reporting.figures`), the FLCs made
visible, an animation
(:mod:`wmrctl.reporting.animation`), ``comparison.csv`` (the metric table), ``scenario.toml``
(the scenario as run), the linearisation studies (:mod:`wmrctl.reporting.studies`, in
``linearization/``) and a ``README.md`` that is generated entirely from these runs: the
scenario's values, the paper-reading choices, the metric table, links to every file, and whether
the paper's claims hold, with the numbers that decide it.

Roles, not names
----------------
The paper's claims are about two *roles* (:func:`wmrctl.registry.paper_roles`): its proposed
controller and the baseline it compares against. The verdicts compare those two runs; every
other controller in the runs is shown beside them (metric table, ``comparison.csv``, the claim
numbers, paths, errors, commands, animation) with its registered label, style and reference.
The FLC figures and the feed-forward/feedback split are of the paper's own controller
(:mod:`wmrctl.controllers.fuzzy`); they are left out when the proposed role is another
controller.

How the claims are decided
--------------------------
Not here: :mod:`wmrctl.analysis.claims` judges them (:func:`~wmrctl.analysis.claims.judge`,
its module docstring gives the rules) and this module shows the verdicts it is given. Verdicts
of a ``quick`` report (runs cut to :data:`QUICK_DURATION_S` s) are *provisional*: each verdict
says so (:attr:`wmrctl.analysis.claims.Claim.verdict`, what the command line prints), and so
does the README.

None of this says which controller is better in general: all use the scenario's gains, not
gains tuned by a common procedure. The claims under equal tuning (every controller tuned by the
same procedure and budget, scored on held-out families) come from a ``wmrctl bench`` result,
included only when the caller passes one (:mod:`wmrctl.bench.claims`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from pathlib import Path

from ..analysis.claims import CLAIMS, ZERO_TOLERANCE_M, ReportError, as_runs, number_text
from ..controllers import fuzzy as paper_controller
from ..controllers.scenarios import SECTIONS
from ..engines.simulate import metrics_table
from ..registry import get_controller, paper_roles
from ..scenario import scenario_to_toml, with_overrides
from . import figures, plots
from .text import markdown, table_cell

#: Duration [s] of the runs of ``--quick`` (the test's report; every file is still written).
QUICK_DURATION_S = 6.0
#: Frames of the quick report's animation.
QUICK_FRAMES = 12
#: The project's page of paper-reading notes (misprints, open choices, what was chosen and why).
PAPER_NOTES = "docs/paper-notes.md"

# (file name, caption) of every figure, in README order. The last four are of the paper's own
# controller and are written only when it has the proposed role (PAPER_FIGURES).
FIGURES = (
    ("fig4_reference_velocities.png", "Fig. 4: reference linear and angular velocities"),
    ("fig5_paths.png", "Fig. 5: reference and robot paths (start and direction marked)"),
    ("fig6_disturbance.png", "Fig. 6: disturbance signals d(t)"),
    ("fig7a_error_x.png", "Fig. 7a: tracking error in x, x_r − x"),
    ("fig7b_error_y.png", "Fig. 7b: tracking error in y, y_r − y"),
    ("heading_error.png", "Heading error e_θ of every controller"),
    ("commands.png", "Commands v and w of every controller, with the [robot] limits"),
    ("feedforward_feedback.png", "Proposed controller: feed-forward and feedback parts"),
    ("flc_membership.png", "FLC input membership functions, in physical units"),
    ("flc_surfaces.png", "FLC control surfaces, normalised and in physical units"),
    ("flc_firing.png", "Rule firing strengths of both FLCs at one transient instant"),
)
PAPER_FIGURES = frozenset(
    ("feedforward_feedback.png", "flc_membership.png", "flc_surfaces.png", "flc_firing.png")
)
ANIMATION = "animation.gif"
COMPARISON = "comparison.csv"
LINEARIZATION_DIR = "linearization"

# Metric columns shown in README's table (comparison.csv has all of them).
README_METRICS = (
    ("iae_err_x", "IAE x_r − x", "m·s"),
    ("iae_err_y", "IAE y_r − y", "m·s"),
    ("ise_err_x", "ISE x_r − x", "m²·s"),
    ("ise_err_y", "ISE y_r − y", "m²·s"),
    ("itae_e_theta", "ITAE e_θ", "rad·s²"),
    ("maxabs_err_x", "max |x_r − x|", "m"),
    ("maxabs_err_y", "max |y_r − y|", "m"),
    ("settle_err_x", "settling time x", "s"),
    ("settle_err_y", "settling time y", "s"),
    ("rmse_ss_err_x", "steady-state RMS x", "m"),
    ("rmse_ss_err_y", "steady-state RMS y", "m"),
    ("rmse_e_theta", "RMS e_θ", "rad"),
    ("effort_v", "effort ∫v² dt", "m²/s"),
    ("effort_w", "effort ∫w² dt", "rad²/s"),
)


def quick_scenario(scenario, duration=QUICK_DURATION_S):
    """``scenario`` cut to about ``duration`` seconds (a whole number of samples)."""
    dt = scenario.simulation.dt
    n = max(2, round(min(duration, scenario.simulation.duration) / dt))
    return with_overrides(scenario, {"simulation.duration": n * dt})


def provisional_reason(scenario) -> str:
    """Why a quick report's verdicts are not final, for its terminal lines and README."""
    return (
        f"--quick runs of {scenario.simulation.duration:g} s; "
        "run the report without --quick to decide"
    )


# --------------------------------------------------------------------------------------------
# The runs


def _role_of(name) -> str:
    for role, n in paper_roles().items():
        if n == name:
            return role
    return ""


def is_paper_controller(name) -> bool:
    """Whether ``name`` is the paper's feed-forward + fuzzy controller (of the FLC figures)."""
    return get_controller(name) is paper_controller.CONTROLLER


# --------------------------------------------------------------------------------------------
# Claims


def opponent_table(verdicts):
    """The paper's claims with every other controller shown as the opponent, as Markdown.

    The paper compares its controller with a baseline whose gains it never gives and which has
    neither integral action nor a feed-forward of the realised velocity, so a constant Δ alone
    leaves the baseline a steady error. The verdicts against each other controller shown
    (``opponents`` of :class:`~wmrctl.analysis.claims.Verdicts`) say which verdicts rest on that
    choice of opponent. Empty when only the paper's pair is shown.
    """
    roles = paper_roles()
    if not verdicts.opponents:
        return ""
    base = {c.claim: c.outcome for c in verdicts.claims}
    rows = ["| opponent | " + " | ".join(CLAIMS) + " |", "|---" * (len(CLAIMS) + 1) + "|"]
    rows.append(
        f"| {_header(roles['baseline'])} (the paper's) | "
        + " | ".join(base[c] for c in CLAIMS)
        + " |"
    )
    changes = []
    for name, judged in verdicts.opponents.items():
        mine = {c.claim: c.outcome for c in judged}
        rows.append(f"| {_header(name)} | " + " | ".join(mine[c] for c in CLAIMS) + " |")
        moved = [f"{c}: {was} → {now}" for c, was, now in verdicts.moved(name)]
        if moved:
            changes.append(f"against {_label(name)} (`{name}`): " + "; ".join(moved))
    text = "\n".join(rows) + "\n\n"
    if changes:
        text += "Verdicts that depend on the opponent: " + "; ".join(changes) + "."
    else:
        text += "No verdict depends on which of these opponents is chosen."
    text += (
        " The steady-state claim is about the proposed controller alone (its own largest error),"
        " so only the comparative claims can move."
    )
    return text


# --------------------------------------------------------------------------------------------
# Figures


def firing_state(result):
    """The instant of :func:`wmrctl.reporting.figures.firing_instant` and the FLC inputs at it.

    ``result`` is a run of the paper's controller. ∫e_x is rebuilt from the logged e_x with the
    controller's own update (forward Euler, clamped), so it is the state the fuzzy block held at
    that sample.

    Returns
    -------
    time : float
    e : numpy.ndarray, shape (3,)
    int_ex : float
    """
    sc = result.scenario
    config = sc.controller_config(result.controller)
    ts = result.timeseries
    k = figures.firing_instant(result)
    limit = config.integral_limit * config.input_scale[1]
    int_ex = 0.0
    for e_x in ts["e_x"].to_numpy()[:k]:
        int_ex = float(paper_controller.integral_update(int_ex, e_x, sc.simulation.dt, limit))
    e = ts[["e_x", "e_y", "e_theta"]].to_numpy()[k]
    return float(ts["time"].iloc[k]), e, int_ex


def figure_names(runs) -> list[str]:
    """The figures of :data:`FIGURES` a report of ``runs`` has, in README order."""
    proposed = paper_roles()["proposed"]
    with_paper = is_paper_controller(proposed) and proposed in runs
    return [name for name, _ in FIGURES if with_paper or name not in PAPER_FIGURES]


def write_figures(folder, results):
    """Write the figures of :func:`figure_names` into ``folder``; return their file names."""
    folder = Path(folder)
    runs = as_runs(results)
    ordered = list(runs.values())
    proposed = runs[paper_roles()["proposed"]]
    sc = proposed.scenario
    made = {
        "fig4_reference_velocities.png": lambda: figures.reference_velocities_figure(proposed),
        "fig5_paths.png": lambda: figures.path_figure(ordered),
        "fig6_disturbance.png": lambda: figures.disturbance_figure(proposed),
        "fig7a_error_x.png": lambda: figures.error_figure(
            ordered, "err_x", "x_r − x [m]\n(world frame)", "Fig. 7a — tracking error in x"
        ),
        "fig7b_error_y.png": lambda: figures.error_figure(
            ordered, "err_y", "y_r − y [m]\n(world frame)", "Fig. 7b — tracking error in y"
        ),
        "heading_error.png": lambda: figures.error_figure(
            ordered,
            "e_theta",
            "e_θ [rad]\n(heading, any frame)",
            "Heading error e_θ = θ_r − θ (wrapped)",
        ),
        "commands.png": lambda: figures.commands_figure(ordered),
    }
    names = figure_names(runs)
    if PAPER_FIGURES <= set(names):
        config = sc.controller_config(proposed.controller)
        time, e, int_ex = firing_state(proposed)
        made |= {
            "feedforward_feedback.png": lambda: figures.feedforward_feedback_figure(proposed),
            "flc_membership.png": lambda: figures.membership_figure(config),
            "flc_surfaces.png": lambda: figures.surfaces_figure(config),
            "flc_firing.png": lambda: figures.firing_figure(config, e, int_ex, time),
        }
    for name in names:
        plots.save(made[name](), folder / name)
    return names


# --------------------------------------------------------------------------------------------
# README


def _value_text(value):
    if value is None:
        return "not set"
    if isinstance(value, float):
        return f"{value:.10g}"
    if isinstance(value, tuple):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    return str(value)


def scenario_table(scenario):
    """Markdown table of every key of every section: value, unit, meaning."""
    lines = ["| section | key | value | unit | meaning |", "|---|---|---|---|---|"]
    lines.append(f"| | name | {markdown(scenario.name)} | | scenario name |")
    for name in SECTIONS:
        obj = getattr(scenario, name)
        for f in dataclasses.fields(obj):
            meta = f.metadata
            value = _value_cell(getattr(obj, f.name))
            lines.append(
                f"| [{name}] | {f.name} | {value} | {_cell(meta.get('unit', ''))} | "
                f"{_cell(meta.get('doc', ''))} |"
            )
    return "\n".join(lines)


def _cell(text) -> str:
    """Composed Markdown safe inside a table cell (one line, no column breaks); user text in it
    is already escaped by :func:`wmrctl.reporting.text.markdown`."""
    return table_cell(text)


def _value_cell(value) -> str:
    """A scenario value in a table cell: numbers as they are, text (a plug-in section's string
    keys are the user's) escaped."""
    text = _value_text(value)
    has_text = isinstance(value, str) or (
        isinstance(value, tuple) and any(isinstance(v, str) for v in value)
    )
    return markdown(text) if has_text else _cell(text)


def _label(name) -> str:
    """A controller's label as Markdown (a plug-in's label is the user's text)."""
    return markdown(get_controller(name).label)


def _module_path(spec) -> str:
    """Repository path of the module that defines a controller's law (``wmrctl/…/x.py``)."""
    module = getattr(spec.law, "__module__", "") or ""
    if module.startswith("wmrctl."):
        return module.replace(".", "/") + ".py"
    # A plug-in: its file's name (a --plugin FILE.py gets a generated module name), else the module.
    file = getattr(sys.modules.get(module), "__file__", None)
    return f"plug-in {Path(file).name if file else module or 'of unknown origin'}"


def _gains_text(spec, config) -> str:
    parts = []
    for f in dataclasses.fields(config):
        unit = f.metadata.get("unit", "")
        value = _value_text(getattr(config, f.name))
        parts.append(f"{f.name} = {value}{' ' + unit if unit else ''}")
    return ", ".join(parts) or "no gains"


def controllers_text(scenario, runs) -> list[str]:
    """One bullet per controller shown: its role, what it is (its citation), its gains."""
    out = []
    for name in runs:
        spec = get_controller(name)
        role = _role_of(name)
        role_text = f"the paper's {role} controller" if role else "shown beside the paper's pair"
        what = (
            markdown(spec.presentation.citation)
            if spec.presentation.citation
            else "no reference given by the plug-in"
        )
        out.append(
            f"**{_label(name)}** (`{name}`, {role_text}; `{_module_path(spec)}`): {what}. "
            f"Gains `[{spec.section}]`: {_gains_text(spec, scenario.controller_config(name))}."
        )
    return out


def paper_reading_choices(scenario, runs=None):
    """The paper-reading choices the runs depend on, with this scenario's values.

    Each item names the module whose docstring gives the full reasoning. The items on the FLC,
    eq. (9) and the integral are shown when the paper's own controller is among ``runs``.
    """
    sim = scenario.simulation
    items = [
        "**Plant** (`wmrctl/core/plant.py`): eq. (1) with ΔS = Δ·S(q), a constant "
        f"Δ = {scenario.plant.uncertainty:g} (the robot realises (1 + Δ) times the commanded "
        "velocities) and an additive world-frame disturbance d(t); the command is held over each "
        f"sample (zero-order hold) and eq. (1) integrated by RK4 with {sim.substeps} substeps, "
        "d(t) evaluated at the substep times.",
        "**Reference** (`wmrctl/core/trajectory.py`): eqs. (6)-(7) from the exact path "
        "derivatives, eq. (7) corrected to w_r = (ẋ_r ÿ_r − ẏ_r ẍ_r)/(ẋ_r² + ẏ_r²); the "
        "reference heading is unwrapped (continuous over laps); where the reference stands "
        "still w_r = 0 and θ_r holds.",
        "**Posture error** (`wmrctl/core/posture.py`): eq. (4) in the robot frame, e_θ wrapped "
        "to (−π, π]; eq. (5) is read as the time derivative of eq. (4) for the nominal plant "
        "(Δ = 0, d = 0).",
    ]
    names = list(runs) if runs is not None else [paper_roles()["proposed"]]
    for name in names:
        if not is_paper_controller(name):
            continue
        fz = scenario.controller_config(name)
        mode = fz.velocity_error
        s = fz.input_scale
        where = f"`{_module_path(get_controller(name))}`"
        items += [
            f"**Table sign** ({where}): Tables I-II kept exactly as printed; the FLC outputs are "
            f"multiplied by TABLE_SIGN = {paper_controller.TABLE_SIGN:g} (k_v, k_w > 0), because "
            "a positive e_x needs more forward speed while the tables map (PL, PL) to NL.",
            f'**Delayed velocity error** ({where}): eq. (9) with velocity_error = "{mode}"; '
            + (
                "v_e(k−1) is the command of the previous sample minus the velocity the robot "
                "realised over it, estimated from two consecutive measured poses (the reading "
                "of the text's intent). It needs the same external pose measurement the "
                "feedback uses: wheel odometry with the nominal wheel radius would see neither "
                "Δ (a wheel-radius error) nor d(t)."
                if mode == "measured"
                else "v_e(k−1) = v_k(k−1) − v_fb(k−1) as printed, which by eq. (8) is v_ff(k−1)."
            )
            + f' γ = [{fz.gamma[0]:g}, {fz.gamma[1]:g}]; "t − 1" is one controller sample '
            f"(dt = {sim.dt:g} s) back.",
            f'**Integral** ({where}): ∫e_x dt of eq. (10) ("dx" read as dt), forward Euler, '
            f"clamped at ±{fz.integral_limit:g}·{s[1]:g} m·s (anti-windup: the FLC clips its "
            "inputs to the universe anyway).",
            "**Fuzzy inference** (`wmrctl/core/fuzzy.py`): eq. (12) is product inference with "
            "center-average defuzzification over output singletons at the seven term centres "
            "(NL … PL evenly on [−1, 1]); eq. (13) with its missing exp restored, Gaussian "
            f"widths σ = {fz.sigma:g} and heights a = 1; inputs clipped to the universe [−1, 1] "
            f"after scaling by e_x: {s[0]:g} m, ∫e_x: {s[1]:g} m·s, e_y: {s[2]:g} m, e_θ: "
            f"{s[3]:g} rad; output gains k_v = {fz.kv:g} m/s, k_w = {fz.kw:g} rad/s.",
        ]
    items.append(
        "**Initial pose**: the paper's \"q_r(t) = [0 0 0]\" is read as the robot's initial pose "
        f"q(0) = [{', '.join(f'{v:g}' for v in sim.initial_pose)}]."
    )
    return items


def _header(name) -> str:
    role = _role_of(name)
    return f"{_label(name)} (`{name}`{', ' + role if role else ''})"


def _metric_rows(runs):
    order = list(runs)
    head = "| metric | unit | " + " | ".join(_cell(_header(c)) for c in order) + " |"
    lines = [head, "|---|---|" + "---|" * len(order)]
    lines.append("| status | | " + " | ".join(runs[c].status for c in order) + " |")
    for col, label, unit in README_METRICS:
        vals = " | ".join(number_text(float(runs[c].metrics.get(col, math.nan))) for c in order)
        lines.append(f"| {_cell(label)} (`{col}`) | {unit} | {vals} |")
    return "\n".join(lines)


def _claim_number_rows(numbers):
    cols = (("iae_err_x", "IAE x", "m·s"), ("iae_err_y", "IAE y", "m·s"),
            ("overshoot_err_x", "overshoot x", "m"), ("overshoot_err_y", "overshoot y", "m"),
            ("settle_err_x", "settling x", "s"), ("settle_err_y", "settling y", "s"),
            ("steady_max_err_x", "steady max x", "m"),
            ("steady_max_err_y", "steady max y", "m"))  # fmt: skip
    lines = [
        "| controller | " + " | ".join(f"{lab} [{u}]" for _, lab, u in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name, nums in numbers.items():
        lines.append(
            f"| {_cell(_header(name))} | "
            + " | ".join(number_text(nums[k]) for k, _, _ in cols)
            + " |"
        )
    return "\n".join(lines)


def readme_text(scenario, results, verdicts, figure_files, animation, linearization=None):
    """The report's README.md (see the module docstring), as a string.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    results : mapping name -> SimulationResult, or sequence of SimulationResult
    verdicts : wmrctl.analysis.claims.Verdicts
        The claims judged on ``results`` (:func:`wmrctl.analysis.claims.judge`).
    figure_files : sequence of str
        The figures written (:func:`write_figures`).
    animation : str
        The animation's file name.
    linearization : str, optional
        The studies' Markdown (:func:`wmrctl.reporting.studies.summary_markdown`).
    """
    runs = as_runs(results)
    claims, provisional = verdicts.claims, verdicts.provisional
    roles = paper_roles()
    sim = scenario.simulation
    engine_note = ", ".join(f"{c}: {r.status}" for c, r in runs.items())
    extra = [n for n in runs if not _role_of(n)]
    out = [
        f"# Reproduction report: {markdown(scenario.name)}",
        "",
        "Generated by `wmrctl report` from fresh simulations of every controller shown on this "
        "scenario; every number and figure below comes from those runs. Regenerate with "
        "`wmrctl report [SCENARIO] --out DIR --force`.",
        "",
        f"Runs: {sim.duration:g} s at dt = {sim.dt:g} s ({scenario.n_samples} samples), "
        f"{scenario.plant.model} plant; {engine_note}.",
        "",
    ]
    if provisional:
        out += [
            f"> **Provisional verdicts.** This is a quick report ({provisional}): the runs are "
            "too short for the transient, convergence and steady-state claims to be decided. "
            "Every verdict below is provisional.",
            "",
        ]
    out += [
        "## Do the paper's claims hold on this scenario?",
        "",
        f"The claims compare the paper's proposed controller, {_header(roles['proposed'])}, "
        f"with its baseline, {_header(roles['baseline'])}"
        + (
            f"; {', '.join(_header(n) for n in extra)} "
            f"{'is' if len(extra) == 1 else 'are'} shown beside them, not judged."
            if extra
            else "."
        ),
        "",
        "| claim | verdict | deciding numbers |",
        "|---|---|---|",
    ]
    # The claims are terminal text too (str(claim)): escaped here, where they become Markdown.
    out += [f"| {markdown(c.claim)} | **{c.verdict}** | {markdown(c.evidence)} |" for c in claims]
    out += [
        "",
        "Rules (from `wmrctl/reporting/report.py`): transient = IAE and overshoot of x_r − x and "
        "y_r − y (better on all four: holds; on none: does not hold; else partly); convergence "
        "= settling time of both into the `[metrics] band`; zero steady-state error = largest "
        f"|error| over the final `steady_fraction` below {ZERO_TOLERANCE_M * 1e3:g} mm (an "
        "error inside the settling band but above that is not zero). Every controller uses the "
        "scenario's gains; none was "
        "tuned by a common procedure, so this is a check of the paper's figures on this "
        "scenario, not a ranking of the designs.",
        "",
        "The numbers the claims are decided on, for every controller shown:",
        "",
        _claim_number_rows(verdicts.numbers),
        "",
    ]
    opponents = opponent_table(verdicts)
    if opponents:
        out += [
            "### The same claims against every other opponent",
            "",
            "The paper's baseline has neither integral action nor a feed-forward of the "
            "realised velocity, so the constant Δ alone leaves it a steady error that the "
            "proposed controller's ∫e_x and eq. (9) remove. Judged by the same rules against "
            "each other controller shown (among them one with integral action), the verdicts "
            "are:",
            "",
            opponents,
            "",
        ]
    out += [
        "## Controllers",
        "",
    ]
    out += [f"- {item}" for item in controllers_text(scenario, runs)]
    out += [
        "",
        "## Metrics",
        "",
        _metric_rows(runs),
        "",
        f"All metric columns: [`{COMPARISON}`]({COMPARISON}) (definitions in "
        "`wmrctl/core/metrics.py`). The scenario as run: [`scenario.toml`](scenario.toml).",
        "",
        "## Figures",
        "",
    ]
    captions = dict(FIGURES)
    for name in figure_files:
        out += [f"### {captions[name]}", "", f"![{captions[name]}]({name})", ""]
    proposed = roles["proposed"]
    if not is_paper_controller(proposed):
        out += [
            "The feed-forward/feedback split and the FLC figures are of the paper's own "
            f"controller; the proposed role is `{proposed}` here, so they are left out.",
            "",
        ]
    out += [
        "### Animation",
        "",
        f"Every robot following the reference, with trails and headings: [`{animation}`]"
        f"({animation}) (also `wmrctl animate [SCENARIO] --out FILE.gif`).",
        "",
        f"![animation]({animation})",
        "",
    ]
    if linearization is not None:
        out += ["## Linearisation studies", "", linearization, ""]
    out += [
        "## Paper-reading choices",
        "",
        f"The paper leaves these open or misprints them (the project's notes: `{PAPER_NOTES}`); "
        "the runs above use:",
        "",
    ]
    out += [f"- {item}" for item in paper_reading_choices(scenario, runs)]
    out += ["", "## Scenario", "", "Every key, as run:", "", scenario_table(scenario), ""]
    return "\n".join(out)


# --------------------------------------------------------------------------------------------
# The whole report


def write_report(
    folder, runs, verdicts, *, quick=False, studies=None, plants=None, bench=None, progress=None
):
    """Write the whole report into ``folder`` (an existing, empty folder) from computed results.

    Nothing is simulated or judged here: the runs, the verdicts, the studies and the other
    plant's runs come computed (``wmrctl report`` computes them, :mod:`wmrctl.cli.report`).

    Parameters
    ----------
    folder : path-like
    runs : mapping name -> SimulationResult, or sequence of SimulationResult
        Every controller to show, in display order (tables, legends), all on one scenario, and
        always including both roles of :func:`wmrctl.registry.paper_roles` (the claims compare
        those two; the others are shown beside them). See :func:`quick_scenario` for the quick
        variant.
    verdicts : wmrctl.analysis.claims.Verdicts
        The claims judged on ``runs`` (:func:`wmrctl.analysis.claims.judge`; provisional for
        quick runs, with the bench claim when ``bench`` is given).
    quick : bool
        Fewer animation frames (the runs are of :func:`quick_scenario`). Every file is still
        written.
    studies : wmrctl.analysis.studies.Studies, optional
        The four linearisation studies of the runs' scenario, written into
        ``folder/linearization``; None leaves them out.
    plants : wmrctl.analysis.physics_report.PlantComparison, optional
        The runs on the other plant too (:func:`wmrctl.analysis.physics_report.compare_plants`),
        the "kinematic vs MuJoCo" section; None leaves it out.
    bench : path-like, optional
        The ``wmrctl bench`` result folder ``verdicts.bench`` judged: its section (figure and
        leaderboard copied in).
    progress : callable, optional
        ``progress(message)`` before each step.

    Raises
    ------
    ReportError
        If ``runs`` lacks a role or mixes scenarios, or ``bench`` and ``verdicts.bench`` do not
        come together (checked before any file is written).
    """
    from .animation import animate, frame_step

    if not isinstance(folder, str | os.PathLike):
        raise ReportError(
            f"write_report(folder, runs, ...): folder must be a path, got {type(folder).__name__}"
        )
    folder = Path(folder)
    say = progress or (lambda msg: None)
    runs = as_runs(runs)
    if (bench is None) != (verdicts.bench is None):
        raise ReportError(
            "write_report: bench (the result folder) and verdicts.bench (its judgement) come "
            "together"
        )
    ordered = list(runs.values())
    scenario = ordered[0].scenario
    say("figures")
    figure_files = write_figures(folder, runs)
    say("animation")
    n = len(ordered[0].timeseries)
    animate(ordered, folder / ANIMATION, every=frame_step(n, QUICK_FRAMES) if quick else None)
    table = metrics_table(ordered)
    table.insert(1, "role", [_role_of(name) for name in runs])
    table.to_csv(folder / COMPARISON, index=False, float_format="%.10g")
    (folder / "scenario.toml").write_text(scenario_to_toml(scenario), encoding="utf-8")
    lin_text = None
    if studies is not None:
        from .studies import summary_markdown, write_studies

        say("writing the linearisation studies")
        write_studies(folder / LINEARIZATION_DIR, studies)
        lin_text = summary_markdown(studies, prefix=f"{LINEARIZATION_DIR}/")
    bench_text = ""
    if bench is not None:
        from .bench_claims import bench_section

        bench_text, _ = bench_section(folder, bench, verdicts.bench)
    text = readme_text(scenario, runs, verdicts, figure_files, ANIMATION, lin_text)
    if plants is not None:
        from .physics import report_section

        say("writing the kinematic vs MuJoCo section")
        # Every controller on the other plant too, side by side (a one-line note without mujoco).
        text += "\n" + report_section(folder, plants)
    text += bench_text
    (folder / "README.md").write_text(text, encoding="utf-8")
