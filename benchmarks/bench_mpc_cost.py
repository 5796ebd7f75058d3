"""What the MPC costs on the bench: time per solve and per 30 s run in the batch engine.

The bench's ``lab_robot`` setup (``examples/lab_robot.toml``: limits active, 30 s at dt = 0.01 s)
as a batch of 8 runs (``run_batch``, one chunk, in this process), for ``mpc`` at its default
(horizon 15, sample 0.1 s) and at a finer sample and other horizons, beside ``lqr`` and the
paper's pair. The per-solve time is the MPC setup's own clock (QP assembly and DAQP, from
Python; the QP matrices are shared by the runs of a batch with the same weights, the DAQP call is
per run). Writes the section ``mpc-cost`` of ``reports/benchmarks.md``.

Run: ``python benchmarks/bench_mpc_cost.py [--runs 8] [--no-write]``
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import wmrctl
from wmrctl.controllers.binding import bind
from wmrctl.engines.batch import run_batch
from wmrctl.engines.execution import Execution
from wmrctl.scenario import with_overrides

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _sections import put_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

CASES = (
    ("fuzzy", {}),
    ("backstepping", {}),
    ("lqr", {}),
    ("mpc", {}),
    ("mpc", {"mpc.sample": 0.05}),
    ("mpc", {"mpc.horizon": 10}),
    ("mpc", {"mpc.horizon": 20, "mpc.sample": 0.05}),
    ("mpc", {"mpc.warm_start": False}),
)


def uptime() -> str:
    out = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout
    return out.strip().split("load average:")[-1].strip()


def solve_cost(scenario, runs):
    """µs per QP of the MPC in a batch of ``runs`` (its setup's clock), and the QPs per run."""
    from wmrctl.engines.direct import run_loop

    binding = bind(scenario, "mpc")
    poses = [scenario.simulation.initial_pose] * runs
    run_loop(scenario, "mpc", binding=binding, initial_pose=poses)
    timing = binding.setup.timing()
    return timing["us_per_solve"], timing["solves"] / runs


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=2, help="best of this many batches")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(argv)
    base = wmrctl.load_scenario(ROOT / "examples" / "lab_robot.toml")
    load = uptime()
    per_run = {}
    rows = [
        "| controller | settings | s per batch | s per run | µs per QP | QPs per run |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for name, overrides in CASES:
        sc = with_overrides(base, overrides)
        run_batch(with_overrides(sc, {"simulation.duration": 0.5}), name, n_runs=2)  # warm-up
        wall = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = run_batch(sc, name, n_runs=args.runs, checks=False,
                            execution=Execution(workers=1))  # fmt: skip
            wall = min(wall, time.perf_counter() - t0)
        per_run[(name, tuple(overrides.items()))] = wall / args.runs
        assert (res.status == "ok").all(), res.status
        settings = ", ".join(f"{k.split('.')[1]} = {v}" for k, v in overrides.items()) or "default"
        us, qps = solve_cost(sc, args.runs) if name == "mpc" else (float("nan"), 0)
        qp = f"{us:,.0f}" if name == "mpc" else "–"
        n_qp = f"{qps:.0f}" if name == "mpc" else "–"
        rows.append(
            f"| {name} | {settings} | {wall:.2f} | {wall / args.runs:.3f} | {qp} | {n_qp} |"
        )
        print(rows[-1], flush=True)
    ratio = per_run[("mpc", ())] / per_run[("lqr", ())]
    text = (
        "## MPC cost per solve and per run (issue 21)\n\n"
        f"`python benchmarks/bench_mpc_cost.py`: a batch of {args.runs} runs of "
        "`examples/lab_robot.toml` (the bench's `lab_robot` family: limits active, 30 s at "
        "dt = 0.01 s) in the batch engine, in this process, no checks (`checks=False`, as a "
        "tuning's candidates), after a warm-up batch. µs per QP: the MPC setup's own clock "
        f"(assembly and DAQP from Python). Load average before: {load}.\n\n"
        + "\n".join(rows)
        + f"\n\nThe default MPC (horizon 15, sample 0.1 s: 301 QPs per 30 s run) costs "
        f"{ratio:.1f} times the unconstrained LQR per run here (best of {args.repeat} batches "
        "each; at this load single timings vary by a factor of two, so read the columns as "
        "orders of magnitude). Per run the MPC adds its QPs, a few hundred µs to a few ms "
        "each at this load (tens of µs of DAQP, the rest the assembly and the call from "
        "Python). In a batch the QP matrices are built once per sample for all runs that share "
        "the weights and only the DAQP call is per run, so a batched solve across runs would "
        "save little more than that call; the lever is the MPC sample (the held increment): "
        "the QPs per run scale with 1/sample. At these costs the MPC does not dominate a bench "
        "run of the same runs; if it ever does, keep a coarser sample (0.1-0.2 s with hold) "
        "rather than drop it.\n"
    )
    print(text)
    if not args.no_write:
        put_section(ROOT / "reports" / "benchmarks.md", "mpc-cost", text)


if __name__ == "__main__":
    main()
