"""Fair comparison of the paper's two controllers: a thin script over ``wmrctl bench``.

The paper compares its proposed controller with a backstepping baseline whose gains it never
states. This runs the bench (:mod:`wmrctl.bench`) for the two roles of
:func:`wmrctl.registry.paper_roles` on the suite ``analyses/fair_comparison_suite.toml`` (one
lap of the paper's lemniscate with a laboratory robot's limits for training, six held-out
paths of 32 cases each) twice:

* ``tuned/``: both controllers tuned by the same procedure, objective and budget;
* ``paper_gains/``: both with the scenario's gains, untuned (``--no-tune``): the paper's setting.

and judges the proposed controller against the baseline on both with
:func:`wmrctl.bench.claims.bench_claims` (the same judgement ``wmrctl report --bench``
makes). It writes, into one staged folder (all of it appears, or nothing):

* ``tuned/`` and ``paper_gains/``: the two bench results (leaderboard, families, runs, ranking
  figure, tuned scenarios, manifest);
* ``comparison.csv``: per family and setting, both scores, their ratio and its interval;
* ``comparison.png``: those ratios with their intervals;
* ``README.md``: the paragraph generated from these numbers.

Usage: ``python analyses/fair_comparison.py [--budget N] [--seed S] [--out DIR] [--quick]
[--scheduler ...]`` (default budget 400 candidates, into ``reports/fair_comparison/``;
``--quick`` is a smoke run: budget 10, 200 bootstrap resamples, into
``out/fair_comparison_quick/``). Every number comes from the run; the same options give the
same files.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import pandas as pd

from wmrctl.bench import load_suite, run_bench
from wmrctl.bench.claims import bench_claims
from wmrctl.engines.execution import make_executor, use_executor
from wmrctl.output import staged_folder
from wmrctl.registry import get_controller, paper_roles
from wmrctl.reporting import plots
from wmrctl.reporting.bench import write_bench

HERE = Path(__file__).resolve().parent
SUITE = HERE / "fair_comparison_suite.toml"
SETTINGS = {"paper_gains": False, "tuned": True}
LABELS = {"paper_gains": "the scenario's gains (untuned)", "tuned": "equal tuning"}


def parse_args():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--budget", type=int, default=400, help="candidates per controller (400)")
    p.add_argument("--seed", type=int, default=0, help="optimiser and bootstrap seed (0)")
    p.add_argument("--out", help="output folder (default reports/fair_comparison)")
    p.add_argument("--quick", action="store_true", help="smoke run: budget 10, 200 resamples")
    p.add_argument("--scheduler", default="local", help="local (default), dask or tcp://...")
    args = p.parse_args()
    if args.out is None:
        where = "out/fair_comparison_quick" if args.quick else "reports/fair_comparison"
        args.out = str(HERE.parent / where)
    return args


def say(msg):
    print(f"fair_comparison: {msg}", file=sys.stderr, flush=True)


def comparison_table(judged) -> pd.DataFrame:
    rows = []
    for setting, c in judged.items():
        for r in c.families.itertuples(index=False):
            rows.append({"setting": setting, **r._asdict()})
        ratio, lo, hi = c.overall
        rows.append(
            {"setting": setting, "family": "overall (geometric mean of ratios)", "ratio": ratio,
             "ratio_lo": lo, "ratio_hi": hi, "verdict": c.verdict}
        )  # fmt: skip
    return pd.DataFrame(rows)


def figure(table, proposed, baseline):
    """Per family, proposed / baseline score ratio with its interval, for both settings."""
    families = list(dict.fromkeys(table["family"]))
    fig, ax = plots.subplots(figsize=(8.0, 0.45 * len(families) + 1.8))
    for k, (setting, marker) in enumerate((("paper_gains", "s"), ("tuned", "o"))):
        rows = table[table["setting"] == setting].set_index("family").loc[families]
        y = [i + (k - 0.5) * 0.25 for i in range(len(families))]
        err = [rows["ratio"] - rows["ratio_lo"], rows["ratio_hi"] - rows["ratio"]]
        ax.errorbar(rows["ratio"], y, xerr=err, fmt=marker, capsize=3, label=LABELS[setting])
    ax.axvline(1.0, color="0.4", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yticks(range(len(families)), families)
    ax.invert_yaxis()
    # Round plain labels (0.05, 0.1, 0.2, 0.5, 1) over the drawn range: labelling every minor
    # tick of a log axis runs the labels together (0.05 0.06 0.07 ...).
    lo = min(float(table["ratio_lo"].min()), 1.0)
    hi = max(float(table["ratio_hi"].max()), 1.0)
    ax.set_xlim(lo / 1.15, hi * 1.15)
    plots.log_ticks(ax.xaxis, lo / 1.15, hi * 1.15)
    ax.set_xlabel(
        f"score ratio {proposed} / {baseline} [-], log scale\n"
        "(< 1: the proposed controller is better; bars: 95 % paired bootstrap interval)"
    )
    ax.set_title(
        "Fair comparison, score ratio per held-out family:\n"
        f"{plots.label(proposed)} vs {plots.label(baseline)}"
    )
    ax.grid(True, axis="x", alpha=0.3)
    plots.legend_below(fig, [ax])
    return fig


def _g(v):
    return "∞" if math.isinf(v) else f"{v:.3g}"


def readme(judged, suite, budget, wall) -> str:
    c0 = next(iter(judged.values()))
    p, b = c0.proposed, c0.baseline
    lines = [
        f"# Fair comparison: {get_controller(p).label} (`{p}`) vs {get_controller(b).label} "
        f"(`{b}`)",
        "",
        f"Generated by `python analyses/fair_comparison.py` (a thin script over `wmrctl bench`) "
        f"on the suite `{suite.name}` version {suite.version} "
        f"([`analyses/fair_comparison_suite.toml`](../../analyses/fair_comparison_suite.toml)): "
        f"{suite.description.strip()} Tuned: {budget} candidate evaluations per controller; "
        f"{wall:.0f} s wall time on a shared 2-core machine.",
        "",
    ]
    for setting, c in judged.items():
        ratio, lo, hi = c.overall
        fam = c.families
        n = {v: int((fam["verdict"] == v).sum()) for v in ("better", "worse")}
        lines.append(
            f"- **{LABELS[setting]}** ([`{setting}/`]({setting}/leaderboard.md)): overall score "
            f"ratio {_g(ratio)} (95 % interval {_g(lo)} to {_g(hi)}): the proposed controller "
            f"is **{c.verdict}** than the baseline; better in {n['better']}, worse in "
            f"{n['worse']} of {len(fam)} held-out families."
        )
    lines += [
        "",
        "Per family and setting: [`comparison.csv`](comparison.csv) (both scores, the ratio, its "
        "interval, diverged runs, steady-state errors).",
        "",
        "![score ratios per family](comparison.png)",
        "",
    ]
    return "\n".join(lines)


def main():
    args = parse_args()
    roles = paper_roles()
    controllers = (roles["proposed"], roles["baseline"])
    suite = load_suite(SUITE)
    options = {"bootstrap": 200} if args.quick else {}
    budget = 10 if args.quick else args.budget
    population = 5 if args.quick else 20
    start = time.perf_counter()
    results = {}
    with use_executor(make_executor(args.scheduler)):
        for setting, tune in SETTINGS.items():
            say(f"{setting}: bench of {', '.join(controllers)} on {suite.name}")
            results[setting] = run_bench(
                suite, controllers, budget, args.seed, tune_gains=tune, population=population,
                **options,
            )  # fmt: skip
    wall = time.perf_counter() - start
    with staged_folder(args.out, force=True) as stage:
        for setting, result in results.items():
            (stage / setting).mkdir()
            write_bench(result, stage / setting)
        judged = {s: bench_claims(stage / s) for s in results}
        table = comparison_table(judged)
        table.to_csv(stage / "comparison.csv", index=False, float_format="%.6g")
        plots.save(figure(table, *controllers), stage / "comparison.png")
        (stage / "README.md").write_text(readme(judged, suite, budget, wall), encoding="utf-8")
    say(f"{wall:.0f} s; wrote {args.out}/")


if __name__ == "__main__":
    main()
