"""Monte Carlo robustness study: several controllers on the same sampled cases.

The ``[montecarlo]`` section of a scenario (:class:`wmrctl.scenario.MonteCarlo`) gives the ranges;
:func:`sample_cases` draws ``runs`` cases from them with ``numpy.random.default_rng(seed)``:

* ``plant.uncertainty``: Δ uniform in ``uncertainty = [min, max]``;
* ``disturbance.amplitude``: per channel uniform in ``[amplitude_min, amplitude_max]`` (sinusoid,
  step and noise disturbances);
* ``disturbance.phase``: per channel uniform in ``[phase_min, phase_max]`` (sinusoid only);
* ``simulation.initial_pose``: the scenario's ``initial_pose`` plus an offset per coordinate
  uniform in ``±pose_offset``.

All four are drawn for every case in this order whatever the disturbance kind, so a seed draws
the same Δ and poses for any kind. With a pose sensor (``[sensor] kind = "noise"``) case ``i``
also gets its own noise stream, ``sensor.seed = [sensor] seed + i`` (drawn from nothing: the
other values are those of the scenario without a sensor), so that the cases are independent.
:func:`run_study` runs the controllers on the cases with the batch engine
(:mod:`wmrctl.engines.batch`): by default the paper's pair
(:func:`wmrctl.registry.default_controllers`), or any registered controllers, resolved from the
registry when the study runs. Each case ``i`` is the scenario
``wmrctl.engines.batch.case_scenario(scenario, study.cases, i)``, reproducible on its own with
:func:`wmrctl.simulate`.

Outputs (:func:`write_study`): ``runs.csv`` (one row per case and controller: ``run``,
``controller``, the sampled values, ``status`` and every metric of ``metrics.csv``),
``summary.csv`` (per controller and metric over the runs that did not diverge: ``runs``,
``diverged``, ``mean``, ``std`` (ddof = 1), ``p5``, ``p50``, ``p95`` and ``worst``, the largest
value: every metric is smaller-is-better), ``distributions.png`` and ``scenario.toml``. The same
scenario and seed give the same files, byte for byte.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..core.metrics import COLUMNS as METRIC_COLUMNS
from ..engines.batch import run_batches
from ..registry import default_controllers, get_controller, resolve_names
from ..scenario import with_overrides

__all__ = [
    "DISTRIBUTION_METRICS",
    "FIGURE_METRICS",
    "configure",
    "STATISTICS",
    "Study",
    "distribution_figure",
    "format_summary",
    "metric_title",
    "metric_unit",
    "percentile",
    "run_study",
    "sample_cases",
    "study_controllers",
    "summary_table",
    "write_study",
]

#: Columns of ``summary.csv`` after ``controller, metric``.
STATISTICS = ("runs", "diverged", "mean", "std", "p5", "p50", "p95", "worst")

#: Metrics shown in the distributions figure and the printed table.
FIGURE_METRICS = (
    "rmse_err_x",
    "rmse_err_y",
    "rmse_e_theta",
    "rmse_ss_err_x",
    "rmse_ss_err_y",
    "rmse_ss_e_theta",
    "maxabs_err_x",
    "maxabs_err_y",
    "iae_err_x",
    "iae_err_y",
    "settle_err_x",
    "settle_err_y",
    "effort_v",
    "effort_w",
)

#: Metrics of the distributions figure: those of the table but max |·|, which on these runs is
#: the initial offset (the largest error is at t = 0), the same for every controller on the
#: same cases: a panel of identical boxes says nothing about the controllers.
DISTRIBUTION_METRICS = tuple(m for m in FIGURE_METRICS if not m.startswith("maxabs_"))

_FLOAT_FORMAT = "%.10g"
_SIGNAL_UNITS = {"e_x": "m", "e_y": "m", "err_x": "m", "err_y": "m", "e_theta": "rad"}


_KIND_NAMES = {
    "iae": "IAE",
    "ise": "ISE",
    "itae": "ITAE",
    "rmse": "RMS",
    "rmse_ss": "steady-state RMS",
    "maxabs": "max |·|",
    "settle": "settling time",
}
_SIGNAL_NAMES = {
    "e_x": "e_x",
    "e_y": "e_y",
    "e_theta": "e_θ",
    "err_x": "x_ref − x",
    "err_y": "y_ref − y",
}


def _split(metric: str):
    if metric.startswith("rmse_ss_"):
        return "rmse_ss", metric[len("rmse_ss_") :]
    kind, _, signal = metric.partition("_")
    return kind, signal


def metric_title(metric: str) -> str:
    """A readable name of a metric column, e.g. ``"RMS of x_ref − x"`` for rmse_err_x."""
    if metric == "effort_v":
        return "effort ∫v² dt"
    if metric == "effort_w":
        return "effort ∫w² dt"
    kind, signal = _split(metric)
    return f"{_KIND_NAMES[kind]} of {_SIGNAL_NAMES[signal]}"


def metric_unit(metric: str) -> str:
    """Unit of a metric column of :data:`wmrctl.core.metrics.COLUMNS` (e.g. ``"m·s"`` for
    iae_err_x)."""
    if metric == "effort_v":
        return "m²/s"
    if metric == "effort_w":
        return "rad²/s"
    kind, signal = _split(metric)
    u = _SIGNAL_UNITS[signal]
    return {
        "iae": f"{u}·s",
        "ise": f"{u}²·s",
        "itae": f"{u}·s²",
        "rmse": u,
        "rmse_ss": u,
        "maxabs": u,
        "settle": "s",
    }[kind]


def configure(scenario, runs=None, seed=None):
    """``scenario`` with ``[montecarlo] runs`` and ``seed`` overridden where given (validated)."""
    overrides = {}
    if runs is not None:
        overrides["montecarlo.runs"] = runs
    if seed is not None:
        overrides["montecarlo.seed"] = seed
    if overrides:
        scenario = with_overrides(scenario, overrides, source="<command line>")
    return scenario


def sample_cases(scenario, runs=None, seed=None):
    """Draw the cases of a study from the scenario's ``[montecarlo]`` ranges.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    runs, seed : int, optional
        Override ``[montecarlo] runs`` and ``seed``.

    Returns
    -------
    dict of str -> numpy.ndarray
        Batch cases (:mod:`wmrctl.engines.batch`): ``plant.uncertainty`` (R,), and where the
        disturbance kind has them ``disturbance.amplitude`` (R, 3) and ``disturbance.phase``
        (R, 3); ``simulation.initial_pose`` (R, 3); with a pose sensor ``sensor.seed`` (R,),
        ``[sensor] seed + i`` for case i.
    """
    mc = configure(scenario, runs, seed).montecarlo
    rng = np.random.default_rng(mc.seed)
    n = mc.runs
    delta = rng.uniform(*mc.uncertainty, size=n)
    amplitude = rng.uniform(mc.amplitude_min, mc.amplitude_max, size=(n, 3))
    phase = rng.uniform(mc.phase_min, mc.phase_max, size=(n, 3))
    offset = rng.uniform(-1.0, 1.0, size=(n, 3)) * np.asarray(mc.pose_offset)
    cases = {"plant.uncertainty": delta}
    kind = scenario.disturbance.kind
    if kind in ("sinusoid", "step", "noise"):
        cases["disturbance.amplitude"] = amplitude
    if kind == "sinusoid":
        cases["disturbance.phase"] = phase
    cases["simulation.initial_pose"] = np.asarray(scenario.simulation.initial_pose) + offset
    if scenario.sensor.kind != "none":
        cases["sensor.seed"] = scenario.sensor.seed + np.arange(n)
    return cases


@dataclass
class Study:
    """A finished Monte Carlo study.

    Attributes
    ----------
    scenario : Scenario
        The scenario, with ``[montecarlo] runs`` and ``seed`` as run.
    cases : dict of str -> numpy.ndarray
        The sampled cases.
    results : dict of str -> wmrctl.batch.BatchResult
        Per controller.
    runs : pandas.DataFrame
        ``runs.csv``.
    summary : pandas.DataFrame
        ``summary.csv``.
    wall_time : float
        Seconds taken by the simulations (not written to any file: files depend on the seed only).
    """

    scenario: object
    cases: dict
    results: dict
    runs: pd.DataFrame
    summary: pd.DataFrame
    wall_time: float

    @property
    def n_diverged(self) -> dict:
        """Diverged runs per controller."""
        return {c: int((r.status == "diverged").sum()) for c, r in self.results.items()}

    @property
    def status_counts(self) -> dict:
        """``{controller: {status: runs}}`` for the statuses other than ``ok``."""
        return {c: r.counts() for c, r in self.results.items()}

    @property
    def messages(self) -> dict:
        """``{controller: {status: why}}`` (:attr:`wmrctl.engines.batch.BatchResult.messages`)."""
        return {c: r.messages for c, r in self.results.items()}


def study_controllers(controllers=None) -> tuple[str, ...]:
    """The controllers of a study, checked against the registry now.

    Parameters
    ----------
    controllers : sequence of str, or str, optional
        Registered names; a string is a comma list or ``"all"``
        (:func:`wmrctl.registry.resolve_names`). Default: the paper's pair
        (:func:`wmrctl.registry.default_controllers`).

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For a name that is not registered (one line naming the registered ones), a name
        listed twice, or no controller at all.
    """
    from ..registry import UnknownControllerError

    if controllers is None:
        return default_controllers()
    if isinstance(controllers, str):
        return resolve_names(controllers)
    names = tuple(get_controller(c).name for c in controllers)
    if not names:
        raise UnknownControllerError("a study needs at least one controller")
    if len(set(names)) != len(names):
        raise UnknownControllerError(f"controller listed twice in {list(names)}")
    return names


def run_study(
    scenario,
    runs=None,
    seed=None,
    *,
    controllers=None,
    execution=None,
    checks=True,
):
    """Sample the cases and run every controller on them.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    runs, seed : int, optional
        Override ``[montecarlo] runs`` and ``seed``.
    controllers : sequence of str, or str, optional
        Registered controllers (see :func:`study_controllers`); default the paper's pair.
    execution, checks
        As for :func:`wmrctl.engines.batch.run_batches`; ``execution.progress`` counts
        run-samples, out of ``len(controllers) × runs × n_samples``, ``execution.prepare`` the
        runs validated before the first is stepped, out of ``runs``; ``checks`` gives every
        run the status ``wmrctl.simulate`` gives it (``unstable``, ``inaccurate``).

    Returns
    -------
    Study

    Raises
    ------
    wmrctl.registry.UnknownControllerError
        For an unknown controller.
    """
    controllers = study_controllers(controllers)
    scenario = configure(scenario, runs, seed)
    cases = sample_cases(scenario)
    start = time.perf_counter()
    results = run_batches(
        scenario, controllers, cases, execution=execution, checks=checks,
    )  # fmt: skip
    wall = time.perf_counter() - start
    table = pd.concat([r.frame() for r in results.values()], ignore_index=True)
    return Study(scenario, cases, results, table, summary_table(table), wall)


def percentile(values, q) -> float:
    """The q-th percentile with linear interpolation between order statistics (NumPy's default).

    Unlike ``np.percentile``, a percentile next to an infinite value (a run that never settles)
    is inf, not NaN.
    """
    s = np.sort(np.asarray(values, dtype=float))
    pos = q / 100.0 * (s.size - 1)
    lo = int(np.floor(pos))
    hi = min(lo + 1, s.size - 1)
    t = pos - lo
    a, b = s[lo], s[hi]
    if t == 0.0 or a == b:
        return float(a)
    return float(b) if np.isinf(b) else float(a + (b - a) * t)


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per controller and metric: :data:`STATISTICS` over the runs that did not diverge."""
    rows = []
    for controller, group in runs.groupby("controller", sort=False):
        # Unstable and inaccurate runs keep their metrics (what was simulated); their status
        # says they are no result, and the command exits 3.
        ok = group[group["status"] != "diverged"]
        diverged = int((group["status"] == "diverged").sum())
        for metric in METRIC_COLUMNS:
            v = ok[metric].to_numpy(dtype=float)
            row = {"controller": controller, "metric": metric, "runs": len(v), "diverged": diverged}
            if v.size:
                # settle_* is inf for a run that never settles: its mean is inf, its std NaN.
                with np.errstate(invalid="ignore"):
                    row.update(
                        mean=float(np.mean(v)),
                        std=float(np.std(v, ddof=1)) if v.size > 1 else float("nan"),
                        p5=percentile(v, 5.0),
                        p50=percentile(v, 50.0),
                        p95=percentile(v, 95.0),
                        worst=float(np.max(v)),
                    )
            rows.append(row)
    return pd.DataFrame(rows, columns=["controller", "metric", *STATISTICS])


def _ranges_text(scenario, cases) -> list[str]:
    mc = scenario.montecarlo
    lines = [f"Δ in [{mc.uncertainty[0]:g}, {mc.uncertainty[1]:g}]"]
    if "disturbance.amplitude" in cases:
        lines.append(
            "disturbance amplitude in "
            + ", ".join(
                f"[{a:g}, {b:g}]" for a, b in zip(mc.amplitude_min, mc.amplitude_max, strict=True)
            )
            + " (x, y [m/s], theta [rad/s])"
        )
    if "disturbance.phase" in cases:
        lines.append(
            "disturbance phase in "
            + ", ".join(
                f"[{a:.4g}, {b:.4g}]" for a, b in zip(mc.phase_min, mc.phase_max, strict=True)
            )
            + " rad"
        )
    pose = scenario.simulation.initial_pose
    lines.append(
        "initial pose "
        + ", ".join(f"{p:g} ± {o:g}" for p, o in zip(pose, mc.pose_offset, strict=True))
        + " (m, m, rad)"
    )
    return lines


def _not_ok_line(counts, runs) -> list[str]:
    """``["not trustworthy: fuzzy 4/4 unstable, ..."]`` or nothing when no run is."""
    parts = [
        f"{c} {n}/{runs} {status}"
        for c, by in counts.items()
        for status, n in by.items()
        if status != "diverged"
    ]
    return ["not trustworthy (see status): " + ", ".join(parts)] if parts else []


def format_summary(study, metrics=FIGURE_METRICS) -> str:
    """The printed summary: what was sampled, divergences, and the statistics of key metrics."""
    sc = study.scenario
    mc = sc.montecarlo
    lines = [
        f"scenario: {sc.name}, {mc.runs} cases (seed {mc.seed}), "
        f"{sc.simulation.duration:g} s at dt = {sc.simulation.dt:g} s, "
        f"{sc.disturbance.kind} disturbance",
        "sampled: " + "; ".join(_ranges_text(sc, study.cases)),
        "diverged: " + ", ".join(f"{c} {n}/{mc.runs}" for c, n in study.n_diverged.items()),
        *_not_ok_line(study.status_counts, mc.runs),
        "",
    ]
    table = study.summary[study.summary["metric"].isin(metrics)].copy()
    table["metric"] = [f"{m} [{metric_unit(m)}]" for m in table["metric"]]
    table = table.drop(columns=["runs", "diverged"]).set_index(["metric", "controller"])
    order = [f"{m} [{metric_unit(m)}]" for m in metrics]
    table = table.reindex(
        pd.MultiIndex.from_product([order, list(study.results)], names=["metric", "controller"])
    )
    lines.append(table.to_string(float_format=lambda v: f"{v:.4g}"))
    return "\n".join(lines)


def distribution_figure(study, metrics=DISTRIBUTION_METRICS):
    """Box plots of the metric distributions, the controllers side by side in each panel.

    Each box spans p25-p75 with the median line, whiskers at p5 and p95, and a diamond at the
    mean. Runs that diverged are left out and counted over their box ("n div"). A run that
    never settles (settling time inf) is left out of the box and the mean too and counted over
    the box ("n never settled"): drawn at the run's duration it entered the box and the mean as
    if it had settled then, where ``summary.csv`` says inf. The
    boxes are labelled with the controllers' registered names (what ``--controllers`` takes)
    and coloured as in every other figure (:func:`wmrctl.reporting.plots.style`); the legend
    gives their labels.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import blended_transform_factory

    from ..reporting import plots

    ncols = 4
    nrows = -(-len(metrics) // ncols)
    controllers = list(study.results)
    # Names longer than a box is wide are drawn slanted (six side by side overlapped).
    slanted = sum(len(c) for c in controllers) > 24
    fig, axes = plots.subplots(
        nrows, ncols, figsize=(3.1 * ncols, (3.0 if slanted else 2.6) * nrows + 1.1),
        squeeze=False,
    )  # fmt: skip
    specs = [get_controller(c) for c in controllers]
    colors = [plots.style(c)["color"] for c in controllers]
    runs = study.runs
    duration = study.scenario.simulation.duration
    for ax, metric in zip(axes.flat, metrics, strict=False):
        data, notes = [], []
        for c in controllers:
            mine = runs["controller"] == c
            v = runs.loc[mine & (runs["status"] != "diverged"), metric].to_numpy(dtype=float)
            never = int(np.isinf(v).sum())
            data.append(v[np.isfinite(v)])
            diverged = int(mine.sum()) - v.size
            note = [f"{diverged} div"] if diverged else []
            note += [f"{never} never\nsettled"] if never else []
            notes.append("\n".join(note))
        box = ax.boxplot(
            [d if d.size else [np.nan] for d in data],
            whis=(5, 95),
            showfliers=False,
            showmeans=True,
            widths=0.55,
            patch_artist=True,
            meanprops={"marker": "D", "markerfacecolor": "white", "markeredgecolor": "k"},
            medianprops={"color": "k"},
        )
        for patch, color in zip(box["boxes"], colors, strict=True):
            patch.set_facecolor(color)
            patch.set_alpha(0.55)
        ax.set_xticks(range(1, len(controllers) + 1))
        ax.set_xticklabels(
            controllers,
            rotation=30 if slanted else 0,
            ha="right" if slanted else "center",
            rotation_mode="anchor",
        )
        if any(notes):
            # Counts at the top of the panel, over their box, in room made above the data.
            lo, hi = ax.get_ylim()
            ax.set_ylim(lo, hi + 0.26 * (hi - lo))
            at_top = blended_transform_factory(ax.transData, ax.transAxes)
            for i, note in enumerate(notes, start=1):
                if note:
                    ax.text(i, 0.97, note, transform=at_top, ha="center", va="top",
                            fontsize=7, color="k")  # fmt: skip
        ax.set_title(metric_title(metric), fontsize=9)
        ax.set_ylabel(f"{metric} [{metric_unit(metric)}]", fontsize=8)
        ax.tick_params(labelsize=7 if slanted else 8)
        ax.grid(True, axis="y", alpha=0.3)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    handles = [Rectangle((0, 0), 1, 1, facecolor=color, alpha=0.55, edgecolor="k")
               for color in colors]  # fmt: skip
    # The tick labels are names; the legend says which label each name has (when it differs).
    labels = [spec.name if spec.label.replace(" ", "_") == spec.name else
              f"{spec.name}: {spec.label}" for spec in specs]  # fmt: skip
    handles.append(Line2D([], [], marker="D", linestyle="", markerfacecolor="white", color="k"))
    labels.append("mean (box: p25-p75, line: median, whiskers: p5-p95)")
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    sc = study.scenario
    fig.suptitle(
        f"Monte Carlo robustness: {sc.montecarlo.runs} cases (seed {sc.montecarlo.seed}) of "
        f"scenario {plots.text(sc.name)}, {_every(len(controllers))} on the same cases\n"
        + _ranges_short(sc, study.cases)
        + "\n(over a box: n div = n runs diverged; n never settled = n runs that never enter "
        f"the band in {duration:g} s, inf in summary.csv; both left out of the box and the mean)",
        fontsize=9,
    )
    return fig


def _ranges_short(scenario, cases) -> str:
    mc = scenario.montecarlo

    def vec(v):
        return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"

    parts = [f"Δ ∈ [{mc.uncertainty[0]:g}, {mc.uncertainty[1]:g}]"]
    if "disturbance.amplitude" in cases:
        parts.append(f"amplitude of d ∈ [{vec(mc.amplitude_min)}, {vec(mc.amplitude_max)}]")
    if "disturbance.phase" in cases:
        parts.append(f"phase ∈ [{vec(mc.phase_min)}, {vec(mc.phase_max)}] rad")
    pose = scenario.simulation.initial_pose
    parts.append(f"q(0) = {vec(pose)} ± {vec(mc.pose_offset)}")
    return "; ".join(parts)


def _every(n: int) -> str:
    return "one controller" if n == 1 else ("both controllers" if n == 2 else f"{n} controllers")


def write_study(study, folder) -> None:
    """Write ``runs.csv``, ``summary.csv``, ``distributions.png`` and ``scenario.toml`` to a folder.

    Use an empty folder, e.g. the one of :func:`wmrctl.output.staged_folder`.
    """
    from pathlib import Path

    from ..reporting import plots
    from ..scenario import scenario_to_toml

    folder = Path(folder)
    study.runs.to_csv(folder / "runs.csv", index=False, float_format=_FLOAT_FORMAT)
    study.summary.to_csv(folder / "summary.csv", index=False, float_format=_FLOAT_FORMAT)
    plots.save(distribution_figure(study), folder / "distributions.png")
    (folder / "scenario.toml").write_text(scenario_to_toml(study.scenario), encoding="utf-8")
