"""Worker processes run their BLAS on one thread (wmrctl.engines.blas).

One OpenBLAS thread per core in each of one worker per core oversubscribes the cores: two v2
bench tuning tasks on the local pool took 1.4-1.9x as long (benchmarks/bench_blas.py). The
parent here runs two BLAS threads, so that a worker that kept its parent's setting (forked) or
the environment's (spawned) would show two, whatever the machine's core count.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.linalg
from threadpoolctl import threadpool_info, threadpool_limits

from wmrctl.engines import blas
from wmrctl.engines.execution import LocalExecutor, Task


def _blas_threads(_):
    """Each BLAS library's threads in the process that runs this, and its result on a DARE."""
    A, B = np.array([[1.0, 0.01], [0.0, 1.0]]), np.array([[0.0], [0.01]])
    P = scipy.linalg.solve_discrete_are(A, B, np.eye(2), np.eye(1))
    threads = sorted(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")
    return os.getpid(), threads, P.tobytes()


def _run_on_pool(start_method):
    tasks = [Task(_blas_threads, (k,), label=f"task {k}") for k in range(2)]
    return LocalExecutor(workers=2, start_method=start_method).run(tasks)


def test_forked_workers_run_one_blas_thread_though_their_parent_runs_two():
    with threadpool_limits(limits=2, user_api="blas"):
        here = _blas_threads(None)
        assert set(here[1]) == {2}  # the parent's own setting, which a fork copies
        out = _run_on_pool("fork")
    assert {pid for pid, _, _ in out} != {os.getpid()}  # the tasks ran in workers
    for _, threads, _ in out:
        assert threads and set(threads) == {1}
    # The thread count does not change the arithmetic of a small LAPACK call.
    assert {p for _, _, p in out} == {here[2]}


def test_spawned_workers_run_one_blas_thread_though_the_environment_says_two(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")  # what a spawned worker would start with
    out = _run_on_pool("spawn")
    for _, threads, _ in out:
        # NumPy's and SciPy's libraries both: SciPy's is loaded with scipy.linalg, which the
        # worker had not imported when it set its threads.
        assert len(threads) >= 1 and set(threads) == {1}


@pytest.mark.parametrize("calls", [1, 3])
def test_the_setting_is_made_once_per_process(monkeypatch, calls):
    made = []
    import threadpoolctl

    monkeypatch.setattr(threadpoolctl, "threadpool_limits", lambda **k: made.append(k))
    monkeypatch.setattr(blas, "_SET_IN", None)
    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        monkeypatch.setenv(name, "4")  # restored after the test: the call sets them to 1
    for _ in range(calls):
        blas.single_threaded_blas()
    assert made == [{"limits": 1, "user_api": "blas"}]
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
