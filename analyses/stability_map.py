"""Stability map: the sampled-data stability boundary from simulation against the one
``wmrctl linearize`` predicts, for every registered controller.

Usage: `python analyses/stability_map.py [SCENARIO] [--out DIR] [--seeds N] [--quick]`. Default:
the built-in scenario run for 120 s (four laps, so that a run at dt = 3 s still has 40 samples),
16 sample times dt from 0.05 s to 3 s × 7 gain factors g from 0.25 to 4, 3 seeds, into
`reports/` (`stability_map.md`, `stability_map.png`, `stability_map.csv`); a few minutes on a
2-core machine. `--quick` (a smoke run: coarse grids, 2 seeds, 20 s runs) writes to
`out/stability_map_quick/` instead.

1. Gain factor: ``wmrctl linearize`` sweeps a common factor g on the linearised controller
   output, δu = g (D δe + H ζ). The plug-in `analyses/gain_factor.py` gives every registered
   controller a twin whose feedback is scaled by g in the nonlinear loop (u = u_r + g (u − u_r)),
   with g a per-run scenario key, so the simulation varies the same thing as the prediction.
2. Simulation: `wmrctl.analysis.sweep.run_sweep` of each twin over dt × g, each point on the
   same `[montecarlo]` cases (initial pose, Δ, disturbance amplitudes and phases). dt is a
   structural key: one batch per dt, each dt a whole fraction of the run's duration.
3. Prediction: `wmrctl.analysis.linearize.stability_boundary` (the ZOH model Φ of the nominal
   loop about perfect tracking, maximised over points along the reference; the gain sweep of
   `wmrctl linearize`'s `sampled_boundary.csv`) at each g.
4. The report: per controller and g the predicted dt*, the smallest simulated dt at which some
   seed diverged and that at which every seed did, and a paragraph generated from those numbers.

Every number in the outputs comes from this run; the same options give the same files.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent

#: Default grids: dt [s] (log-spaced, each rounded to a whole fraction of the duration) and g.
DT_RANGE = (0.05, 3.0, 16)
GAINS = tuple(float(g) for g in np.geomspace(0.25, 4.0, 7))
SEEDS = 3
#: Length of the default runs [s]: several laps, so that the steady-state window (the final
#: ``[metrics] steady_fraction``) holds enough samples at the largest dt.
DURATION = 120.0
QUICK = {"dt": (0.1, 3.0, 7), "gains": (0.5, 1.0, 2.0), "seeds": 2, "duration": 20.0}

#: Points along the reference at which the prediction is maximised (as ``wmrctl linearize``:
#: a controller without an analytic linearisation is linearised numerically at fewer points).
POINTS, NUMERIC_POINTS = 25, 16
#: The dt grid on which the prediction's first crossing of ρ = 1 is bracketed, then refined by
#: Brent's method [s].
PREDICTION_GRID = np.geomspace(0.005, 10.0, 45)

#: A run that did not diverge has *lost tracking* when its steady-state RMS position error
#: exceeds this many settling bands (``[metrics] band``; 0.5 m for the built-in scenario, a
#: third of the lemniscate's half-width): the bounded oscillation of a locally unstable loop,
#: which the divergence test (a blow-up) does not catch.
LOST_BANDS = 10.0


def load_twins():
    """Load `gain_factor.py` as a plug-in (worker processes load it again by path)."""
    from wmrctl.registry import load_plugin

    load_plugin(HERE / "gain_factor.py")
    return sys.modules[next(n for n in sys.modules if n.startswith("wmrctl_plugin_gain_factor"))]


def dt_grid(duration, lo, hi, count):
    """About ``count`` sample times log-spaced on [lo, hi], each duration / n for a whole n."""
    n = np.unique(np.round(duration / np.geomspace(lo, hi, count)).astype(int))
    return tuple(float(duration / k) for k in n[::-1] if k >= 2)


def predicted_dt_star(scenario, controller, gains):
    """dt* [s] of ``wmrctl linearize``'s gain sweep at each factor g (NaN: none on the grid)."""
    from wmrctl.analysis import linearize as L

    points = POINTS if L.has_analytic(controller) else NUMERIC_POINTS
    times = np.linspace(0.0, scenario.simulation.duration, points)
    reference = L.reference_of(scenario)
    return [
        L.stability_boundary(scenario, controller, times, PREDICTION_GRID, g, reference)[0]
        for g in gains
    ]


@dataclass
class StabilityMap:
    """The result: the combined sweep (one panel per controller), the table, the timing."""

    sweep: object
    table: pd.DataFrame
    controllers: tuple
    dts: tuple
    gains: tuple
    seeds: int
    seconds: dict


def run(scenario, controllers=None, dts=None, gains=GAINS, seeds=SEEDS, progress=None):
    """Simulate and predict the stability map (see the module docstring).

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controllers : sequence of str, optional
        Registered names (default every registered controller that is not a twin).
    dts : sequence of float, optional
        Sample times [s], each a whole fraction of the duration (default :data:`DT_RANGE`).
    gains : sequence of float
        Gain factors g (> 0).
    seeds : int
        Runs per grid point on cases sampled from ``[montecarlo]``.

    Returns
    -------
    StabilityMap
    """
    from wmrctl.analysis.sweep import Grid, Sweep, run_sweep, summary_table
    from wmrctl.engines.execution import Execution
    from wmrctl.registry import controller_names

    twins = load_twins()
    if controllers is None:
        controllers = [c for c in controller_names() if not c.startswith(twins.PREFIX)]
    controllers = tuple(controllers)
    duration = scenario.simulation.duration
    dts = tuple(dts) if dts is not None else dt_grid(duration, *DT_RANGE)
    gains = tuple(float(g) for g in gains)
    base = twins.with_twins(scenario, controllers)
    g_dt = Grid("simulation.dt", None, "simulation.dt", dts, log=True)
    label = twins.KEY
    frames, rows = [], []
    seconds = {"simulation": 0.0, "prediction": 0.0}
    n_batches = 0
    sampled = ()
    for c in controllers:
        twin = twins.twin_name(c)
        key = f"{twin}.{twins.KEY}"
        start = time.perf_counter()
        sweep = run_sweep(
            base, [g_dt, Grid(key, None, key, gains, log=True)], controllers=[twin],
            seeds=seeds, metrics=("rmse_ss_pos", "diverged"),
            execution=Execution(progress=progress), checks=False,
        )  # fmt: skip
        seconds["simulation"] += time.perf_counter() - start
        n_batches += sweep.batches
        sampled = sweep.sampled
        frames.append(sweep.points.rename(columns={key: label}))
        start = time.perf_counter()
        dt_star = predicted_dt_star(scenario, c, gains)
        seconds["prediction"] += time.perf_counter() - start
        pts = sweep.points
        lost = LOST_BANDS * scenario.metrics.band
        for g, d in zip(gains, dt_star, strict=True):
            cell = pts[pts[key] == g]
            status = cell["status"].to_numpy()
            bad = (status == "diverged") | (cell["rmse_ss_pos"].to_numpy(float) > lost)
            frame = pd.DataFrame({"dt": cell["simulation.dt"].to_numpy(float),
                                  "diverged": status == "diverged", "unstable": bad})  # fmt: skip
            per_dt = frame.groupby("dt")[["diverged", "unstable"]].mean()
            rows.append({
                "controller": c, "gain_factor": g, "dt_star_predicted": d,
                "dt_last_tracking": _last_below(per_dt["unstable"]),
                "dt_first_unstable": _first(per_dt["unstable"], 0.0),
                "dt_first_diverged": _first(per_dt["diverged"], 0.0),
                "dt_all_diverged": _first(per_dt["diverged"], 1.0 - 1e-12),
            })  # fmt: skip
    points = pd.concat(frames, ignore_index=True)
    twins_names = tuple(twins.twin_name(c) for c in controllers)
    g_axis = Grid(f"gf.{label}", None, label, gains, log=True)
    combined = Sweep(
        base, (g_dt, g_axis), twins_names, max(seeds, 1), sampled, n_batches,
        ("rmse_ss_pos", "diverged"), points,
        summary_table(points, [g_dt.label, label], ("rmse_ss_pos", "diverged")), 0.0,
    )  # fmt: skip
    return StabilityMap(combined, pd.DataFrame(rows), controllers, dts, gains, max(seeds, 1),
                        seconds)  # fmt: skip


def _first(fraction, above):
    """The smallest dt whose fraction of runs is > ``above`` (NaN: none)."""
    hit = fraction.index[fraction.to_numpy() > above]
    return float(hit.min()) if len(hit) else np.nan


def _last_below(unstable):
    """The largest simulated dt below the first one with a seed unstable (NaN if the first)."""
    first = _first(unstable, 0.0)
    below = unstable.index if np.isnan(first) else unstable.index[unstable.index < first]
    return float(below.max()) if len(below) else np.nan


def figure(result):
    """The simulated map (mean steady-state RMS position error, diverged cells hatched) of every
    controller with the predicted boundary dt*(g) on top."""
    from wmrctl.reporting import plots
    from wmrctl.reporting.sweep import map_panels

    fig, axes = map_panels(result.sweep, "rmse_ss_pos")
    sc = result.sweep.scenario
    # Wrapped to the figure's width (a map of one or two controllers is narrow).
    title = (
        f"Stability map, scenario {plots.text(sc.name)} ({sc.simulation.duration:g} s runs): "
        f"simulated steady-state RMS position error (mean over {result.seeds} seeds) and "
        "divergence over dt × gain factor g, with the boundary dt*(g) that wmrctl linearize "
        "predicts"
    )
    fig.suptitle("\n".join(textwrap.wrap(title, max(40, int(14 * fig.get_figwidth())))),
                 fontsize=9)  # fmt: skip
    t = result.table
    for k, c in enumerate(result.controllers):
        ax = axes[0, k]
        d = t[t["controller"] == c]
        ok = np.isfinite(d["dt_star_predicted"].to_numpy(float))
        ax.plot(d["dt_star_predicted"][ok], d["gain_factor"][ok], color="red", marker="o",
                markersize=3.5, linewidth=1.6, label="predicted dt* (linearize)")  # fmt: skip
        ax.plot(d["dt_first_unstable"], d["gain_factor"], color="white", marker="<",
                markersize=6, linestyle="none", markeredgecolor="black", markeredgewidth=0.8,
                label="simulated: smallest dt with a seed unstable")  # fmt: skip
    # Axis labels in words (the sweep's are its keys, simulation.dt and gain_factor).
    for ax in axes[-1, :]:
        ax.set_xlabel("sample time dt [s]", fontsize=8)
    axes[0, 0].set_ylabel("gain factor g [-]", fontsize=8)
    # One legend below: the map's hatching entries and the two overlays. The swatch of the
    # partly diverged cells is drawn as on the map (white hatching over the cell's colour),
    # on a mid-range colour of the map rather than a colour the map does not use.
    from matplotlib.patches import Patch

    handles = list(fig.legends[0].legend_handles) if fig.legends else []
    handles = [
        Patch(
            facecolor=plots.get_cmap("viridis")(0.5),
            hatch="///",
            edgecolor="white",
            label=h.get_label(),
        )  # fmt: skip
        if h.get_label().startswith("some runs diverged")
        else h
        for h in handles
    ]
    fig.legends.clear()
    extra, _ = axes[0, 0].get_legend_handles_labels()
    handles += extra
    ncol = min(len(handles), 4 if fig.get_figwidth() > 10 else 2)
    fig.legend(handles=handles, loc="outside lower center", ncol=ncol, fontsize=7,
               frameon=False)  # fmt: skip
    return fig


def _fmt(v, digits=3):
    return "—" if not np.isfinite(v) else f"{v:.{digits}g}"


def _verdict(row, dts):
    """agree / earlier / later / bounded, comparing the first simulated instability with dt*."""
    pred, first, last = row.dt_star_predicted, row.dt_first_unstable, row.dt_last_tracking
    if not np.isfinite(pred):
        return "no dt* predicted" if np.isfinite(first) else "none either"
    if not np.isfinite(first):
        return "tracks up to the largest dt" if pred <= max(dts) else "agree (beyond the grid)"
    if first <= min(dts):
        return "no tracking at the smallest dt"
    lo = last if np.isfinite(last) else 0.0
    if lo <= pred * (1 + 1e-9) and pred <= first * (1 + 1e-9):
        return "agree"
    return "earlier" if first < pred else "later"


def report(result, scenario_name, runtime):
    """The markdown text of ``reports/stability_map.md``, every number from ``result``."""
    from wmrctl.registry import get_controller

    t = result.table.copy()
    t["verdict"] = [_verdict(r, result.dts) for r in t.itertuples()]
    sc = result.sweep.scenario
    lost = LOST_BANDS * sc.metrics.band
    n_runs = len(result.sweep.points)
    lines = [
        "# Stability map: the sampled-data boundary, simulated and predicted",
        "",
        f"Generated by `python analyses/stability_map.py` on scenario `{scenario_name}` "
        f"({sc.simulation.duration:g} s runs): {len(result.dts)} sample times dt from "
        f"{min(result.dts):.3g} s to {max(result.dts):.3g} s × {len(result.gains)} gain factors g "
        f"from {min(result.gains):.3g} to {max(result.gains):.3g} × {result.seeds} seeds × "
        f"{len(result.controllers)} controllers = {n_runs} runs of the batch engine, in "
        f"{runtime:.0f} s wall time (simulation {result.seconds['simulation']:.0f} s, prediction "
        f"{result.seconds['prediction']:.0f} s) on a 2-core machine shared with other work.",
        "",
        "**Gain factor.** g multiplies the feedback part of each controller's command, "
        "u = u_r + g (u_law − u_r) with u_r = (v_r, w_r) (the plug-in `analyses/gain_factor.py` "
        "gives every registered controller such a twin); about perfect tracking that is "
        "δu = g (D δe + H ζ), the factor of `wmrctl linearize`'s gain sweep, so the prediction "
        "and the simulation vary the same thing. g = 1 is the scenario's own gains.",
        "",
        "**Prediction** dt*: the first dt at which the spectral radius of the ZOH model Φ of the "
        "nominal loop (Δ = 0, d = 0) linearised about perfect tracking, maximised over "
        f"{POINTS} points along the reference ({NUMERIC_POINTS} for a controller linearised "
        "numerically), reaches 1 (`wmrctl.analysis.linearize.stability_boundary`, the boundary "
        "of `wmrctl linearize`'s `sampled_boundary.csv`). **Simulation**: every grid point on the "
        "same `[montecarlo]` cases (" + ", ".join(result.sweep.sampled or ("none",)) + "), "
        "from a pose off the reference. A seed is *unstable* when it diverged (its state not "
        "finite, or its position error beyond the divergence bound of ten times the "
        "reference's extent) or lost tracking: a steady-state RMS position error above "
        f"{lost:.3g} m ({LOST_BANDS:g} settling bands), the bounded oscillation of a locally "
        "unstable loop. Verdict *agree*: dt* lies between the largest dt at which every seed "
        "tracked and the smallest at which one did not (the dt grid's step is a factor of about "
        f"{_ratio(result.dts):.2f}); *earlier*: unstable at a dt below dt*; *later*: every seed "
        "tracks at a dt above dt*; *no tracking at the smallest dt*: a seed is off track "
        "even there, which is weak feedback, not a sampling instability.",
        "",
        "| controller | g | predicted dt* [s] | largest dt tracked [s] | smallest dt unstable "
        "[s] | smallest dt diverged [s] | smallest dt all diverged [s] | verdict |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in t.itertuples():
        lines.append(
            f"| {get_controller(r.controller).label} | {r.gain_factor:.3g} | "
            f"{_fmt(r.dt_star_predicted)} | {_fmt(r.dt_last_tracking)} | "
            f"{_fmt(r.dt_first_unstable)} | {_fmt(r.dt_first_diverged)} | "
            f"{_fmt(r.dt_all_diverged)} | {r.verdict} |"
        )
    lines += ["", "## Where they agree and where not", "", _paragraph(t, result), ""]
    lines += [
        "![stability map](stability_map.png)",
        "",
        "Figure: per controller, the mean steady-state RMS position error over the seeds "
        "(colour), cells where every seed diverged grey and cross-hatched, cells where some did "
        "hatched white; red: the predicted dt*(g); white triangles: the smallest simulated dt at "
        "which a seed was unstable. Data: `stability_map.csv` (the table above).",
        "",
        _precision(result, lost),
        "",
    ]
    return "\n".join(lines)


def _precision(result, lost):
    """What a rerun reproduces, and to what precision (docs/batch.md gives the measurements)."""
    return (
        "**Precision.** The predicted dt* is the root of ρ_max(dt) = 1 found by Brent's method "
        "to a relative 1e-9; it is shown to 3 significant digits (the CSV keeps 6) and "
        "reproduces to those digits on other NumPy/SciPy builds. The simulated columns are "
        "values of the dt grid, and near a boundary they are thresholds of an ill-conditioned "
        "criterion: there a seed sits on a bounded erratic orbit or blows up late, so whether "
        f"its steady-state error exceeds {lost:.3g} m, or its error passes the divergence bound "
        "before the run ends, changes with a change in the last bits of the arithmetic (another "
        "NumPy/SciPy build or CPU, or g changed by 1e-13). A rerun elsewhere can move a simulated "
        f"threshold by a grid step (a factor of about {_ratio(result.dts):.2f}) or more, and with "
        "it the verdict of a pair whose boundary lies that close to dt*; the counts above are "
        "meaningful to that precision. On one machine and one set of versions a rerun gives "
        "the same files."
    )


def _ratio(dts):
    d = np.sort(np.asarray(dts, float))
    return float(np.exp(np.mean(np.diff(np.log(d))))) if d.size > 1 else float("nan")


def _gs(values):
    return ", ".join(f"{g:.3g}" for g in values)


def _paragraph(t, result):
    """The comparison, in words, from the verdicts and the table (nothing typed in by hand)."""
    from wmrctl.registry import get_controller

    counts = t["verdict"].value_counts()
    div = t[np.isfinite(t["dt_first_diverged"])]
    bounded = t[np.isfinite(t["dt_first_unstable"])
                & ~(t["dt_first_diverged"] <= t["dt_first_unstable"])]  # fmt: skip
    clauses = [
        (counts.get("agree", 0), "they agree within one dt grid step"),
        (counts.get("earlier", 0), "the simulation is unstable at a dt below the predicted dt*"),
        (counts.get("later", 0), "it keeps tracking at a dt above dt*"),
        (counts.get("tracks up to the largest dt", 0),
         f"it tracks up to the largest simulated dt ({max(result.dts):.3g} s), past dt*"),
        (counts.get("no tracking at the smallest dt", 0),
         f"it does not track even at the smallest dt ({min(result.dts):.3g} s): too weak a "
         "feedback to pull the initial error in, not an instability"),
        (int(counts.get("no dt* predicted", 0) + counts.get("none either", 0)),
         f"no dt* is predicted up to {PREDICTION_GRID[-1]:g} s (the linearised loop is stable at "
         "every dt searched, so what the simulation shows there is the work of the "
         "nonlinearity and the hold alone)"),
    ]  # fmt: skip
    said = [f"in {n} {words}" for n, words in clauses if n]
    head = (
        f"Of the {len(t)} (controller, g) pairs: " + "; ".join(said) + ". "
        f"{len(div)} of the pairs diverge (blow up) at some simulated dt; in {len(bounded)} the "
        "first instability is a bounded loss of tracking, which a divergence test alone would "
        "miss."
    )  # fmt: skip
    bullets = []
    for c in result.controllers:
        d = t[t["controller"] == c]
        bits = []
        agree = d[d["verdict"] == "agree"]
        if len(agree):
            bits.append(f"agrees at g = {_gs(agree.gain_factor)}")
        for verdict, words in (("earlier", "unstable earlier"), ("later", "tracks longer")):
            e = d[d["verdict"] == verdict]
            if len(e):
                lo = (e["dt_last_tracking"] / e["dt_star_predicted"]).to_numpy()
                hi = (e["dt_first_unstable"] / e["dt_star_predicted"]).to_numpy()
                bits.append(
                    f"{words} at g = {_gs(e.gain_factor)} (the simulated boundary lies between "
                    f"{np.nanmin(lo):.2f} and {np.nanmax(hi):.2f} × dt*)"
                )
        e = d[d["verdict"] == "tracks up to the largest dt"]
        if len(e):
            bits.append(f"tracks at every simulated dt at g = {_gs(e.gain_factor)}")
        e = d[d["verdict"] == "no tracking at the smallest dt"]
        if len(e):
            bits.append(f"does not track even at the smallest dt at g = {_gs(e.gain_factor)}")
        e = d[d["verdict"].isin(["no dt* predicted", "none either", "agree (beyond the grid)"])]
        if len(e):
            unstable = e[np.isfinite(e["dt_first_unstable"])]
            bits.append(
                f"has no predicted dt* (up to {PREDICTION_GRID[-1]:g} s) at g = "
                f"{_gs(e.gain_factor)}"
                + (
                    f", yet is unstable in simulation at g = {_gs(unstable.gain_factor)}"
                    if len(unstable)
                    else ", and none is simulated"
                )  # fmt: skip
            )
        bullets.append(f"- **{get_controller(c).label}** " + "; ".join(bits) + ".")
    why = (
        "Why they differ where they do: the prediction is local, about perfect tracking of the "
        "nominal loop (Δ = 0, d = 0, zero error), and says when an infinitesimal error grows "
        "from one sample to the next. The simulations start off the reference with the sampled "
        "Δ and disturbance, so the loop works at errors where the laws are not linear (the "
        "fuzzy surfaces are steeper off their origin, sin e_θ and the look-ahead geometry "
        "bend, saturating terms flatten): a large error can push a locally stable loop off "
        "track (*earlier*), and a loop that is locally unstable can still be pulled back by "
        "terms that are weaker at large errors, or settle where its local gain is lower "
        "(*later*). dt* is also a frozen-time test along a reference whose speed and turn rate "
        "vary, maximised over its points, whereas a run spends only part of its time at the "
        "worst point. At large dt the hold itself makes errors (the reference turns by "
        "w_r·dt within one sample, so the sampled robot cuts its corners), which can exceed "
        "the tracking threshold for a loop that is locally stable (*earlier*); and the "
        "simulated boundary is resolved only to the dt grid's step."
    )
    return head + "\n\n" + "\n".join(bullets) + "\n\n" + why


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenario", nargs="?", help="scenario TOML (default: the built-in one)")
    p.add_argument("--out", help="output folder (default reports/, or out/... with --quick)")
    p.add_argument("--seeds", type=int, help=f"seeds per grid point (default {SEEDS})")
    p.add_argument("--quick", action="store_true", help="smoke run: coarse grids, short runs")
    args = p.parse_args(argv)
    from wmrctl import load_scenario, with_overrides
    from wmrctl.reporting import plots

    start = time.perf_counter()
    scenario = load_scenario(args.scenario)
    if args.quick:
        scenario = with_overrides(scenario, {"simulation.duration": QUICK["duration"]})
        dts = dt_grid(QUICK["duration"], *QUICK["dt"])
        gains, seeds = QUICK["gains"], QUICK["seeds"]
        out = Path(args.out or "out/stability_map_quick")
    else:
        scenario = with_overrides(scenario, {"simulation.duration": DURATION})
        dts, gains, seeds = None, GAINS, SEEDS
        out = Path(args.out or HERE.parent / "reports")
    seeds = args.seeds if args.seeds is not None else seeds
    result = run(scenario, dts=dts, gains=gains, seeds=seeds)
    out.mkdir(parents=True, exist_ok=True)
    result.table.to_csv(out / "stability_map.csv", index=False, float_format="%.6g")
    plots.save(figure(result), out / "stability_map.png")
    runtime = time.perf_counter() - start
    (out / "stability_map.md").write_text(report(result, scenario.name, runtime), encoding="utf-8")
    print(f"wrote {out}/stability_map.md, .png, .csv in {runtime:.0f} s")


if __name__ == "__main__":
    main()
