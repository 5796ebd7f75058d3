"""The worker processes' BLAS setting: one BLAS thread per process, as Dask's nanny sets.

A leaf of the engines: the execution layer (:mod:`wmrctl.engines.execution`) calls it in every
worker process at its first task, beside the allocator setting (:mod:`wmrctl.engines.memory`).
"""

from __future__ import annotations

import os

#: The process that set its BLAS threads: a forked child inherits the flag, not the setting
#: its parent may have changed since.
_SET_IN = None


def single_threaded_blas():
    """Limit this process's BLAS and LAPACK libraries (NumPy's and SciPy's) to one thread each.

    OpenBLAS starts one thread per core in every process. A process pool of one worker per core
    then runs cores × cores BLAS threads, and OpenBLAS's threads spin while they wait, so on the
    engine's small matrices (``solve_discrete_are`` on 5 × 5 and 9 × 9 models, batched 9 × 9
    solves) two processes at once each ran 4-13 times slower on two cores, and two of the v2
    bench's tuning tasks on the pool 1.3-1.9 times (``benchmarks/bench_blas.py``), while one
    process alone ran as fast with one thread as with two. The full v2 bench went from 31.4 to
    20.1 min on the local pool (docs/bench.md, "Where the time goes"). Dask's nanny sets
    ``OPENBLAS_NUM_THREADS=1`` before it starts a worker (``distributed.nanny.pre-spawn-environ``);
    an environment variable cannot do it for a forked worker, whose parent loaded OpenBLAS
    already, so this sets the running libraries (threadpoolctl). The thread count does not
    change the arithmetic of these calls: the full bench's 212 files are byte-identical either
    way (``reports/benchmarks.md``, section "bench-v2-full").

    A global setting of the process that calls it: the execution layer calls it in its worker
    processes only (the caller's process keeps its own setting). Once per process.
    """
    global _SET_IN
    if _SET_IN == os.getpid():
        return
    _SET_IN = os.getpid()
    # threadpoolctl sets the libraries loaded so far: SciPy's OpenBLAS (a copy of its own, not
    # NumPy's) is loaded with scipy.linalg, which a spawned worker may not have imported yet.
    # The variables are for any BLAS loaded later.
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    for name in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ[name] = "1"
    threadpool_limits(limits=1, user_api="blas")
