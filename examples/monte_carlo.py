"""A Monte Carlo robustness study with the batch engine.

Draws cases (model uncertainty Delta, disturbance amplitudes and phases, initial-pose offsets)
uniformly from the scenario's ``[montecarlo]`` ranges with a seed, runs every chosen controller on
the same cases at once (the batch engine steps all runs together through the same block
functions as the python-control blocks), prints the summary table (mean, p5, p50, p95, worst per
metric) and saves the distributions as ``monte_carlo.png``. ``wmrctl montecarlo`` does the same
from the command line and writes ``runs.csv`` and ``summary.csv`` too.

Run: ``python examples/monte_carlo.py [--out DIR] [--runs N] [--duration S]``.
"""

import argparse
from pathlib import Path

import wmrctl
from wmrctl.analysis.montecarlo import run_study
from wmrctl.reporting import plots
from wmrctl.reporting.montecarlo import distribution_figure, format_summary

params = {
    "runs": 100,  # cases, each run by every controller
    "seed": 1,  # the same seed draws the same cases
    "duration": 30.0,  # s, one lap of the lemniscate
    "controllers": ("fuzzy", "backstepping", "lqr"),
    "uncertainty": [-0.3, 0.3],  # range of Delta, wider than the built-in +-0.2
}


def main(out: Path, runs: int | None = None, duration: float | None = None) -> None:
    scenario = wmrctl.with_overrides(
        wmrctl.load_scenario(),
        {
            "simulation.duration": duration or params["duration"],
            "montecarlo.uncertainty": params["uncertainty"],
        },
    )
    study = run_study(
        scenario, runs or params["runs"], params["seed"], controllers=params["controllers"]
    )
    print(format_summary(study))
    print(f"diverged runs: {study.n_diverged}")
    out.mkdir(parents=True, exist_ok=True)
    plots.save(distribution_figure(study), out / "monte_carlo.png")
    print(f"figure written to {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--runs", type=int, help="override the number of cases")
    parser.add_argument("--duration", type=float, help="override the run's duration [s]")
    args = parser.parse_args()
    main(args.out, args.runs, args.duration)
