"""The paper's claims judged on one scenario's runs: typed verdicts, no text for a page.

The reproduction report (:mod:`wmrctl.reporting.report`) shows these verdicts; it does not
decide them. The paper claims the proposed controller has (1) better transient behaviour,
(2) faster error convergence and (3) zero steady-state error. On the world-frame position
errors of Fig. 7 (``err_x = x_r − x``, ``err_y = y_r − y``):

1. *Transient*: IAE (∫|err| dt) and overshoot (the largest excursion to the side opposite to
   the initial error) of err_x and err_y; the claim holds if the proposed controller is better
   than the baseline on all four numbers, does not hold if on none, and holds partly otherwise.
2. *Convergence*: the settling time into the ``[metrics] band`` (the first time after which
   |err| stays within the band); same rule over err_x and err_y.
3. *Zero steady-state error*: the largest |err| over the final ``[metrics] steady_fraction``
   of the run; it holds if below :data:`ZERO_TOLERANCE_M` (zero to the millimetre) and does
   not hold otherwise. There is no "approximately": an error that stays centimetres off the
   reference is not zero, even inside the settling band (issue 20: 25.6 mm was once called
   "holds approximately"). A persistent disturbance d(t) makes an exactly zero error
   impossible for any controller, so the baseline's value is printed beside it.

The claims are about two *roles* (:func:`wmrctl.registry.paper_roles`): the paper's proposed
controller and its baseline. :func:`judge` also judges the proposed controller, by the same
rules, against every other controller shown (``Verdicts.opponents``) and, given a bench
result's judgement, adds the claim under equal tuning. Verdicts of quick runs are
*provisional* (:attr:`Claim.verdict` says so).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..registry import get_controller, paper_roles

__all__ = [
    "CLAIMS",
    "ZERO_TOLERANCE_M",
    "Claim",
    "ReportError",
    "Verdicts",
    "as_runs",
    "assess_claims",
    "bench_claim",
    "claim_numbers",
    "judge",
    "number_text",
    "overshoot",
    "steady_max",
]

#: Below this steady-state error [m] the error counts as zero.
ZERO_TOLERANCE_M = 1e-3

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
        ``"holds"``, ``"holds partly"``, ``"does not hold"``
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


def number_text(v, unit=""):
    """A number for the claims' evidence and tables: 4 significant digits, "n/a", "never"."""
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
        Why the verdicts are not final (see
        :func:`~wmrctl.reporting.report.provisional_reason`); empty for final ones.
    baseline : str, optional
        Judge the proposed controller against this controller of ``results`` instead of the
        baseline role (the same rules, another opponent:
        :func:`~wmrctl.reporting.report.opponent_table`).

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
            f"IAE {axis}: {number_text(iae[0], 'm·s')} vs {number_text(iae[1], 'm·s')}; "
            f"overshoot {axis}: {number_text(ovs[0], 'm')} vs {number_text(ovs[1], 'm')}"
        )
    claims.append(Claim(CLAIMS[0], _better(pairs), "; ".join(parts) + f" {vs}", provisional))

    pairs = [(np_[f"settle_{c}"], nb[f"settle_{c}"]) for c in ("err_x", "err_y")]
    band = pr.scenario.metrics.band
    evidence = "; ".join(
        f"settling time into ±{band:g} m, {axis}: {number_text(p, 's')} vs {number_text(b, 's')}"
        for axis, (p, b) in zip("xy", pairs, strict=True)
    )
    claims.append(Claim(CLAIMS[1], _better(pairs), f"{evidence} {vs}", provisional))

    ss_p = (np_["steady_max_err_x"], np_["steady_max_err_y"])
    ss_b = (nb["steady_max_err_x"], nb["steady_max_err_y"])
    worst = max(ss_p)
    outcome = "holds" if worst < ZERO_TOLERANCE_M else "does not hold"
    frac = pr.scenario.metrics.steady_fraction
    evidence = (
        f"largest |error| over the final {frac:.0%} of the run, x: {number_text(ss_p[0], 'm')}, "
        f"y: {number_text(ss_p[1], 'm')} ({lab[bl.controller]} {number_text(ss_b[0], 'm')}, "
        f"{number_text(ss_b[1], 'm')}); steady-state RMS x: "
        f"{number_text(pr.metrics['rmse_ss_err_x'], 'm')}, "
        f"y: {number_text(pr.metrics['rmse_ss_err_y'], 'm')}; zero means below "
        f"{ZERO_TOLERANCE_M * 1e3:g} mm"
    )
    claims.append(Claim(CLAIMS[2], outcome, evidence, provisional))
    return claims


@dataclass(frozen=True)
class Verdicts:
    """The paper's claims judged on one scenario's runs (:func:`judge`).

    Attributes
    ----------
    claims : tuple of Claim
        The three claims, proposed vs baseline role, then (with a bench result) the claim
        under equal tuning.
    numbers : dict of str to dict
        :func:`claim_numbers` of every run shown, in display order (m, m·s, s).
    opponents : dict of str to tuple of Claim
        The three claims with each other controller shown as the opponent, in display order;
        empty when only the paper's pair is shown.
    provisional : str
        Why the verdicts are not final (quick runs); empty when they are.
    bench : object, optional
        The bench result's judgement (a ``BenchClaims`` of ``wmrctl report --bench``) the
        last claim comes from; None without one.
    """

    claims: tuple
    numbers: dict
    opponents: dict = field(default_factory=dict)
    provisional: str = ""
    bench: object = None

    def moved(self, opponent) -> list[tuple[str, str, str]]:
        """The claims whose outcome changes against ``opponent``: (claim, baseline's, its)."""
        base = {c.claim: c.outcome for c in self.claims}
        mine = {c.claim: c.outcome for c in self.opponents[opponent]}
        return [(c, base[c], mine[c]) for c in CLAIMS if mine[c] != base[c]]


def bench_claim(judged) -> Claim:
    """The claim under equal tuning from a bench result's judgement (its overall verdict).

    Parameters
    ----------
    judged : BenchClaims
        Its ``verdict`` (``"better"``, ``"worse"`` or ``"not distinguishable"``), ``overall``
        score ratio with its 95 % interval, ``condition``, ``suite`` and ``suite_version``.
    """
    return Claim(
        f"better than the baseline under {judged.condition} "
        f"(bench suite {judged.suite}, version {judged.suite_version}, overall)",
        {"better": "holds", "worse": "does not hold"}.get(
            judged.verdict, "cannot be decided (not distinguishable)"
        ),
        f"overall score ratio proposed / baseline {judged.overall[0]:.3g} "
        f"(95 % interval {judged.overall[1]:.3g} to {judged.overall[2]:.3g})",
    )


def judge(results, provisional="", bench=None) -> Verdicts:
    """Every verdict the report shows, from the runs (and a bench result's judgement).

    Parameters
    ----------
    results : mapping name -> SimulationResult, or sequence of SimulationResult
        Runs of one scenario, including both roles of :func:`wmrctl.registry.paper_roles`.
    provisional : str
        Why the verdicts are not final (quick runs); empty for final ones.
    bench : BenchClaims, optional
        A bench result's judgement: one more claim (:func:`bench_claim`).

    Returns
    -------
    Verdicts

    Raises
    ------
    ReportError
        If the runs lack a role or mix scenarios (:func:`as_runs`).
    """
    runs = as_runs(results)
    claims = assess_claims(runs, provisional)
    others = [n for n in runs if n not in paper_roles().values()]
    opponents = {n: tuple(assess_claims(runs, provisional, baseline=n)) for n in others}
    if bench is not None:
        claims.append(bench_claim(bench))
    return Verdicts(
        claims=tuple(claims),
        numbers={name: claim_numbers(r) for name, r in runs.items()},
        opponents=opponents,
        provisional=provisional,
        bench=bench,
    )
