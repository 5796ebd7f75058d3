"""The batch engine's phase before the first step: validating every run's scenario (issue 18).

``run_batches`` validates the scenario of every run (:func:`wmrctl.engines.batch.case_scenario`:
the base scenario with that run's case values, checked like a file) and gathers the engine's
per-run inputs from those scenarios, serially in the caller, before any run is stepped. For
``wmrctl montecarlo --runs 1000000`` that phase took many minutes with no sign of life.

This script times that phase on the Monte Carlo cases of the built-in scenario (10,000 runs,
the paper's two controllers by default) two ways, in one process, on the same cases:

* before: as the engine did it (the integration branch of issue 18): ``case_scenario`` per run
  (which checked and converted the whole cases mapping again for every run) and, per
  controller, :func:`wmrctl.engines.direct.divergence_bound` per run;
* after: the engine's own ``_case_scenarios`` (the cases checked once per batch, runs with
  equal values validated once) and ``_engine_inputs`` with the divergence bounds computed once
  for all controllers.

It checks that both give the same engine inputs, byte for byte, then prints the wall times
(``time.perf_counter``, the median of ``--repeat`` rounds) and the cost per run. The machine
may be shared: the load average is printed before and after. Nothing is written.

Run: ``python benchmarks/bench_case_validation.py [--runs 10000] [--repeat 3]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wmrctl import load_scenario  # noqa: E402
from wmrctl.analysis.montecarlo import configure, default_controllers, sample_cases  # noqa: E402
from wmrctl.core.trajectory import make_reference  # noqa: E402
from wmrctl.engines import batch  # noqa: E402
from wmrctl.engines.direct import divergence_bound  # noqa: E402


def before(scenario, cases, n, controllers):
    """The phase as the engine ran it before: the cases re-checked per run, bounds per
    controller."""
    runs = [batch.case_scenario(scenario, cases, i) for i in range(n)]
    ref = make_reference(scenario.reference, scenario.simulation.duration)(scenario.times)
    ref_xy = {"x_ref": ref.x, "y_ref": ref.y}
    inputs = {}
    for c in controllers:
        bound = np.array([divergence_bound(s, ref_xy) for s in runs])
        inputs[c] = batch._engine_inputs(scenario, runs, c, bound)
    return inputs


def after(scenario, cases, n, controllers):
    """The phase as ``run_batches`` runs it now."""
    runs = batch._case_scenarios(scenario, cases, n)
    bound = batch._divergence_bounds(scenario, runs)
    return {c: batch._engine_inputs(scenario, runs, c, bound) for c in controllers}


def _bytes(inputs):
    """Every array and value of the engine inputs, as bytes (for an exact comparison)."""
    out = []
    for c in sorted(inputs):
        x = inputs[c]
        for part in (x.params, x.disturbance, x.sensor):
            for k in sorted(part):
                v = part[k]
                out.append((c, k, np.asarray(v).tobytes() if not isinstance(v, str) else v))
        out += [(c, "pose", x.initial_pose.tobytes()), (c, "bound", x.bound.tobytes())]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=10_000)
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    scenario = configure(load_scenario(), args.runs, 1)
    cases, n = batch.normalise_cases(sample_cases(scenario))
    controllers = tuple(default_controllers())
    print(f"load average before: {os.getloadavg()}")
    print(f"{n} runs, controllers {', '.join(controllers)}, keys {', '.join(cases)}")
    assert _bytes(before(scenario, cases, n, controllers)) == _bytes(
        after(scenario, cases, n, controllers)
    ), "the engine inputs differ"
    print("engine inputs: identical, byte for byte")
    for name, fn in (("before", before), ("after", after)):
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            fn(scenario, cases, n, controllers)
            times.append(time.perf_counter() - start)
        t = statistics.median(times)
        print(
            f"{name:>6}: {t:7.2f} s (median of {args.repeat}: "
            f"{', '.join(f'{x:.2f}' for x in times)}), {1e3 * t / n:.3f} ms per run, "
            f"{1e6 * t / n / 60:.1f} min per 10^6 runs"
        )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
