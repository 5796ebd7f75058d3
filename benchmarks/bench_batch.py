"""Speed of the batch engine, side by side in one run (issue 4).

1. Fuzzy feedback evaluation, both FLCs (one ṽ_fb and one w̃_fb per "evaluation"): this
   toolkit's center-average (:class:`wmrctl.core.fuzzy.FLC`) against ``skfuzzy.control`` on the
   same rule base (:func:`wmrctl.core.fuzzy.to_skfuzzy`): per single evaluation (the toolkit's
   scalar path vs :func:`wmrctl.core.fuzzy.skfuzzy_evaluate`) and per evaluation in a batch of
   10,000 (the toolkit's array path vs ``ControlSystemSimulation`` with array inputs, skfuzzy's
   own batch mode).
2. One run of the built-in scenario (60 s at dt = 0.01 s) per controller: the python-control
   interconnection (``control.input_output_response``), the batch engine with N = 1
   (:func:`wmrctl.engines.batch.run_batch`, metrics included) and a plain hand-written loop of
   the same physics (``benchmarks/handloop.py``, checked against the engine to 1e-9 first): the
   floor.
3. The Monte Carlo study of the built-in scenario, 1,000 cases × both controllers
   (:func:`wmrctl.analysis.montecarlo.run_study`): wall time and µs per run-step, with both
   cores and with one, against looping the interconnected simulation (extrapolated from a
   measured sample of the same cases); and the effect of the chunk size on a shorter batch.

Wall-clock times (``time.perf_counter``); repeated measurements report the median. The machine is
shared: the load average before and after each group is recorded. Writes ``reports/benchmarks.md``
and ``reports/benchmarks.csv``.

Run: ``python benchmarks/bench_batch.py [--repeat 3] [--interconnect-sample 2] [--mc-repeat 3]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import warnings
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import skfuzzy
from skfuzzy import control as skctrl

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import handloop  # noqa: E402
from _sections import sections  # noqa: E402

from wmrctl import closed_loop, initial_state, load_scenario, with_overrides  # noqa: E402
from wmrctl.analysis.montecarlo import run_study, sample_cases  # noqa: E402
from wmrctl.controllers.fuzzy import make_flcs  # noqa: E402
from wmrctl.core.fuzzy import skfuzzy_evaluate, to_skfuzzy  # noqa: E402
from wmrctl.engines.batch import case_scenario, run_batch, run_batches  # noqa: E402
from wmrctl.engines.direct import run_loop  # noqa: E402
from wmrctl.engines.execution import Execution  # noqa: E402
from wmrctl.registry import default_controllers  # noqa: E402

#: The paper's pair. The batch engine's in-process runs tune the allocator as the command line
#: asks them to (``tune_memory=True``), so the numbers are those of ``wmrctl montecarlo``.
CONTROLLERS = default_controllers()
ROWS = []
LOADS = {}


def load() -> float:
    return os.getloadavg()[0]


def timed(fn, repeat=1):
    """Median and all wall times [s] of ``repeat`` calls of ``fn``, and its last result."""
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, result


def row(group, measurement, implementation, count, seconds, unit, per_unit_us, note=""):
    ROWS.append(
        {
            "group": group,
            "measurement": measurement,
            "implementation": implementation,
            "count": count,
            "seconds": seconds,
            "unit": unit,
            "us_per_unit": per_unit_us,
            "note": note,
        }
    )
    print(f"  {measurement:38s} {implementation:44s} {per_unit_us:14.4g} µs/{unit}", flush=True)


# ------------------------------------------------------------------------------------------------
# 1. FLC evaluation


def bench_flc(scenario, repeat):
    print("1. fuzzy feedback evaluation (both FLCs)", flush=True)
    flc_v, flc_w = make_flcs(scenario.fuzzy)
    sk_v = to_skfuzzy(flc_v)
    sk_w = to_skfuzzy(flc_w, inputs=("e_y", "e_theta"), output="w_fb")
    rng = np.random.default_rng(0)
    n = 10_000
    x = rng.uniform(-1.2, 1.2, (4, n))
    xs = x.tolist()

    def ours_single(m=2000):
        for i in range(m):
            flc_v.evaluate(xs[0][i], xs[1][i])
            flc_w.evaluate(xs[2][i], xs[3][i])

    t, _, _ = timed(ours_single, repeat)
    row("flc", "single evaluation", "wmrctl FLC.evaluate (scalar path)", 2000, t, "evaluation",
        t / 2000 * 1e6)  # fmt: skip
    ours_one = t / 2000

    m_sk = 10

    def sk_single():
        for i in range(m_sk):
            skfuzzy_evaluate(sk_v, xs[0][i], xs[1][i])
            skfuzzy_evaluate(sk_w, xs[2][i], xs[3][i])

    t, _, _ = timed(sk_single, 1)
    row("flc", "single evaluation", "skfuzzy.control compute() (skfuzzy_evaluate)", m_sk, t,
        "evaluation", t / m_sk * 1e6)  # fmt: skip
    sk_one = t / m_sk

    def ours_batch():
        return flc_v.evaluate(x[0], x[1]), flc_w.evaluate(x[2], x[3])

    t, _, (bv, bw) = timed(ours_batch, max(5, repeat * 5))
    row("flc", "batch of 10,000", "wmrctl FLC.evaluate (array path)", n, t, "evaluation",
        t / n * 1e6)  # fmt: skip
    ours_batch_t = t / n

    def sk_batch():
        outs = []
        for system, (a, b) in ((sk_v, (0, 1)), (sk_w, (2, 3))):
            (l1, l2), out = system.wmrctl_io
            sim = skctrl.ControlSystemSimulation(system, cache=False)
            sim.reset()
            sim.input[l1] = np.clip(x[a], -1.0, 1.0)
            sim.input[l2] = np.clip(x[b], -1.0, 1.0)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                sim.compute()
            outs.append(np.asarray(sim.output[out], dtype=float))
        return outs

    t, _, (sv, sw) = timed(sk_batch, 1)
    agree = float(max(np.abs(sv - bv).max(), np.abs(sw - bw).max()))
    row("flc", "batch of 10,000", "skfuzzy.control compute() on arrays", n, t, "evaluation",
        t / n * 1e6, f"max |difference| to wmrctl {agree:.2g}")  # fmt: skip
    return {
        "single_ratio": sk_one / ours_one,
        "batch_vs_sk_single": sk_one / ours_batch_t,
        "batch_vs_sk_batch": (t / n) / ours_batch_t,
        "agreement": agree,
    }


# ------------------------------------------------------------------------------------------------
# 2. One run


def interconnect_run(scenario, controller):
    loop = closed_loop(scenario, controller)
    x0 = initial_state(scenario, controller, loop)
    return ct.input_output_response(loop, scenario.times, X0=x0)


def bench_single(scenario, repeat, ic_repeat):
    print("2. one run of the built-in scenario (60 s, dt = 0.01 s)", flush=True)
    out = {}
    steps = scenario.n_samples
    for c in CONTROLLERS:
        hand = handloop.run(scenario, c)
        sig = run_loop(scenario, c).signals
        worst = max(
            float(np.abs(a - sig[k]).max())
            for a, k in zip(hand, ("x", "y", "theta", "v", "w"), strict=True)
        )
        assert worst < 1e-9, f"hand-written loop differs from the engine by {worst:g}"
        t_ic, _, _ = timed(lambda c=c: interconnect_run(scenario, c), ic_repeat)
        row("single_run", c, "python-control input_output_response", 1, t_ic, "run", t_ic * 1e6)
        t_b, _, _ = timed(
            lambda c=c: run_batch(scenario, c, n_runs=1, execution=Execution(tune_memory=True)),
            repeat,
        )
        row("single_run", c, "batch engine, N = 1 (run_batch, with metrics)", 1, t_b, "run",
            t_b * 1e6)  # fmt: skip
        t_h, _, _ = timed(lambda c=c: handloop.run(scenario, c), repeat)
        row("single_run", c, "hand-written loop (floats + math)", 1, t_h, "run", t_h * 1e6,
            f"same trajectory as the engine to {worst:.1g}")  # fmt: skip
        out[c] = {"interconnect": t_ic, "batch1": t_b, "hand": t_h, "steps": steps}
    return out


# ------------------------------------------------------------------------------------------------
# 3. Monte Carlo


def bench_montecarlo(scenario, sample, repeat):
    print("3. Monte Carlo study: 1,000 cases × both controllers", flush=True)
    runs, steps = scenario.montecarlo.runs, scenario.n_samples
    run_steps = len(CONTROLLERS) * runs * steps
    out = {2: [], 1: []}
    for workers, times in ((None, repeat), (1, 1)):
        label = "both cores (default)" if workers is None else "one process"
        for i in range(times):
            before = load()
            t0 = time.perf_counter()
            study = run_study(scenario, execution=Execution(workers=workers, tune_memory=True))
            total = time.perf_counter() - t0
            div = ", ".join(f"{c} {n}" for c, n in study.n_diverged.items())
            note = (
                f"run {i + 1}; load {before:.1f}→{load():.1f}; diverged: {div}; "
                f"simulation {study.wall_time:.2f} s of {total:.2f} s"
            )
            row("montecarlo", f"{runs} cases × 2 controllers", f"batch engine, {label}",
                run_steps, total, "run-step", total / run_steps * 1e6, note)  # fmt: skip
            out[workers or 2].append(total)
    cases = sample_cases(scenario)
    per_run = {}
    for c in CONTROLLERS:
        times = []
        for i in range(sample):
            t, _, _ = timed(lambda c=c, i=i: interconnect_run(case_scenario(scenario, cases, i), c))
            times.append(t)
        per_run[c] = statistics.mean(times)
    loop_total = runs * sum(per_run.values())
    row("montecarlo", f"{runs} cases × 2 controllers",
        f"looping input_output_response (extrapolated from {sample} runs each)", run_steps,
        loop_total, "run-step", loop_total / run_steps * 1e6,
        "per run: " + ", ".join(f"{c} {t:.2f} s" for c, t in per_run.items()))  # fmt: skip
    out["loop"] = loop_total
    out["per_run_ic"] = per_run
    return out


def bench_chunks(scenario):
    print("   chunk size (2,000 runs × 10 s, both controllers, one process)", flush=True)
    sc = with_overrides(scenario, {"simulation.duration": 10.0})
    cases = sample_cases(sc, runs=2000)
    run_steps = 2 * 2000 * sc.n_samples
    best = {}
    for chunk in (250, 500, 1000, 2000):
        t, _, _ = timed(
            lambda chunk=chunk: run_batches(
                sc,
                CONTROLLERS,
                cases,
                execution=Execution(chunk_size=chunk, workers=1, tune_memory=True),
            )
        )
        row("chunk_size", f"2000 cases × 10 s, chunk {chunk}", "batch engine, one process",
            run_steps, t, "run-step", t / run_steps * 1e6)  # fmt: skip
        best[chunk] = t / run_steps * 1e6
    return best


def bench_components(scenario, repeat):
    """Time of each block function per sample on a realistic 1,000-run state (a profile)."""
    import timeit
    from types import SimpleNamespace

    from wmrctl.controllers import backstepping as bs
    from wmrctl.controllers import fuzzy as law
    from wmrctl.controllers import params as P
    from wmrctl.core import layout
    from wmrctl.core.disturbance import make_disturbance
    from wmrctl.core.plant import stage_times, unicycle_step
    from wmrctl.core.posture import posture_error
    from wmrctl.engines.batch import _case_scenarios, _engine_inputs
    from wmrctl.engines.memory import prefer_heap_memory
    from wmrctl.registry import get_controller

    print("   where the time goes (1,000 runs, per sample)", flush=True)
    prefer_heap_memory()
    sc = with_overrides(scenario, {"simulation.duration": 2.0})
    cases = sample_cases(sc, runs=1000)
    inputs = _engine_inputs(sc, _case_scenarios(sc, cases, 1000), "fuzzy")
    loop = run_loop(sc, "fuzzy", inputs.params, inputs.initial_pose,
                    make_disturbance(SimpleNamespace(**inputs.disturbance)))  # fmt: skip
    k, dt = sc.n_samples - 1, sc.simulation.dt
    s = loop.signals
    q = layout.empty((1000,), 3)
    q[..., 0], q[..., 1], q[..., 2] = s["x"][k], s["y"][k], s["theta"][k]
    u = layout.empty((1000,), 2)
    u[..., 0], u[..., 1] = s["v"][k], s["w"][k]
    e = posture_error(np.array([s["x_ref"][k, 0], s["y_ref"][k, 0], s["theta_ref"][k, 0]]), q)
    p = P.scenario_params(sc, "fuzzy")
    p.update(inputs.params)
    source = make_disturbance(SimpleNamespace(**inputs.disturbance))
    t = k * dt
    d = source(stage_times(t, dt, sc.simulation.substeps))
    flc_v, flc_w = make_flcs(sc.fuzzy)
    scale = law.input_scale(get_controller("fuzzy").gains(p))
    ff = law.feedforward_update(q, u, u)
    ref_q = np.array([0.5, 0.5, 0.3])
    parts = {
        "plant RK4 step (unicycle_step)": lambda: unicycle_step(
            t, q, u, dt, p["plant_uncertainty"], d, sc.simulation.substeps
        ),
        "both FLCs (fuzzy_feedback)": lambda: law.fuzzy_feedback(
            e, e[..., 0], flc_v, flc_w, p["fuzzy_kv"], p["fuzzy_kw"], scale
        ),
        "disturbance at the RK4 stage times": lambda: source(
            stage_times(t, dt, sc.simulation.substeps)
        ),
        "posture error (eq. 4)": lambda: posture_error(ref_q, q),
        "feed-forward with odometry (eq. 9)": lambda: law.feedforward(
            ff, q, e[..., 2], 0.3, 0.1, 0.5, 0.5, dt
        ),
        "backstepping law": lambda: bs.backstepping(e, 0.3, 0.1, 1.0, 10.0, 3.0),
    }
    out = {}
    for name, fn in parts.items():
        t_call = min(timeit.repeat(fn, number=50, repeat=max(3, repeat))) / 50
        row("components", name, "1,000 runs, one sample", 1000, t_call, "sample", t_call * 1e6)
        out[name] = t_call * 1e6
    # The stage headings of this very step: the heading plus up to dt of turning.
    n_stage = 4 * sc.simulation.substeps
    angles = q[..., 2] + np.linspace(0.0, dt, n_stage)[:, None] * u[..., 1]
    t_trig = min(
        timeit.repeat(lambda: (np.cos(angles), np.sin(angles)), number=50, repeat=max(3, repeat))
    )
    out["trig_ns"] = t_trig / 50 / (2 * angles.size) * 1e9
    out["trig_us"] = t_trig / 50 * 1e6
    return out


# ------------------------------------------------------------------------------------------------
# Report


def write_report(results, path_md, path_csv):
    table = pd.DataFrame(ROWS)
    table.to_csv(path_csv, index=False, float_format="%.6g")
    flc, single, mc, parts = (results[k] for k in ("flc", "single", "mc", "components"))
    runs = load_scenario().montecarlo.runs
    wall2 = min(mc[2])
    wall2_median = statistics.median(mc[2])
    per_run_batch = wall2_median / (2 * runs)  # the median study, to be conservative
    per_run_ic = statistics.mean(mc["per_run_ic"].values())
    us_step = wall2 / (2 * runs * single["fuzzy"]["steps"]) * 1e6

    def ok(flag):
        return "**met**" if flag else "**missed**"

    lines = [
        "# Benchmarks: batch engine, Monte Carlo study, FLC evaluation",
        "",
        "Generated by `python benchmarks/bench_batch.py` (issue 4); raw numbers in",
        "`reports/benchmarks.csv`. Wall-clock times on this machine: "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, NumPy {np.__version__}, "
        f"python-control {ct.__version__}, scikit-fuzzy {skfuzzy.__version__}. The machine is "
        "shared with other sessions; the 1-minute load average around each group was "
        + ", ".join(f"{k} {a:.1f}→{b:.1f}" for k, (a, b) in LOADS.items())
        + " (a load above the core count means the measurements got less than the whole "
        "machine).",
        "",
        "## Targets",
        "",
        "| target | measured | |",
        "| --- | --- | --- |",
        f"| batch FLC ≥ 1,000× faster per evaluation than `skfuzzy.control` | "
        f"{flc['batch_vs_sk_batch']:,.0f}× vs skfuzzy's own array mode, "
        f"{flc['batch_vs_sk_single']:,.0f}× vs one `compute()` per point | "
        f"{ok(flc['batch_vs_sk_batch'] >= 1000)} |",
        f"| 1,000-run two-controller study < 20 s | {wall2:.1f} s (fastest of {len(mc[2])}; "
        f"median {wall2_median:.1f} s) | {ok(wall2 < 20)} |",
        f"| < 1.7 µs per run-step | {us_step:.2f} µs (median "
        f"{wall2_median / (wall2 / us_step):.2f} µs) | {ok(us_step < 1.7)} |",
        f"| batch ≥ 100× faster per run than looping the interconnection | "
        f"{per_run_ic / per_run_batch:,.0f}× ({per_run_batch * 1e3:.1f} ms vs "
        f"{per_run_ic:.2f} s per run) | {ok(per_run_ic / per_run_batch >= 100)} |",
        "",
        "## 1. Fuzzy feedback evaluation (both FLCs: one ṽ_fb and one w̃_fb)",
        "",
        _md(table[table.group == "flc"]),
        "",
        f"The two implementations agree to {flc['agreement']:.1g} (skfuzzy's grid "
        "interpolation). Single evaluations: the toolkit's scalar path is "
        f"{flc['single_ratio']:,.0f}× faster than a `compute()`.",
        "",
        "## 2. One run of the built-in scenario (60 s at dt = 0.01 s, 6,000 samples)",
        "",
        _md(table[table.group == "single_run"]),
        "",
        "For one run the batch engine pays NumPy's per-call overhead on arrays of one element, so "
        "the hand-written scalar loop (the floor) is faster; the engine is for many runs at once. "
        + " ".join(
            f"{c}: interconnection {v['interconnect']:.2f} s, batch N = 1 {v['batch1']:.2f} s "
            f"({v['interconnect'] / v['batch1']:.1f}× faster), hand-written {v['hand']:.2f} s."
            for c, v in single.items()
        ),
        "",
        f"## 3. Monte Carlo study: {runs:,} cases × both controllers, 60 s each",
        "",
        _md(table[table.group == "montecarlo"]),
        "",
        f"Both cores: {', '.join(f'{t:.1f}' for t in mc[2])} s over {len(mc[2])} runs (the load "
        f"of other sessions varies); one process: {mc[1][0]:.1f} s; looping the interconnection "
        f"would take about {mc['loop'] / 3600:.1f} h.",
        "",
        "### Chunk size (runs stepped together), one process",
        "",
        _md(table[table.group == "chunk_size"]),
        "",
        "Larger chunks spread NumPy's per-call overhead over more runs; memory grows with the "
        "chunk (the metrics' signals: 7 × samples × chunk × 8 bytes, 336 MB at 1,000 runs of "
        "6,000 samples).",
        "",
        "## Where the time goes",
        "",
        "Each block function timed alone on a 1,000-run state (taken from a simulated batch), "
        "per sample:",
        "",
        _md(table[table.group == "components"]),
        "",
        _shares(parts),
        f"In the plant's step, the 2 × 4·substeps cosines and sines of the RK4 stage headings "
        f"alone take {parts['trig_us']:.0f} µs per sample of 1,000 runs "
        f"({parts['trig_ns']:.1f} ns each: NumPy's float64 sin/cos are not vectorised), whatever "
        "else is done. The rest is NumPy's per-call overhead, amortised over the chunk's runs "
        "(see the chunk-size table), and memory traffic. Beyond this, only a compiled kernel of "
        "the step (e.g. numba) would go much faster, and it would be a second copy of the "
        "physics to keep equal to the blocks' one.",
    ]
    # Sections other scripts own (bench_execution.py's "execution") are kept as they are.
    kept = list(sections(path_md).values())
    path_md.write_text("\n".join(lines) + "\n" + "".join("\n" + k for k in kept), encoding="utf-8")


def _shares(parts):
    fuzzy = [k for k in parts if k not in ("backstepping law", "trig_ns", "trig_us")]
    total = sum(parts[k] for k in fuzzy)
    text = ", ".join(f"{k} {parts[k] / total:.0%}" for k in fuzzy)
    return (
        f"For the proposed controller these add up to {total:.0f} µs per sample of 1,000 runs "
        f"({total / 1000:.2f} µs per run-step): {text}. "
    )


def _md(df):
    head = "| measurement | implementation | count | seconds | µs per unit | note |"
    body = [head, "| --- | --- | ---: | ---: | ---: | --- |"]
    for _, r in df.iterrows():
        body.append(
            f"| {r.measurement} | {r.implementation} | {r['count']:,} | {r.seconds:.4g} | "
            f"{r.us_per_unit:.4g} per {r.unit} | {r.note} |"
        )
    return "\n".join(body)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="repeats of the short measurements")
    parser.add_argument(
        "--interconnect-sample", type=int, default=2,
        help="interconnected runs per controller timed to extrapolate the study's loop",
    )  # fmt: skip
    parser.add_argument(
        "--mc-repeat", type=int, default=3, help="repeats of the 1,000-case study on both cores"
    )
    parser.add_argument("--out", default=str(ROOT / "reports"), help="folder of the report")
    args = parser.parse_args()
    scenario = load_scenario()
    results = {}
    for name, fn in (
        ("flc", lambda: bench_flc(scenario, args.repeat)),
        ("single", lambda: bench_single(scenario, args.repeat, 1)),
        ("mc", lambda: bench_montecarlo(scenario, args.interconnect_sample, args.mc_repeat)),
        ("chunks", lambda: bench_chunks(scenario)),
        ("components", lambda: bench_components(scenario, args.repeat)),
    ):
        before = load()
        results[name] = fn()
        LOADS[name] = (before, load())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_report(results, out / "benchmarks.md", out / "benchmarks.csv")
    print(f"wrote {out / 'benchmarks.md'} and {out / 'benchmarks.csv'}")


if __name__ == "__main__":
    main()
