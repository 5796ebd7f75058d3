"""``wmrctl report`` computes the linearisation studies as one task beside the runs."""

import argparse
import os

import numpy as np

from wmrctl.cli import common, report
from wmrctl.engines import execution
from wmrctl.scenario import with_overrides


def _fake_studies(scenario, quick):
    return {"pid": os.getpid(), "name": scenario.name, "quick": quick}


def test_the_studies_run_in_a_worker_beside_the_runs(short, monkeypatch):
    """With forked workers the studies are one more task, started first (the costliest): they
    run in a worker process, not after the runs in this one, and the runs come back in the
    order of the names with the numbers they have in-process."""
    scenario = with_overrides(short, {"simulation.duration": 2.0})
    monkeypatch.setattr(report, "_studies", _fake_studies)  # inherited by the forked workers
    monkeypatch.setattr(execution.os, "cpu_count", lambda: 2)
    args = argparse.Namespace(linearization=True, quick=True)
    names = ["backstepping", "linear"]
    with execution.use_executor(execution.LocalExecutor(start_method="fork")):
        results, found = report.runs_and_studies(scenario, names, "direct", args)
    assert [r.controller for r in results] == names
    assert found["pid"] != os.getpid() and found["quick"] is True
    alone = common.run_controllers(scenario, names, "direct", parallel=False)
    for a, b in zip(results, alone, strict=True):
        np.testing.assert_array_equal(a.timeseries.to_numpy(), b.timeseries.to_numpy())


def test_without_the_studies_only_the_runs_are_made(short, monkeypatch):
    """``--no-linearization``: no studies task, None for the studies."""
    scenario = with_overrides(short, {"simulation.duration": 2.0})
    monkeypatch.setattr(report, "_studies", lambda *a: (_ for _ in ()).throw(AssertionError))
    args = argparse.Namespace(linearization=False, quick=True)
    results, found = report.runs_and_studies(scenario, ["backstepping"], "direct", args)
    assert found is None and [r.controller for r in results] == ["backstepping"]
