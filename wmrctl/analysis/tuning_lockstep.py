"""Several tunings of one controller in lock-step: their generations simulated as ONE batch.

The batch engine's cost per run-step falls steeply with the batch size: a generation of 20 to
80 candidates × 3 training cases (60 to 240 runs) is dominated by numpy's per-operation
overhead, while 5 seeds' generations together (300 to 1,200 runs) run 3 to 4 times faster per
run-step (``benchmarks/bench_tuning_lockstep.py``). :func:`tune_lockstep` runs each optimiser
seed's :func:`wmrctl.analysis.tuning.tune` unchanged, each in its own thread, and gives them one
evaluator: a seed that asks for its generation's costs waits until every seed still searching
has asked, then the union of their candidates is simulated as one batch and each seed gets its
own rows back. A seed that stops (converged, or at its budget) leaves the lock-step; the others
go on without it.

Only the batching changes: each search is the one :func:`~wmrctl.analysis.tuning.tune` runs
alone (the same candidates, in the same order, from the same random streams), and every run of
the batch engine is computed independently of the others in its batch, so each seed's history
is the same, number for number, as tuning it alone (``tests/analysis/test_tuning_lockstep.py``
checks it). Only one thread computes at a time (the others wait for their rows), so the
threads add no parallelism and no nondeterminism: the union batch is assembled in the order of
the seeds, whatever order they asked in.
"""

from __future__ import annotations

import contextvars
import threading

import numpy as np

from .tuning import evaluate_cases, tune

__all__ = ["tune_lockstep"]

#: Seconds between the main thread's checks of its workers (so that Ctrl-C is seen).
_POLL = 0.2


class _Lockstep:
    """The shared evaluator: collects one request per searching seed, then runs them as one."""

    def __init__(self, scenario, controller, objective, execution, n):
        self._args = (scenario, controller, objective, execution)
        self._cond = threading.Condition()
        self._active = n
        self._pending = {}
        self._results = {}
        self.error = None

    def evaluator(self, key):
        """The ``cases -> costs`` function of seed number ``key``."""

        def evaluate(cases):
            with self._cond:
                self._pending[key] = cases
                self._run_if_complete()
                while key not in self._results and self.error is None:
                    self._cond.wait()
                if key not in self._results:
                    raise _Abandoned()
                return self._results.pop(key)

        return evaluate

    def leave(self):
        """A seed has stopped searching (or failed): the others no longer wait for it."""
        with self._cond:
            self._active -= 1
            try:
                self._run_if_complete()
            except BaseException:  # recorded in self.error: the caller re-raises it
                pass

    def fail(self, exc):
        with self._cond:
            if self.error is None:
                self.error = exc
            self._cond.notify_all()

    def _run_if_complete(self):
        # Called with the lock held; the caller's thread runs the batch (the others wait).
        if not self._pending or len(self._pending) < self._active or self.error is not None:
            return
        keys = sorted(self._pending)
        parts = [self._pending.pop(k) for k in keys]
        names = list(parts[0])
        if any(list(p) != names for p in parts):  # one controller, one search space
            raise RuntimeError("lock-step tunings asked for different batch keys")
        sizes = [len(np.asarray(p[names[0]])) for p in parts]
        union = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in names}
        scenario, controller, objective, execution = self._args
        try:
            _, costs = evaluate_cases(
                scenario, controller, union, objective, execution=execution, checks=False,
            )  # fmt: skip
        except BaseException as exc:
            self.error = exc
            self._cond.notify_all()
            raise
        ends = np.cumsum(sizes)
        for k, stop, size in zip(keys, ends, sizes, strict=True):
            self._results[k] = costs.iloc[stop - size : stop].reset_index(drop=True)
        self._cond.notify_all()


class _Abandoned(Exception):
    """Raised in a seed's thread when another seed's batch failed (the first error is kept)."""


def tune_lockstep(scenario, controller, budget, seeds, **options):
    """Tune ``controller`` once per optimiser seed, every generation of every seed in one batch.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
        The training scenario (as :func:`wmrctl.analysis.tuning.tune`).
    controller : str
    budget : int
    seeds : sequence of int
        Distinct optimiser seeds (already checked by the caller).
    **options
        Every keyword of :func:`~wmrctl.analysis.tuning.tune` but ``progress``, the same for
        every seed; ``execution`` runs the union batches.

    Returns
    -------
    tuple of wmrctl.analysis.tuning.TuningResult
        In the order of ``seeds``; each the same as ``tune`` with that seed alone.

    Raises
    ------
    ValueError
        For a bad option of ``tune`` (the first seed's error).
    """
    if "progress" in options:
        raise ValueError("progress: not available in lock-step (use execution's progress)")
    seeds = [int(s) for s in seeds]
    from ..engines.execution import DEFAULT_EXECUTION

    objective = options.get("objective")
    if objective is None:
        from .objective import Objective

        objective = Objective()
    execution = options.get("execution") or DEFAULT_EXECUTION
    shared = _Lockstep(scenario, controller, objective, execution, len(seeds))
    results, errors = [None] * len(seeds), [None] * len(seeds)

    def search(i):
        try:
            results[i] = tune(
                scenario, controller, budget, seeds[i], _evaluate=shared.evaluator(i), **options
            )
        except _Abandoned:
            pass
        except BaseException as exc:  # re-raised in the caller's thread below
            errors[i] = exc
            shared.fail(exc)
        finally:
            shared.leave()

    # Each thread in a copy of the caller's context: the executor of `use_executor` is a
    # context variable, which a new thread would not see.
    threads = [
        threading.Thread(
            target=contextvars.copy_context().run,
            args=(search, i),
            name=f"tune-seed-{s}",
            daemon=True,
        )  # fmt: skip
        for i, s in enumerate(seeds)
    ]
    for t in threads:
        t.start()
    for t in threads:
        while t.is_alive():
            t.join(_POLL)
    first = next((e for e in errors if e is not None), shared.error)
    if first is not None:
        raise first
    return tuple(results)
