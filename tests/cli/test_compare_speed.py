"""How ``run_controllers`` (wmrctl compare, simulate, report) decides on worker processes."""

import sys

import pytest

from wmrctl.cli import common
from wmrctl.engines import execution


def _in_process(self, tasks, n, progress):
    return execution.LocalExecutor(1).run(tasks, progress)


def test_forked_workers_start_after_the_engines_are_imported(short, monkeypatch):
    """With forked workers the pool is used (two runs, no --workers) and is started only once
    the engines (python-control) are imported in the parent, so the workers inherit them."""
    seen = []

    def pool(self, tasks, n, progress):
        seen.append((n, "wmrctl.engines.simulate" in sys.modules, "control" in sys.modules))
        return _in_process(self, tasks, n, progress)

    monkeypatch.setattr(execution.LocalExecutor, "_run_pool", pool)
    monkeypatch.setattr(execution.os, "cpu_count", lambda: 2)
    # As in a fresh command: the engines not imported yet (restored after the test).
    import wmrctl.engines

    monkeypatch.delitem(sys.modules, "wmrctl.engines.simulate", raising=False)
    monkeypatch.delattr(wmrctl.engines, "simulate", raising=False)
    results = common.run_controllers(short, ["fuzzy", "backstepping"], "direct",
                                     start_method="fork")  # fmt: skip
    assert [r.controller for r in results] == ["fuzzy", "backstepping"]
    assert seen == [(2, True, True)]


@pytest.mark.parametrize("method", ["spawn", "forkserver"])
def test_workers_that_would_import_everything_again_are_not_started(short, monkeypatch, method):
    """Spawned or forkserver workers would import python-control again (more than a run
    costs): the runs go in-process unless --workers asks for processes."""
    monkeypatch.setattr(execution.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(
        execution.LocalExecutor, "_run_pool", lambda *a: pytest.fail("a pool was started")
    )
    results = common.run_controllers(short, ["fuzzy", "backstepping"], "direct",
                                     start_method=method)  # fmt: skip
    assert [r.controller for r in results] == ["fuzzy", "backstepping"]
    asked = []
    monkeypatch.setattr(
        execution.LocalExecutor, "_run_pool", lambda self, t, n, p: asked.append(n) or
        _in_process(self, t, n, p),
    )  # fmt: skip
    common.run_controllers(short, ["fuzzy", "backstepping"], "direct", workers=2,
                           start_method=method)  # fmt: skip
    assert asked == [2]
