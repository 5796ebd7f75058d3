"""The sampled-stability check of a run, the previous code and this one side by side.

Every run that ``wmrctl simulate``, Monte Carlo, a sweep or the bench scores gets the check of
:func:`wmrctl.engines.checks.stability_verdict` (the linearised one-sample error map at ~21
samples along the reference); on the bench's realistic track every held-out case has its own
actuator lag, so every case is its own check: 7,200 of the 7,650 checks of a full
``wmr-track-v2`` run (issue 20). This script times the check on such cases: the built-in
scenario (60 s at dt = 0.01 s) with a first-order actuator whose time constants are drawn per
case in [30, 80] ms (the suite's realistic range), every registered controller at its
default gains, ``--cases`` cases each.

Both packages are extracted with ``git archive`` (``--old``, ``--new``) and run in their own
``python`` process, old then new, ``--rounds`` times, so that the load of the shared machine
falls on both alike; one check per controller is run first and not timed (imports, the first
design). The verdicts of old and new are compared: the same stable/unstable verdict for
every case, and the largest difference of ρ.

Prints Markdown; ``--write`` puts it into the ``stability-check`` section of
``reports/benchmarks.md``.

Run: ``python benchmarks/bench_stability_check.py [--old REV] [--new REV] [--cases 8]
[--rounds 2] [--write]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _sections import put_section  # noqa: E402
from bench_help import extract  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: The measuring process, run with the extracted package first on sys.path.
WORKER = r"""
import json, sys, time
import numpy as np
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.engines.checks import stability_verdict
from wmrctl.registry import controllers
from wmrctl.scenario import with_overrides
import wmrctl.controllers.builtin  # noqa: F401

cases = int(sys.argv[1])
base = load_scenario()
tau = np.random.default_rng(20).uniform(0.03, 0.08, size=(cases + 1, 2))
def case(i):
    lag = {"kind": "first_order", "time_constant": [float(tau[i, 0]), float(tau[i, 1])]}
    return with_overrides(base, {"actuator": lag})
out = {}
for spec in controllers():
    stability_verdict(case(cases), spec.name)  # warm-up, not timed
    seconds, rho, unstable = [], [], []
    for i in range(cases):
        sc = case(i)
        t0 = time.perf_counter()
        v = stability_verdict(sc, spec.name)
        seconds.append(time.perf_counter() - t0)
        rho.append(v.rho_max)
        unstable.append(bool(v.unstable))
    out[spec.name] = {"seconds": seconds, "rho": rho, "unstable": unstable}
print(json.dumps(out))
"""


def uptime() -> str:
    out = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout
    return out.strip().split("load average:")[-1].strip()


def measure(tree, cases):
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, "-c", WORKER, str(cases)],
        env=env, capture_output=True, text=True, check=True, cwd=tree,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def markdown(old, new, rev_old, rev_new, cases, rounds, loads):
    names = list(new[0])
    lines = [
        "## The sampled-stability check of a run (issue 20)",
        "",
        f"Written by `python benchmarks/bench_stability_check.py --old {rev_old} --new "
        f"{rev_new} --cases {cases} --rounds {rounds}`: the check of one run "
        "(`engines.checks.stability_verdict`) on the built-in scenario (60 s at dt = 0.01 s) "
        "with a first-order actuator whose time constants are drawn per case in [30, 80] ms "
        "(the realistic track's range: each case is its own check), every controller at its "
        f"default gains, {cases} cases each, old and new alternately in their own processes, "
        f"{rounds} rounds; median seconds per check over all rounds and cases. Machine: "
        f"{platform.machine()}, {os.cpu_count()} cores shared with other jobs, Python "
        f"{platform.python_version()}; load average before each round: {'; '.join(loads)}.",
        "",
        "| controller | old [s per check] | new [s per check] | old / new | same verdicts | "
        "max abs(Δρ) |",
        "|---|---:|---:|---:|---|---:|",
    ]
    tot_old = tot_new = 0.0
    for name in names:
        so = [s for r in old for s in r[name]["seconds"]]
        sn = [s for r in new for s in r[name]["seconds"]]
        tot_old, tot_new = tot_old + sum(so), tot_new + sum(sn)
        same = all(
            a == b for r, q in zip(old, new, strict=True)
            for a, b in zip(r[name]["unstable"], q[name]["unstable"], strict=True)
        )  # fmt: skip
        drho = max(
            abs(a - b) for r, q in zip(old, new, strict=True)
            for a, b in zip(r[name]["rho"], q[name]["rho"], strict=True)
        )  # fmt: skip
        mo, mn = statistics.median(so), statistics.median(sn)
        lines.append(
            f"| `{name}` | {mo:.3f} | {mn:.3f} | {mo / mn:.1f} | {'yes' if same else 'NO'} | "
            f"{drho:.1e} |"
        )
    lines += [
        f"| all (total time) | {tot_old:.1f} | {tot_new:.1f} | {tot_old / tot_new:.1f} | | |",
        "",
    ]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default="HEAD~1", help="git revision of the old code")
    parser.add_argument("--new", default="HEAD", help="git revision of the new code")
    parser.add_argument("--cases", type=int, default=8, help="cases per controller")
    parser.add_argument("--rounds", type=int, default=2, help="old-then-new rounds")
    parser.add_argument("--write", action="store_true", help="update reports/benchmarks.md")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        trees = {}
        for label, rev in (("old", args.old), ("new", args.new)):
            (Path(tmp) / label).mkdir()
            trees[label] = extract(rev, Path(tmp) / label)
        old, new, loads = [], [], []
        for _ in range(args.rounds):
            loads.append(uptime())
            old.append(measure(trees["old"], args.cases))
            new.append(measure(trees["new"], args.cases))
    text = markdown(old, new, args.old, args.new, args.cases, args.rounds, loads)
    print(text)
    if args.write:
        put_section(ROOT / "reports" / "benchmarks.md", "stability-check", text)


if __name__ == "__main__":
    main()
