"""One set of execution options: ``wmrctl.engines.execution.Execution``."""

from __future__ import annotations

import argparse
import dataclasses
import inspect

import pandas as pd
import pytest

from wmrctl.analysis.montecarlo import run_study
from wmrctl.analysis.sweep import run_sweep
from wmrctl.analysis.tuning import evaluate_cases, tune
from wmrctl.bench.procedure import run_bench
from wmrctl.cli import common
from wmrctl.engines.batch import run_batches
from wmrctl.engines.execution import DEFAULT_CHUNK_SIZE, Execution
from wmrctl.scenario import with_overrides

OLD_KEYWORDS = ("workers", "chunk_size", "progress", "tune_memory", "executor", "prepare")


def test_the_defaults_are_the_old_keywords_defaults():
    """``Execution()`` is what a call without execution keywords got: the current executor (or
    the local one's own choice of workers), chunks of 1000 runs, no progress callback, this
    process's allocator left alone."""
    options = Execution()
    assert (options.workers, options.chunk_size, options.progress) == (None, 1000, None)
    assert (options.tune_memory, options.executor) == (False, None)
    assert DEFAULT_CHUNK_SIZE == 1000


def test_it_is_frozen_and_with_progress_returns_a_new_one():
    """The options are a value: frozen, and a progress bar is added to a copy."""
    options = Execution(workers=2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.workers = 3
    seen = []
    with_bar = options.with_progress(seen.append)
    assert with_bar.progress == seen.append and options.progress is None
    assert with_bar.workers == 2


@pytest.mark.parametrize("fn", [run_batches, run_study, run_sweep, evaluate_cases, tune, run_bench])
def test_the_batch_computations_take_one_execution_object(fn):
    """The six signatures that repeated ``workers, chunk_size, progress, tune_memory``
    (and ``executor``) take ``execution`` instead (the tuning keeps its own
    ``progress(run_samples, best)``, a study's callback, not the batch's)."""
    names = set(inspect.signature(fn).parameters)
    assert "execution" in names
    kept = {"progress"} if fn is tune else set()
    assert names & set(OLD_KEYWORDS) == kept


def test_the_command_line_builds_it_once_from_its_options():
    """``--workers 2`` gives ``Execution(workers=2, tune_memory=True)`` (a command is the whole
    process); a bad value is the one-line error of ``--workers``."""
    assert common.execution(argparse.Namespace(workers="2")) == Execution(2, tune_memory=True)
    assert common.execution(argparse.Namespace(workers=None)).workers is None
    with pytest.raises(common.CommandError, match="--workers"):
        common.execution(argparse.Namespace(workers="0"))


def test_the_results_do_not_depend_on_the_options(paper):
    """Chunks of 2 runs, a progress callback and the allocator setting give the same frames,
    bit for bit (the same code on the same inputs), as the defaults; the callback counts every
    run-sample."""
    sc = with_overrides(paper, {"simulation.duration": 0.5})
    cases = {"backstepping.kx": [0.5, 1.0, 2.0, 3.0, 4.0]}
    seen = []
    options = Execution(workers=1, chunk_size=2, progress=seen.append, tune_memory=True)
    split = run_batches(sc, ["backstepping"], cases, execution=options)["backstepping"]
    whole = run_batches(sc, ["backstepping"], cases)["backstepping"]
    pd.testing.assert_frame_equal(split.frame(), whole.frame())
    assert sum(seen) == 5 * sc.n_samples
