"""A robustness map: steady-state error over model uncertainty x disturbance amplitude.

Sweeps the uncertainty Delta and the amplitude of the x-disturbance on a grid, every chosen
controller at every grid point, each point repeated on a few cases sampled from the scenario's
``[montecarlo]`` ranges (initial pose, phases and the other amplitudes), and saves one heat map
per metric: the mean steady-state RMS position error (``sweep_rmse_ss_pos.png``) and the diverged
fraction (``sweep_diverged.png``), one panel per controller on one colour scale. ``wmrctl sweep``
does the same from the command line and writes ``points.csv`` and ``summary.csv`` too.

Run: ``python examples/sweep.py [--out DIR] [--duration S] [--seeds N]``.
"""

import argparse
from pathlib import Path

import wmrctl
from wmrctl.analysis.sweep import run_sweep
from wmrctl.reporting import plots
from wmrctl.reporting.sweep import format_sweep, map_figure

params = {
    "grids": (
        "plant.uncertainty=-0.3:0.3:7",  # Delta, wider than the built-in +-0.2
        "disturbance.amplitude[x]=0:0.08:5",  # m/s
    ),
    "seeds": 5,  # sampled cases per grid point (0 or 1: none)
    "duration": 30.0,  # s, one lap of the lemniscate
    "controllers": ("fuzzy", "backstepping"),
    "metrics": ("rmse_ss_pos", "diverged"),  # any metrics.csv column, rmse_ss_pos or diverged
}


def main(out: Path, duration: float | None = None, seeds: int | None = None) -> None:
    scenario = wmrctl.with_overrides(
        wmrctl.load_scenario(), {"simulation.duration": duration or params["duration"]}
    )
    sweep = run_sweep(
        scenario,
        params["grids"],
        controllers=params["controllers"],
        seeds=params["seeds"] if seeds is None else seeds,
        metrics=params["metrics"],
    )
    print(format_sweep(sweep))
    out.mkdir(parents=True, exist_ok=True)
    for metric in sweep.metrics:
        plots.save(map_figure(sweep, metric), out / f"sweep_{metric}.png")
    print(f"figures written to {out}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--duration", type=float, help="override the run's duration [s]")
    parser.add_argument("--seeds", type=int, help="override the seeds per grid point")
    args = parser.parse_args()
    main(args.out, args.duration, args.seeds)
