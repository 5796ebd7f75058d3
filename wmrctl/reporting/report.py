"""The paper-reproduction report (``wmrctl report``): figures, tables and verdicts from real runs.

:func:`write_report` takes the simulated runs of every controller to show on one scenario and
writes, into a folder: the paper's Figs. 4-7 and the extra signals as PNG
(:mod:`wmrctl.reporting.figures`), the FLCs made visible, an animation
(:mod:`wmrctl.reporting.animation`), ``comparison.csv`` (the metric table), ``scenario.toml``
(the scenario as run), the linearisation studies (:mod:`wmrctl.analysis.studies`, in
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
The paper claims the proposed controller has (1) better transient behaviour, (2) faster error
convergence and (3) zero steady-state error. On the world-frame position errors of Fig. 7
(``err_x = x_r − x``, ``err_y = y_r − y``):

1. *Transient*: IAE (∫|err| dt) and overshoot (the largest excursion to the side opposite to
   the initial error) of err_x and err_y; the claim holds if the proposed controller is better
   than the baseline on all four numbers, does not hold if on none, and holds partly otherwise.
2. *Convergence*: the settling time into the ``[metrics] band`` (the first time after which
   |err| stays within the band); same rule over err_x and err_y.
3. *Zero steady-state error*: the largest |err| over the final ``[metrics] steady_fraction``
   of the run; it holds if below :data:`ZERO_TOLERANCE_M` (zero to the millimetre), holds
   approximately if below the band, and does not hold otherwise. A persistent disturbance
   d(t) makes an exactly zero error impossible for any controller, so the baseline's value
   is printed beside it.

Verdicts of a ``quick`` report (runs cut to :data:`QUICK_DURATION_S` s) are *provisional*:
each verdict says so (:attr:`Claim.verdict`, what the command line prints), and so does the
README.

None of this says which controller is better in general: all use the scenario's gains, not
gains tuned by a common procedure. The claims under equal tuning (every controller tuned by the
same procedure and budget, scored on held-out families) come from a ``wmrctl bench`` result,
included only when the caller passes one (:mod:`wmrctl.reporting.bench_claims`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers import fuzzy as paper_controller
from ..engines.simulate import metrics_table
from ..registry import get_controller, paper_roles
from ..scenario import SECTIONS, scenario_to_toml, with_overrides
from . import figures, plots
from .text import markdown, table_cell

#: Below this steady-state error [m] the error counts as zero.
ZERO_TOLERANCE_M = 1e-3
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

CLAIMS = ("better transient behaviour", "faster error convergence", "zero steady-state error")


class ReportError(ValueError):
    """Input the report cannot be made from (one line naming the problem)."""


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, its verdict on the scenario, and the numbers deciding it.

    Attributes
    ----------
    claim : str
    outcome : str
        ``"holds"``, ``"holds partly"``, ``"holds approximately (...)"``, ``"does not hold"``
        or ``"cannot be assessed"``.
    evidence : str
        The numbers that decide it (proposed vs baseline).
    provisional : str
        Why the outcome is not final (runs cut short by ``--quick``); empty when it is.
    """

    claim: str
    outcome: str
    evidence: str
    provisional: str = ""

    @property
    def verdict(self) -> str:
        """The outcome, marked ``(provisional: ...)`` when it is not final."""
        if self.provisional:
            return f"{self.outcome} (provisional: {self.provisional})"
        return self.outcome

    def __str__(self) -> str:
        return f"{self.claim}: {self.verdict}"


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


def as_runs(results) -> dict:
    """The runs as an ordered dict name -> result, checked.

    Parameters
    ----------
    results : mapping name -> SimulationResult, or sequence of SimulationResult
        One run per registered controller to show, all of one scenario, including the paper's
        two roles (:func:`wmrctl.registry.paper_roles`). Order is kept (tables, legends).

    Raises
    ------
    ReportError
        If a key is not its run's controller, a controller is listed twice, the runs are of
        different scenarios, or a role of the paper's claims has no run.
    wmrctl.registry.UnknownControllerError
        If a run's controller is not registered.
    """
    if isinstance(results, Mapping):
        items = list(results.items())
        for name, r in items:
            if name != r.controller:
                raise ReportError(f"runs: key {name!r} holds a run of {r.controller!r}")
    else:
        items = [(r.controller, r) for r in results]
    runs = {}
    for name, r in items:
        get_controller(name)
        if name in runs:
            raise ReportError(f"runs: controller {name!r} listed twice")
        runs[name] = r
    if not runs:
        raise ReportError("runs: no runs to report")
    first = next(iter(runs.values())).scenario
    for name, r in runs.items():
        if r.scenario != first:
            raise ReportError(
                f"runs: {name!r} ran scenario {r.scenario.name!r}, not {first.name!r} like "
                f"{next(iter(runs))!r}: a report shows one scenario"
            )
    for role, name in paper_roles().items():
        if name not in runs:
            raise ReportError(
                f"runs: no run of {name!r}, the paper's {role} controller (runs: {', '.join(runs)})"
            )
    return runs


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


def overshoot(err):
    """Largest excursion [m] of ``err`` to the side opposite to its initial value (0 if none)."""
    err = np.asarray(err, dtype=float)
    sign = np.sign(err[0]) if err[0] != 0 else 1.0
    return float(max(0.0, np.nanmax(-sign * err)))


def steady_max(result):
    """Largest |err_x| and |err_y| [m] over the final ``steady_fraction`` of the run."""
    ts = result.timeseries
    t = ts["time"].to_numpy()
    frac = result.scenario.metrics.steady_fraction
    steady = t >= t[-1] - frac * (t[-1] - t[0])
    return tuple(float(np.nanmax(np.abs(ts[c].to_numpy()[steady]))) for c in ("err_x", "err_y"))


def claim_numbers(result) -> dict:
    """The numbers the claims are decided on, for one run (NaN for a run that is not ok)."""
    keys = ("iae_err_x", "iae_err_y", "overshoot_err_x", "overshoot_err_y", "settle_err_x",
            "settle_err_y", "steady_max_err_x", "steady_max_err_y")  # fmt: skip
    if not result.ok:
        return dict.fromkeys(keys, math.nan)
    m, ts = result.metrics, result.timeseries
    ss = steady_max(result)
    return {
        "iae_err_x": float(m["iae_err_x"]),
        "iae_err_y": float(m["iae_err_y"]),
        "overshoot_err_x": overshoot(ts["err_x"]),
        "overshoot_err_y": overshoot(ts["err_y"]),
        "settle_err_x": float(m["settle_err_x"]),
        "settle_err_y": float(m["settle_err_y"]),
        "steady_max_err_x": ss[0],
        "steady_max_err_y": ss[1],
    }


def _better(pairs):
    """Verdict of "proposed better" over (proposed, baseline) pairs (lower is better)."""
    wins = sum(p < b for p, b in pairs)
    if wins == len(pairs):
        return "holds"
    return "does not hold" if wins == 0 else "holds partly"


def _fmt(v, unit=""):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return f"{v:.4g}{' ' + unit if unit else ''}"


def assess_claims(results, provisional="", baseline=None):
    """Verdicts on the paper's three claims (module docstring): proposed vs baseline role.

    Parameters
    ----------
    results : mapping name -> SimulationResult, or sequence of SimulationResult
        Runs of one scenario, including both roles of :func:`wmrctl.registry.paper_roles`
        (other controllers' runs may be present; the claims are not about them).
    provisional : str
        Why the verdicts are not final (see :func:`provisional_reason`); empty for final ones.
    baseline : str, optional
        Judge the proposed controller against this controller of ``results`` instead of the
        baseline role (the same rules, another opponent: :func:`opponent_table`).

    Returns
    -------
    list of Claim
    """
    runs = as_runs(results)
    roles = paper_roles()
    pr, bl = runs[roles["proposed"]], runs[baseline or roles["baseline"]]
    # Raw labels: the claims are terminal text, escaped where they become Markdown.
    lab = {r.controller: get_controller(r.controller).label for r in (pr, bl)}
    vs = f"({lab[pr.controller]} vs {lab[bl.controller]})"
    if not (pr.ok and bl.ok):
        why = "; ".join(f"{r.controller}: {r.message}" for r in (pr, bl) if not r.ok)
        return [
            Claim(c, "cannot be assessed", f"a run is not a result ({why})", provisional)
            for c in CLAIMS
        ]
    np_, nb = claim_numbers(pr), claim_numbers(bl)
    claims = []

    pairs, parts = [], []
    for col, axis in (("err_x", "x"), ("err_y", "y")):
        iae = (np_[f"iae_{col}"], nb[f"iae_{col}"])
        ovs = (np_[f"overshoot_{col}"], nb[f"overshoot_{col}"])
        pairs += [iae, ovs]
        parts.append(
            f"IAE {axis}: {_fmt(iae[0], 'm·s')} vs {_fmt(iae[1], 'm·s')}; "
            f"overshoot {axis}: {_fmt(ovs[0], 'm')} vs {_fmt(ovs[1], 'm')}"
        )
    claims.append(Claim(CLAIMS[0], _better(pairs), "; ".join(parts) + f" {vs}", provisional))

    pairs = [(np_[f"settle_{c}"], nb[f"settle_{c}"]) for c in ("err_x", "err_y")]
    band = pr.scenario.metrics.band
    evidence = "; ".join(
        f"settling time into ±{band:g} m, {axis}: {_fmt(p, 's')} vs {_fmt(b, 's')}"
        for axis, (p, b) in zip("xy", pairs, strict=True)
    )
    claims.append(Claim(CLAIMS[1], _better(pairs), f"{evidence} {vs}", provisional))

    ss_p = (np_["steady_max_err_x"], np_["steady_max_err_y"])
    ss_b = (nb["steady_max_err_x"], nb["steady_max_err_y"])
    worst = max(ss_p)
    if worst < ZERO_TOLERANCE_M:
        outcome = "holds"
    elif worst < band:
        outcome = f"holds approximately (within ±{band:g} m, not zero)"
    else:
        outcome = "does not hold"
    frac = pr.scenario.metrics.steady_fraction
    evidence = (
        f"largest |error| over the final {frac:.0%} of the run, x: {_fmt(ss_p[0], 'm')}, "
        f"y: {_fmt(ss_p[1], 'm')} ({lab[bl.controller]} {_fmt(ss_b[0], 'm')}, "
        f"{_fmt(ss_b[1], 'm')}); steady-state RMS x: {_fmt(pr.metrics['rmse_ss_err_x'], 'm')}, "
        f"y: {_fmt(pr.metrics['rmse_ss_err_y'], 'm')}; zero means below "
        f"{ZERO_TOLERANCE_M * 1e3:g} mm"
    )
    claims.append(Claim(CLAIMS[2], outcome, evidence, provisional))
    return claims


def opponent_table(results, claims, provisional=""):
    """The paper's claims with every other controller shown as the opponent, as Markdown.

    The paper compares its controller with a baseline whose gains it never gives and which has
    neither integral action nor a feed-forward of the realised velocity, so a constant Δ alone
    leaves the baseline a steady error. Judging the proposed controller by the same rules
    against each other controller shown says which verdicts rest on that choice of opponent.
    Empty when only the paper's pair is shown.
    """
    runs = as_runs(results)
    roles = paper_roles()
    others = [n for n in runs if n not in roles.values()]
    if not others:
        return ""
    base = {c.claim: c.outcome for c in claims}
    rows = ["| opponent | " + " | ".join(CLAIMS) + " |", "|---" * (len(CLAIMS) + 1) + "|"]
    rows.append(
        f"| {_header(roles['baseline'])} (the paper's) | "
        + " | ".join(base[c] for c in CLAIMS)
        + " |"
    )
    changes = []
    for name in others:
        mine = {c.claim: c.outcome for c in assess_claims(runs, provisional, baseline=name)}
        rows.append(f"| {_header(name)} | " + " | ".join(mine[c] for c in CLAIMS) + " |")
        moved = [f"{c}: {base[c]} → {mine[c]}" for c in CLAIMS if mine[c] != base[c]]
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
        vals = " | ".join(_fmt(float(runs[c].metrics.get(col, math.nan))) for c in order)
        lines.append(f"| {_cell(label)} (`{col}`) | {unit} | {vals} |")
    return "\n".join(lines)


def _claim_number_rows(runs):
    cols = (("iae_err_x", "IAE x", "m·s"), ("iae_err_y", "IAE y", "m·s"),
            ("overshoot_err_x", "overshoot x", "m"), ("overshoot_err_y", "overshoot y", "m"),
            ("settle_err_x", "settling x", "s"), ("settle_err_y", "settling y", "s"),
            ("steady_max_err_x", "steady max x", "m"),
            ("steady_max_err_y", "steady max y", "m"))  # fmt: skip
    lines = [
        "| controller | " + " | ".join(f"{lab} [{u}]" for _, lab, u in cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name, r in runs.items():
        nums = claim_numbers(r)
        lines.append(
            f"| {_cell(_header(name))} | " + " | ".join(_fmt(nums[k]) for k, _, _ in cols) + " |"
        )
    return "\n".join(lines)


def readme_text(
    scenario, results, claims, figure_files, animation, linearization=None, provisional=""
):
    """The report's README.md (see the module docstring), as a string."""
    runs = as_runs(results)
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
        f"|error| over the final `steady_fraction` below {ZERO_TOLERANCE_M * 1e3:g} mm "
        "(approximately: below the band). Every controller uses the scenario's gains; none was "
        "tuned by a common procedure, so this is a check of the paper's figures on this "
        "scenario, not a ranking of the designs.",
        "",
        "The numbers the claims are decided on, for every controller shown:",
        "",
        _claim_number_rows(runs),
        "",
    ]
    opponents = opponent_table(runs, claims, provisional)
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


def write_report(folder, runs, *, quick=False, linearization=True, progress=None, bench=None):
    """Write the whole report into ``folder`` (an existing, empty folder).

    Parameters
    ----------
    folder : path-like
    runs : mapping name -> SimulationResult, or sequence of SimulationResult
        Every controller to show, in display order (tables, legends), all on one scenario, and
        always including both roles of :func:`wmrctl.registry.paper_roles` (the claims compare
        those two; the others are shown beside them). See :func:`quick_scenario` for the quick
        variant.
    quick : bool
        The runs are of :func:`quick_scenario`: the verdicts are marked provisional (returned
        claims and README); fewer animation frames and coarser linearisation grids. Every file
        is still written.
    linearization : bool
        Run the four linearisation studies into ``folder/linearization``.
    progress : callable, optional
        ``progress(message)`` before each step.
    bench : path-like, optional
        A ``wmrctl bench`` result folder: the claims under equal tuning
        (:func:`wmrctl.reporting.bench_claims.bench_section`) as their own section and one more
        returned claim. Default: none (a report shows only results of its own scenario).

    Returns
    -------
    list of Claim
        One per claim; ``str(claim)`` (or ``f"{c.claim}: {c.verdict}"``) is the terminal line,
        marked provisional for a quick report.

    Raises
    ------
    ReportError
        If ``runs`` lacks a role or mixes scenarios (checked before any file is written).
    wmrctl.reporting.bench_claims.BenchReportError
        If ``bench`` is not a bench result including both roles (checked before any file is
        written).
    """
    from ..analysis import physics_report
    from .animation import animate, frame_step

    if not isinstance(folder, str | os.PathLike):
        raise ReportError(
            f"write_report(folder, runs, ...): folder must be a path, got {type(folder).__name__}"
        )
    folder = Path(folder)
    say = progress or (lambda msg: None)
    runs = as_runs(runs)
    ordered = list(runs.values())
    scenario = ordered[0].scenario
    bench_judged = None
    if bench is not None:
        from .bench_claims import bench_claims

        # First, so that an unusable result is refused before anything is written.
        bench_judged = bench_claims(bench)
    provisional = provisional_reason(scenario) if quick else ""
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
    if linearization:
        from ..analysis import studies

        say("linearisation studies")
        lin = studies.run_all(scenario, folder / LINEARIZATION_DIR, quick=quick, progress=say)
        lin_text = studies.summary_markdown(lin, prefix=f"{LINEARIZATION_DIR}/")
    claims = assess_claims(runs, provisional)
    bench_text = ""
    if bench_judged is not None:
        from .bench_claims import bench_section

        bench_text, judged = bench_section(folder, bench, bench_judged)
        claims.append(
            Claim(
                f"better than the baseline under {judged.condition} "
                f"(bench suite {judged.suite}, version {judged.suite_version}, overall)",
                {"better": "holds", "worse": "does not hold"}.get(
                    judged.verdict, "cannot be decided (not distinguishable)"
                ),
                f"overall score ratio proposed / baseline {judged.overall[0]:.3g} "
                f"(95 % interval {judged.overall[1]:.3g} to {judged.overall[2]:.3g})",
            )
        )
    text = readme_text(
        scenario, runs, claims, figure_files, ANIMATION, lin_text, provisional=provisional
    )
    say("kinematic vs MuJoCo plant")
    # Every controller on the other plant too, side by side (a one-line note without mujoco).
    text += "\n" + physics_report.report_section(folder, ordered)
    text += bench_text
    (folder / "README.md").write_text(text, encoding="utf-8")
    return claims
