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
    solves) two workers each slowed down 3.5-15 times on two cores, measured
    (``benchmarks/bench_blas.py``), while one process alone ran as fast with one thread as with
    two. Dask's nanny sets ``OPENBLAS_NUM_THREADS=1`` before it starts a worker
    (``distributed.nanny.pre-spawn-environ``), which is why the full bench ran faster on Dask
    than on the local pool; an environment variable cannot do it for a forked worker, whose
    parent loaded OpenBLAS already, so this sets the running libraries (threadpoolctl). A BLAS
    call's arithmetic does not depend on its thread count on these sizes: the full bench's
    files are byte-identical either way (``reports/benchmarks.md``).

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
