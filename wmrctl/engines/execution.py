"""The execution layer: run the chunks of a study and gather their results in submission order.

Every parallel computation of wmrctl (the batch engine's chunks of runs, hence ``montecarlo``
and ``tune``, and the one-run-per-controller simulations of ``compare``) goes through one
interface, :meth:`Executor.run`: a list of :class:`Task` objects in, their results out, in the
order the tasks were given, whatever the backend, the number of workers or the order in which
the chunks finish. The output files therefore do not depend on the backend.

Backends
--------
:class:`LocalExecutor` (the default)
    In-process for small work; a process pool of one worker per core when the work is above
    a size threshold (``min_cost``) or when ``workers`` asks for one.
:class:`DaskExecutor`
    A ``distributed.Client``: either a ``LocalCluster`` started on this machine (``"dask"``)
    or an existing scheduler (``"tcp://HOST:PORT"``). Dask is the optional extra
    ``wmrctl[dask]``; :func:`make_executor` says so in one line when it is missing.

A task's arguments are pickled once per task (a chunk carries its scenario and its case arrays
once, not once per run). Workers load the plug-ins of the registered controllers again
(their files by path, :func:`plugin_sources`) before unpickling a task, so that a plug-in's
controller runs in a fresh worker process just as in this one. On a remote cluster the plug-in
files must exist at the same paths on the workers.

Every worker process, of the pool or of Dask, tunes glibc's allocator for the engine's
short-lived arrays at its first task (:func:`wmrctl.engines.batch.prefer_heap_memory`: the
first step of :func:`_execute`), so a chunk costs the same in either; the caller's process is
tuned only when it asks (the command line does).

A Dask worker should run one thread (``dask worker --nworkers CORES --nthreads 1``, as the
``LocalCluster`` here does): the engine's chunks hold the GIL most of the time (NumPy's calls on
arrays of a chunk's ~1,000 runs are short), so the threads of one worker process run its chunks
one at a time, each slower; measured, two chunks in two threads of one process took twice as
long as one alone. :class:`DaskExecutor` warns (:class:`ThreadedWorkersWarning`) when a
scheduler's workers have more threads.

A task that raises is reported as one :class:`ChunkError` line naming the task (its controller
and run numbers), not as a remote traceback. Bad input (a :class:`~wmrctl.scenario.ScenarioError`
and the like) is re-raised as it is. On an interruption (Ctrl-C, SIGTERM raised as an exception
in the main thread) pending tasks are cancelled and the workers this process started are
stopped before the exception propagates. Ctrl-C in a terminal reaches the workers of the pool
or of a ``LocalCluster`` too: they ignore it, and both signals are held while the workers start
(:mod:`wmrctl.engines.interrupts` says why), so the terminal shows the command's one line
whenever the signal comes.

The executor of a ``with use_executor(ex):`` block is the default of every study started in
it (:func:`current_executor`); the command line sets it from ``--scheduler`` and ``--workers``.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import pickle
import sys
import time
import warnings
from dataclasses import dataclass

from . import interrupts

__all__ = [
    "ChunkError",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "SchedulerError",
    "Task",
    "ThreadedWorkersWarning",
    "current_executor",
    "make_executor",
    "plugin_sources",
    "use_executor",
]

#: Name of the environment variable that gives the default ``--scheduler``.
SCHEDULER_ENV = "WMRCTL_SCHEDULER"

DASK_EXTRA = "wmrctl[dask]"


class ChunkError(RuntimeError):
    """A task failed in a worker; the message is one line naming the task and the error."""


class SchedulerError(ValueError):
    """A scheduler that cannot be used: unknown spelling, Dask not installed, unreachable."""


class ThreadedWorkersWarning(UserWarning):
    """The scheduler's workers run several threads each: its chunks share each process's GIL."""


@dataclass(frozen=True)
class Task:
    """One chunk of work: ``fn(*args)`` in a worker.

    Attributes
    ----------
    fn : callable
        A module-level function (pickled by reference).
    args : tuple
        Its arguments, pickled once for the task.
    runs : int
        Number of runs the task simulates (progress counts them).
    label : str
        What the task is, for an error message: ``"fuzzy runs 0-999"``.
    cost : float
        Estimated cost (run-samples); the local backend compares the total with its threshold
        and starts the costliest tasks first.
    """

    fn: object
    args: tuple
    runs: int = 1
    label: str = "task"
    cost: float = 0.0


def plugin_sources():
    """What a fresh process must load before it can unpickle a scenario: the files or modules
    of every registered controller that is not wmrctl's own.

    A scenario holds the section of every registered controller, so all of them are needed;
    their config classes must unpickle under the same module name (a plug-in file keeps its
    name across processes, :func:`wmrctl.registry.load_plugin`)."""
    from ..registry import controllers as registered

    sources = []
    for spec in registered():
        module = spec.config.__module__
        if module.split(".")[0] in ("wmrctl", "__main__"):
            continue  # built-ins register themselves; multiprocessing re-runs __main__
        path = getattr(sys.modules.get(module), "__file__", None)
        # A plain file loaded by load_plugin is not importable by name: load the file again.
        sources.append(path if module.startswith("wmrctl_plugin_") and path else module)
    return tuple(dict.fromkeys(sources))


# ----------------------------------------------------------------------------------------------
# What runs in a worker


def _load_plugins(plugins):
    from ..registry import PluginError, load_plugin

    for target in plugins:
        # The parent loaded these already; should one fail here, the task that needs it fails
        # with the registry's UnknownControllerError (reported with the task's label).
        with contextlib.suppress(PluginError):
            load_plugin(target)


def _user_errors():
    # Bad input keeps its own type and one-line message on every backend.
    from ..core.mujoco_robot import MujocoNotInstalledError
    from ..registry import PluginError, UnknownControllerError
    from ..scenario import ScenarioError

    return (ScenarioError, PluginError, UnknownControllerError, MujocoNotInstalledError)


def _call(fn, args, label):
    """``fn(*args)`` as ``("ok", result)`` or ``("error", exception)``.

    A failure is a value, not a raise, so that Dask does not log a remote traceback for it;
    the caller raises it (:func:`_unwrap`).
    """
    from ..registry import UserCodeError

    try:
        return ("ok", fn(*args))
    except UserCodeError as exc:  # a plug-in's code failed: its own line, with the task's runs
        return ("error", exc.in_task(label))
    except _user_errors() as exc:
        return ("error", exc)
    except Exception as exc:  # noqa: BLE001 - reported as one line naming the task
        return ("error", ChunkError(f"{label} failed: {_one_line(exc)}"))


def _one_line(exc):
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _execute(plugins, fn, payload, label):
    """Run one task in a worker process: load the plug-ins, unpickle the arguments, call."""
    from .batch import prefer_heap_memory

    prefer_heap_memory()  # a worker is the batch's own process; only the speed depends on it
    try:
        _load_plugins(plugins)
        args = pickle.loads(payload)
    except Exception as exc:  # noqa: BLE001
        return ("error", ChunkError(f"{label} failed: {_one_line(exc)}"))
    return _call(fn, args, label)


def _unwrap(outcome):
    kind, value = outcome
    if kind == "error":
        raise value
    return value


def _init_pool_worker(plugins):
    # Interruption is the parent's business: it terminates the pool on Ctrl-C (which a terminal
    # also sends to the workers) or on its own SIGTERM. A forked worker is settled at the fork
    # already (interrupts.forks_settled); this is for the spawn and forkserver start methods.
    interrupts.settle_worker()
    _load_plugins(plugins)


# ----------------------------------------------------------------------------------------------
# Backends


class Executor:
    """Runs a list of tasks and returns their results in the order of the list."""

    #: Name of the backend, for messages and reports.
    name = "executor"

    def run(self, tasks, progress=None, min_cost=0.0):
        """Run ``tasks``; results in submission order.

        Parameters
        ----------
        tasks : sequence of Task
        progress : callable, optional
            Called with ``task.runs`` each time a task finishes (on every backend).
        min_cost : float
            Below this total cost a local backend runs in-process (ignored by Dask: asking
            for a cluster means using it).

        Raises
        ------
        ChunkError
            For a task that failed (one line naming it).
        """
        raise NotImplementedError

    def close(self):
        """Release the workers (a no-op for a backend that starts none between runs)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _ordered(tasks):
    # The costliest first, so that the last tasks to finish are short ones.
    return sorted(range(len(tasks)), key=lambda j: (-tasks[j].cost, j))


class LocalExecutor(Executor):
    """In-process, or a process pool (one worker per core) for work above ``min_cost``.

    Parameters
    ----------
    workers : int, optional
        Worker processes; default: one per core when the work is big enough, else none.
        1 forces in-process.
    start_method : {"fork", "spawn", "forkserver"}, optional
        Of the worker processes (default: multiprocessing's default for the platform).
    """

    name = "local"

    def __init__(self, workers=None, start_method=None):
        self.workers = None if workers is None else max(1, int(workers))
        self.start_method = start_method

    def n_workers(self, tasks, min_cost=0.0):
        """How many processes :meth:`run` would use for ``tasks`` (1: in-process)."""
        if self.workers is None:
            big = sum(t.cost for t in tasks) >= min_cost
            n = (os.cpu_count() or 1) if big else 1
        else:
            n = self.workers
        return max(1, min(n, len(tasks)))

    def run(self, tasks, progress=None, min_cost=0.0):
        tasks = list(tasks)
        n = self.n_workers(tasks, min_cost)
        if n == 1:
            results = []
            for t in tasks:
                results.append(_unwrap(_call(t.fn, t.args, t.label)))
                if progress is not None:
                    progress(t.runs)
            return results
        return self._run_pool(tasks, n, progress)

    def _run_pool(self, tasks, n, progress):
        # Forked workers (the first ones and any replacement) take their signal settings at
        # the fork, so that the pool's terminate is never lost on a worker just forked.
        with interrupts.forks_settled():
            return self._run_pool_settled(tasks, n, progress)

    def _run_pool_settled(self, tasks, n, progress):
        import multiprocessing

        ctx = multiprocessing.get_context(self.start_method)
        plugins = plugin_sources()
        pool = None
        try:
            # A Ctrl-C inside Pool() would leave a worker, and us waiting for it: held until the
            # pool is whole, the signal then raises here, where the pool is terminated.
            with interrupts.held():
                pool = ctx.Pool(n, initializer=_init_pool_worker, initargs=(plugins,))
            pending = {
                j: pool.apply_async(
                    _execute, (plugins, tasks[j].fn, pickle.dumps(tasks[j].args), tasks[j].label)
                )
                for j in _ordered(tasks)
            }
            waiting = set(pending)
            while waiting:
                done = [j for j in waiting if pending[j].ready()]
                for j in done:
                    waiting.discard(j)
                    if progress is not None:
                        progress(tasks[j].runs)
                if not done:
                    time.sleep(0.02)
            results = [_unwrap(pending[j].get()) for j in range(len(tasks))]
            pool.close()
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM) or a task failed: stop the others at once.
            if pool is not None:
                pool.terminate()
            raise
        finally:
            if pool is not None:
                pool.join()
        return results


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: a ``LocalCluster`` of process workers, or a scheduler's address.

    The cluster (or the connection) is made on the first :meth:`run` and released by
    :meth:`close`, so that an executor that is never used costs nothing.

    Parameters
    ----------
    address : str, optional
        ``"tcp://HOST:PORT"`` of a running scheduler; None starts a ``LocalCluster``.
    workers : int, optional
        Workers of the ``LocalCluster`` (default: one per core); ignored with an address.
    """

    name = "dask"

    def __init__(self, address=None, workers=None):
        _import_distributed()
        self.address = address
        self.workers = None if workers is None else max(1, int(workers))
        self.client = None
        self.cluster = None
        self._threads_checked = False

    def _connect(self):
        if self.client is not None:
            return self.client
        import distributed

        try:
            if self.address is None:
                with interrupts.held(spawns=True):
                    self._start_local_cluster(distributed)
            else:
                self.client = distributed.Client(self.address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            self.close()
            where = self.address or "a LocalCluster"
            raise SchedulerError(f"--scheduler: cannot connect to {where}: {exc}") from None
        return self.client

    def _start_local_cluster(self, distributed):
        import logging

        self.cluster = distributed.LocalCluster(
            n_workers=self.workers or (os.cpu_count() or 1),
            threads_per_worker=1,  # the engine is NumPy-bound: one run stream per core
            processes=True,
            dashboard_address=":0",
            # The workers' own log lines (a heartbeat that fails while the cluster
            # shuts down after Ctrl-C) are not the user's business: errors reach the
            # caller as ChunkError / SchedulerError lines.
            silence_logs=logging.CRITICAL,
            # Ctrl-C reaches the workers too; the command alone handles it.
            preload=[interrupts.PRELOAD],
        )
        self.client = distributed.Client(self.cluster)

    def run(self, tasks, progress=None, min_cost=0.0):
        tasks = list(tasks)
        client = self._connect()
        if not self._threads_checked:
            self._threads_checked = True
            _check_threads(client.nthreads(), self.address)
        plugins = plugin_sources()
        futures = [None] * len(tasks)
        for rank, j in enumerate(_ordered(tasks)):
            t = tasks[j]
            # pure=False: two equal tasks are still two runs to count; the priority keeps the
            # costliest first, as the local pool does.
            futures[j] = client.submit(
                _execute, plugins, t.fn, pickle.dumps(t.args), t.label,
                pure=False, priority=len(tasks) - rank,
            )  # fmt: skip
        try:
            # Polling, not a blocking wait: a signal may be delivered to one of Dask's threads,
            # and only a main thread that wakes up regularly runs the Ctrl-C / SIGTERM handler.
            waiting = set(range(len(futures)))
            while waiting:
                done = [j for j in sorted(waiting) if futures[j].done()]
                for j in done:
                    waiting.discard(j)
                    if progress is not None:
                        progress(tasks[j].runs)
                if any(futures[j].status == "error" for j in done):
                    break  # a worker-side failure outside _execute (e.g. too many crashes)
                if not done:
                    time.sleep(0.05)
            outcomes = []
            for j, future in enumerate(futures):
                try:
                    outcomes.append(future.result())
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after the retries
                    raise ChunkError(
                        f"{tasks[j].label} failed on the cluster: {_one_line(exc)}"
                    ) from None
        except BaseException:
            client.cancel(futures, force=True)
            raise
        return [_unwrap(o) for o in outcomes]

    def close(self):
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close()
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close()
        self.client = self.cluster = None


def _check_threads(nthreads, address):
    """Warn when workers run several threads (``nthreads``: worker address -> threads)."""
    threaded = sorted(n for n in nthreads.values() if n > 1)
    if threaded:
        lo, hi = threaded[0], threaded[-1]
        warnings.warn(
            f"--scheduler {address or 'dask'}: {len(threaded)} of {len(nthreads)} Dask workers "
            f"run {lo if lo == hi else f'{lo}-{hi}'} threads each; wmrctl's chunks hold the "
            "GIL, so each worker process runs them one at a time (start the workers with "
            "--nworkers <cores> --nthreads 1)",
            ThreadedWorkersWarning,
            stacklevel=3,
        )


def _import_distributed():
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise SchedulerError(
            f"--scheduler dask: Dask is not installed; install the optional extra "
            f"{DASK_EXTRA} (pip install '{DASK_EXTRA}')"
        ) from None


def make_executor(scheduler=None, workers=None, start_method=None):
    """The executor of a ``--scheduler`` value.

    Parameters
    ----------
    scheduler : str, optional
        ``"local"`` (default), ``"dask"`` (a ``LocalCluster`` here) or ``"tcp://HOST:PORT"``
        (an existing Dask scheduler). None: ``$WMRCTL_SCHEDULER``, else local.
    workers : int, optional
        Worker processes of the local cases.

    Raises
    ------
    SchedulerError
        For another spelling, or ``dask``/``tcp://`` without Dask installed.
    """
    if scheduler is None:
        scheduler = os.environ.get(SCHEDULER_ENV) or "local"
    text = str(scheduler).strip()
    if text == "local":
        return LocalExecutor(workers, start_method)
    if text == "dask":
        return DaskExecutor(None, workers)
    if text.startswith("tcp://") and len(text) > len("tcp://"):
        return DaskExecutor(text, workers)
    raise SchedulerError(f"--scheduler: expected local, dask or tcp://HOST:PORT, got {text!r}")


_CURRENT = contextvars.ContextVar("wmrctl_executor", default=None)


def current_executor(workers=None, start_method=None):
    """The executor of the innermost :func:`use_executor` block, else a :class:`LocalExecutor`
    of ``workers`` processes (the block's executor was made with its own ``workers``)."""
    ex = _CURRENT.get()
    return ex if ex is not None else LocalExecutor(workers, start_method)


@contextlib.contextmanager
def use_executor(executor):
    """Make ``executor`` the default of the studies run in the block; close it on the way out."""
    token = _CURRENT.set(executor)
    try:
        yield executor
    finally:
        _CURRENT.reset(token)
        executor.close()
