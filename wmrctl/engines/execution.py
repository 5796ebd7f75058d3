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
    a size threshold (``min_cost``) or when ``workers`` asks for one. The pool (``_Pool``) knows
    which task each worker runs: a worker that dies (killed, crashed, ended by a plug-in's
    ``os._exit``) is replaced and its task runs once more; a task that loses its worker twice
    is a :class:`WorkerLostError` naming it.
:class:`DaskExecutor`
    A ``distributed.Client``: either a ``LocalCluster`` started on this machine (``"dask"``)
    or an existing scheduler (``"tcp://HOST:PORT"``, checked by :func:`parse_address` before
    any connection; the scheduler must answer as one within :data:`CONNECT_TIMEOUT` seconds).
    Dask is the optional extra ``wmrctl[dask]``; :func:`make_executor` says so in one line when
    it is missing.

A task's arguments are pickled once per task (a chunk carries its scenario and its case arrays
once, not once per run). Workers load the plug-ins of the registered controllers again
(their files by path, :func:`plugin_sources`) before unpickling a task, so that a plug-in's
controller runs in a fresh worker process just as in this one. On a remote cluster the plug-in
files must exist at the same paths on the workers.

Every worker process, of the pool or of Dask, tunes glibc's allocator for the engine's
short-lived arrays at its first task (:func:`wmrctl.engines.memory.prefer_heap_memory`: the
first step of ``_execute``), so a chunk costs the same in either; the caller's process is
tuned only when it asks (the command line does). Every worker process also runs its BLAS on
one thread (:func:`wmrctl.engines.blas.single_threaded_blas`), as Dask's nanny sets for its
workers: one OpenBLAS thread per core in each of one worker per core oversubscribes the cores.

A Dask worker should run one thread (``dask worker --nworkers CORES --nthreads 1``, as the
``LocalCluster`` here does): the engine's chunks hold the GIL most of the time (NumPy's calls on
arrays of a chunk's ~1,000 runs are short), so the threads of one worker process run its chunks
one at a time, each slower; measured, two chunks in two threads of one process took twice as
long as one alone. :class:`DaskExecutor` warns (:class:`ThreadedWorkersWarning`) when a
scheduler's workers have more threads.

A task that raises (``SystemExit`` included: user code cannot end a worker that way) is
reported as one :class:`ChunkError` line naming the task (its controller and run numbers), not
as a remote traceback. Bad input (a :class:`~wmrctl.scenario.ScenarioError` and the like) is
re-raised as it is. The failure raised is the first in submission order, on every backend (as
in-process, where the tasks after it do not run): once a task has failed, the pool and Dask wait
for the tasks before it only, and stop or cancel the later ones at once. On an interruption
(Ctrl-C, SIGTERM raised as an exception in the main thread) pending tasks are cancelled and
the workers this process started are stopped before the exception propagates. Ctrl-C in a
terminal reaches the workers of the pool or of a ``LocalCluster`` too: they ignore it, and both
signals are held while the workers start (:mod:`wmrctl.engines.interrupts` says why), so the
terminal shows the command's one line whenever the signal comes.

The executor of a ``with use_executor(ex):`` block is the default of every study started in
it (:func:`current_executor`); the command line sets it from ``--scheduler`` and ``--workers``.

How a batch or a study runs (where, in chunks of how many runs, with which progress callback,
whether this process tunes its allocator) is one :class:`Execution` object, given to every
batch computation (``run_batches``, ``run_study``, ``run_sweep``, the tuning, the bench) and
built once by the command line from its options; none of these options changes a number.
"""

from __future__ import annotations

import collections
import contextlib
import contextvars
import dataclasses
import os
import pickle
import re
import signal
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass

from . import interrupts
from .blas import single_threaded_blas
from .memory import prefer_heap_memory

__all__ = [
    "DEFAULT_EXECUTION",
    "ChunkError",
    "DaskExecutor",
    "Execution",
    "Executor",
    "LocalExecutor",
    "SchedulerError",
    "Task",
    "ThreadedWorkersWarning",
    "WorkerLostError",
    "current_executor",
    "make_executor",
    "parse_address",
    "plugin_sources",
    "use_executor",
]

#: Name of the environment variable that gives the default ``--scheduler``.
SCHEDULER_ENV = "WMRCTL_SCHEDULER"

DASK_EXTRA = "wmrctl[dask]"


class ChunkError(RuntimeError):
    """A task failed in a worker; the message is one line naming the task and the error."""


class WorkerLostError(ChunkError):
    """A task's worker process died (killed, crashed, or ended by user code) and did not come
    back: one line naming the task and how its worker ended."""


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
    prefer_heap_memory()  # a worker is the batch's own process; only the speed depends on it
    single_threaded_blas()  # one BLAS thread per worker process: cores x cores would spin
    try:
        _load_plugins(plugins)
        args = pickle.loads(payload)
    except Exception as exc:  # noqa: BLE001
        return ("error", ChunkError(f"{label} failed: {_one_line(exc)}"))
    try:
        return _call(fn, args, label)
    except (SystemExit, KeyboardInterrupt) as exc:
        # User code that tries to end the worker (sys.exit in a law): a failure of the task,
        # not a worker that vanishes (workers ignore Ctrl-C: this one is raised by code too).
        return ("error", ChunkError(f"{label} failed: {_one_line(exc)} raised by the task"))


def _unwrap(outcome):
    kind, value = outcome
    if kind == "error":
        raise value
    return value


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
            For the first task, in submission order, that failed (one line naming it); the
            tasks after it are stopped as soon as it has failed.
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
        """Run ``tasks``; results in submission order (as :meth:`Executor.run`)."""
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
        # the fork, so that a terminate is never lost on a worker just forked.
        with interrupts.forks_settled():
            return _Pool(self.start_method, n).run(tasks, progress)


#: How long a worker asked to stop may take before it is killed (seconds).
STOP_GRACE = 5.0


class _Worker:
    """One worker process of :class:`_Pool` and its end of their pipe."""

    def __init__(self, ctx, plugins):
        mine, theirs = ctx.Pipe()
        self.process = ctx.Process(
            target=_pool_worker, args=(theirs, plugins, os.getpid()), daemon=True
        )
        self.process.start()
        # Closed here at once, before another worker is forked: the worker then holds the only
        # copy of its end, so a worker that dies half-way through a reply is an EOF, not a wait.
        theirs.close()
        self.conn = mine
        self.task = None  # the index of the task it runs

    def death(self):
        """How the process ended, for a message: ``"killed by SIGKILL"``, ``"exit code 0"``."""
        self.process.join(STOP_GRACE)
        code = self.process.exitcode
        if code is None:
            return "unresponsive"
        if code < 0:
            with contextlib.suppress(ValueError):
                return f"killed by {signal.Signals(-code).name}"
            return f"killed by signal {-code}"
        return f"exit code {code}"


class _Pool:
    """Worker processes that each run one task at a time, sent over their own pipe.

    Not ``multiprocessing.Pool``: a Pool replaces a worker that died and loses its task, so the
    study waits for it forever, and its ``terminate`` can then hang on SIGTERM. Here the parent
    knows which task each worker runs and waits on the workers' pipes *and* their process
    sentinels in its main thread: a worker that dies (killed, a segfault, the out-of-memory
    killer, a plug-in's ``os._exit``) is seen at once; its task runs once more on a fresh worker,
    and a task that loses its worker twice is a :class:`WorkerLostError` naming it. The parent
    starts no thread, so Ctrl-C and SIGTERM always raise in its wait, and every worker is then
    stopped (SIGTERM, SIGKILL after :data:`STOP_GRACE` seconds) before the exception goes on.
    """

    def __init__(self, start_method, n):
        import multiprocessing

        self.ctx = multiprocessing.get_context(start_method)
        self.n = n
        self.workers = []

    def _start(self, plugins):
        # A signal while a worker is being started is handled once it is started and listed,
        # so that the clean-up knows every process there is.
        with interrupts.held():
            self.workers.append(_Worker(self.ctx, plugins))

    def run(self, tasks, progress):
        from multiprocessing.connection import wait

        plugins = plugin_sources()
        queue = collections.deque(_ordered(tasks))
        outcomes = {}
        lost = {}  # task index -> how its workers ended
        pending = set(range(len(tasks)))  # the tasks whose outcome the run still needs
        failed = len(tasks)  # the first task, in submission order, known to have failed
        try:
            for _ in range(self.n):
                self._start(plugins)
            while pending:
                while queue and len(self.workers) < self.n:
                    self._start(plugins)  # after a failure stopped the workers of later tasks
                for w in self.workers:
                    if w.task is None and queue:
                        w.task = j = queue.popleft()
                        t = tasks[j]
                        # A worker that just died cannot take it: its sentinel says so below.
                        with contextlib.suppress(OSError):
                            w.conn.send((t.fn, pickle.dumps(t.args), t.label))
                busy = [w.conn for w in self.workers if w.task is not None]
                ready = set(wait(busy + [w.process.sentinel for w in self.workers], 0.5))
                first_failure = failed
                for w in list(self.workers):
                    if w.conn not in ready and w.process.sentinel not in ready:
                        continue
                    j = w.task
                    reply = self._receive(w, tasks)
                    if reply is not None:
                        outcomes[j] = reply
                        if progress is not None:
                            progress(tasks[j].runs)
                        w.task = None
                    elif not w.process.is_alive() or w.process.sentinel in ready:
                        self._replace(w, tasks, queue, outcomes, lost, plugins)
                    if j is None or j not in outcomes:
                        continue
                    pending.discard(j)
                    if outcomes[j][0] == "error":
                        failed = min(failed, j)
                if failed < first_failure:  # after the pass: it reads every worker ready
                    queue, pending = self._cut(failed, queue, pending)
            self._stop(polite=True)
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM): stop every worker, whatever it is doing.
            with interrupts.held():
                self._stop(polite=False)
            raise
        if failed < len(tasks):
            raise outcomes[failed][1]
        return [outcomes[j][1] for j in range(len(tasks))]

    def _cut(self, failed, queue, pending):
        """After task ``failed`` failed: drop the later tasks, queued or running.

        The run raises the first failure in submission order (the one an in-process run
        raises), so it still waits for the earlier tasks; a later one cannot change the
        outcome, and its worker is stopped now rather than run to the end.
        """
        later = [w for w in self.workers if w.task is not None and w.task > failed]
        self._stop(polite=False, workers=later)
        queue = collections.deque(j for j in queue if j < failed)
        return queue, {j for j in pending if j < failed}

    @staticmethod
    def _receive(w, tasks):
        """The worker's reply to its task, or None: no reply yet, or it died while replying."""
        if w.task is None:
            return None
        try:
            return w.conn.recv() if w.conn.poll() else None
        except (EOFError, OSError):
            return None
        except Exception as exc:  # noqa: BLE001 - a reply that does not unpickle here
            label = tasks[w.task].label
            return ("error", ChunkError(f"{label} failed: its result: {_one_line(exc)}"))

    def _replace(self, w, tasks, queue, outcomes, lost, plugins):
        """Take a dead worker out; run its task again once, else record it as lost."""
        how = w.death()
        w.conn.close()
        self.workers.remove(w)
        j = w.task
        if j is not None:
            lost.setdefault(j, []).append(how)
            if len(lost[j]) < 2:
                queue.appendleft(j)  # once more, first, on a fresh worker
            else:
                outcomes[j] = ("error", WorkerLostError(
                    f"{tasks[j].label}: its worker process died twice "
                    f"({lost[j][0]}, then {lost[j][1]}); a law that ends its process "
                    "(os._exit, a crash) or the out-of-memory killer does this"
                ))  # fmt: skip
        if queue and len(self.workers) < self.n:
            self._start(plugins)

    def _stop(self, polite, workers=None):
        """Stop ``workers`` (default: every one): asked (``polite``) or terminated, killed
        after :data:`STOP_GRACE` seconds; they leave :attr:`workers`."""
        workers = list(self.workers if workers is None else workers)
        self.workers = [w for w in self.workers if w not in workers]
        for w in workers:
            with contextlib.suppress(OSError, ValueError):
                if polite:
                    w.conn.send(None)
                else:
                    w.process.terminate()
        deadline = time.monotonic() + STOP_GRACE
        for w in workers:
            w.process.join(max(0.0, deadline - time.monotonic()))
        for w in workers:
            if w.process.is_alive():
                w.process.kill()  # it ignored SIGTERM (a plug-in's handler) or hangs
                w.process.join(STOP_GRACE)
            w.conn.close()


def _pool_worker(conn, plugins, parent):
    """A :class:`_Pool` worker: run the tasks that come over ``conn`` until told to stop."""
    # Interruption is the parent's business: it stops its workers on Ctrl-C (which a terminal
    # also sends to the workers) or on its own SIGTERM. A forked worker is settled at the fork
    # already (interrupts.forks_settled); this is for the spawn and forkserver start methods.
    interrupts.settle_worker()
    _load_plugins(plugins)
    try:
        while True:
            # Waking up now and then: a parent killed outright (SIGKILL) sends no message, and
            # its end of the pipe may live on in the other workers it forked.
            while not conn.poll(1.0):
                if os.getppid() != parent:
                    return
            message = conn.recv()
            if message is None:
                return
            fn, payload, label = message
            outcome = _execute(plugins, fn, payload, label)
            try:
                conn.send(outcome)
            except Exception as exc:  # noqa: BLE001 - e.g. a result that does not pickle
                conn.send(("error", ChunkError(f"{label} failed: {_one_line(exc)}")))
    except (EOFError, OSError):
        return  # the parent is gone
    finally:
        # Not Python's normal exit, which would wait for any non-daemon thread a plug-in left
        # running; the results are sent already.
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(0)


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

    def __init__(self, address=None, workers=None, option="--scheduler"):
        _import_distributed()
        self.address = None if address is None else parse_address(address, option)
        self.option = option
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
                # The client's own timeout bounds the TCP connection only, not the exchange
                # that follows: asked first, a silent server or another protocol is one line.
                _check_scheduler(self.address, self.option)
                self.client = distributed.Client(self.address, timeout=f"{CONNECT_TIMEOUT}s")
        except (OSError, TimeoutError) as exc:
            self.close()
            where = self.address or "a LocalCluster"
            raise SchedulerError(f"{self.option}: cannot connect to {where}: {exc}") from None
        except SchedulerError:
            self.close()
            raise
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
        """Run ``tasks``; results in submission order (as :meth:`Executor.run`)."""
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
            outcomes = {}
            failed = len(tasks)  # the first task, in submission order, known to have failed
            while waiting:
                done = [j for j in sorted(waiting) if futures[j].done()]
                for j in done:
                    waiting.discard(j)
                    outcomes[j] = _dask_outcome(futures[j], tasks[j].label)
                    if progress is not None:
                        progress(tasks[j].runs)
                    if outcomes[j][0] == "error" and j < failed:
                        # The first failure in submission order is raised, as in-process: the
                        # earlier tasks still run, the later ones are cancelled now.
                        failed = j
                        later = [futures[k] for k in waiting if k > failed]
                        if later:
                            client.cancel(later, force=True)
                        waiting = {k for k in waiting if k < failed}
                if not done:
                    time.sleep(0.05)
            if failed < len(tasks):
                raise outcomes[failed][1]
        except BaseException:
            client.cancel(futures, force=True)
            raise
        return [outcomes[j][1] for j in range(len(tasks))]

    def close(self):
        """Close the client, and the cluster if this executor started it."""
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close()
        with contextlib.suppress(Exception):
            if self.cluster is not None:
                self.cluster.close()
        self.client = self.cluster = None


def _dask_outcome(future, label):
    """A finished future's ``("ok", result)`` or ``("error", exception)``, as ``_execute``'s."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after the retries
        # KilledWorker: the chunk's workers died, as many times as Dask allows.
        lost = type(exc).__name__ == "KilledWorker"
        return ("error", (WorkerLostError if lost else ChunkError)(
            f"{label} failed on the cluster: {_one_line(exc)}"
        ))  # fmt: skip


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


#: Seconds allowed to reach a ``tcp://`` scheduler and hear it answer as one.
CONNECT_TIMEOUT = 10.0

_ADDRESS = re.compile(r"tcp://(?P<host>\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):(?P<port>[^:/]*)")


def parse_address(text, option="--scheduler"):
    """``text`` as a ``tcp://HOST:PORT`` address, checked before any connection is tried.

    Raises
    ------
    SchedulerError
        One line naming ``option`` (the option or the environment variable) and the value:
        no port, a port that is not a number in 1-65535, anything after the port.
    """
    text = str(text).strip()
    match = _ADDRESS.fullmatch(text)
    port = match["port"] if match else ""
    if not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise SchedulerError(
            f"{option}: expected tcp://HOST:PORT with PORT a number in 1-65535, got {text!r}"
        )
    return text


def _check_scheduler(address, option):
    """Connect to ``address``, shake hands and ask who it is, all within
    :data:`CONNECT_TIMEOUT` seconds: a server that says nothing, speaks another protocol
    (whose bytes Dask would read as a frame length of exabytes) or is a Dask worker is one line
    naming the address."""
    import asyncio

    from distributed.comm import connect

    async def identity():
        comm = await connect(address, timeout=CONNECT_TIMEOUT)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()  # not close(), which may wait on a peer that reads nothing

    async def bounded():
        return await asyncio.wait_for(identity(), CONNECT_TIMEOUT)

    try:
        reply = asyncio.run(bounded())
    except TimeoutError:
        raise SchedulerError(
            f"{option}: {address} did not answer as a Dask scheduler within {CONNECT_TIMEOUT:g} s"
        ) from None
    except OSError as exc:
        raise SchedulerError(f"{option}: cannot connect to {address}: {_one_line(exc)}") from None
    except Exception as exc:  # noqa: BLE001 - whatever a foreign protocol makes Dask raise
        raise SchedulerError(
            f"{option}: {address} is not a Dask scheduler (its answer is not Dask's "
            f"protocol: {type(exc).__name__})"
        ) from None
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise SchedulerError(
            f"{option}: {address} is not a Dask scheduler (it says it is {kind or 'unknown'})"
        )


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
    option = "--scheduler"
    if scheduler is None:
        scheduler = os.environ.get(SCHEDULER_ENV) or "local"
        option = SCHEDULER_ENV
    text = str(scheduler).strip()
    if text == "local":
        return LocalExecutor(workers, start_method)
    if text == "dask":
        return DaskExecutor(None, workers)
    if text.startswith("tcp://"):
        # A malformed address is the user's first mistake to hear of, Dask installed or not.
        parse_address(text, option)
        return DaskExecutor(text, workers, option)  # and checked against the server there
    raise SchedulerError(f"{option}: expected local, dask or tcp://HOST:PORT, got {text!r}")


_CURRENT = contextvars.ContextVar("wmrctl_executor", default=None)


def current_executor(workers=None, start_method=None):
    """The executor of the innermost :func:`use_executor` block, else a :class:`LocalExecutor`
    of ``workers`` processes (the block's executor was made with its own ``workers``)."""
    ex = _CURRENT.get()
    return ex if ex is not None else LocalExecutor(workers, start_method)


@contextlib.contextmanager
def use_executor(executor):
    """Make ``executor`` the default of the studies run in the block; close it on the way out.

    Parameters
    ----------
    executor : Executor
        The backend of the block's batch computations.

    Yields
    ------
    Executor
        ``executor`` itself.
    """
    token = _CURRENT.set(executor)
    try:
        yield executor
    finally:
        _CURRENT.reset(token)
        executor.close()


#: Runs stepped together in a batch's chunk (a task of the execution layer): NumPy's per-call
#: overhead is spread over enough runs while a step's temporaries stay in cache.
DEFAULT_CHUNK_SIZE = 1000


@dataclass(frozen=True)
class Execution:
    """How a batch computation runs; no option changes a result, only where and how fast.

    Parameters
    ----------
    workers : int, optional
        Local worker processes when there is neither an ``executor`` nor a current one
        (:func:`use_executor`, which has its own): by default one per core for batches above
        two million run-samples, in-process below; 1 forces in-process.
    chunk_size : int
        Runs stepped together, one task each (default :data:`DEFAULT_CHUNK_SIZE`).
    progress : callable, optional
        Called with the number of run-samples (runs × samples) of each chunk that finishes,
        on every backend (for a progress bar).
    tune_memory : bool
        Also tune glibc's allocator in this process
        (:func:`wmrctl.engines.memory.prefer_heap_memory`; chunks may run in-process). It is a
        setting of the whole process, so it is off by default; worker processes always do it.
        The command line turns it on: it is the whole process.
    executor : Executor, optional
        Where the chunks run; default :func:`current_executor` of ``workers``.
    prepare : callable, optional
        Called with the number of runs validated, as a batch's cases are validated (every
        :data:`wmrctl.engines.batch.PREPARE_STEP` runs; in all ``n_runs``), before any run is
        stepped: for a progress bar of that phase (about half a millisecond per run, serial in
        the caller: minutes for a million runs).

    Examples
    --------
    >>> from wmrctl.engines.execution import Execution
    >>> Execution(workers=1).chunk_size
    1000
    """

    workers: int | None = None
    chunk_size: int = DEFAULT_CHUNK_SIZE
    progress: Callable | None = None
    tune_memory: bool = False
    executor: Executor | None = None
    prepare: Callable | None = None

    def resolve(self) -> Executor:
        """The executor the tasks run on: ``executor``, else :func:`current_executor`."""
        return self.executor if self.executor is not None else current_executor(self.workers)

    def with_progress(self, progress, prepare=None) -> Execution:
        """The same options with other ``progress`` and ``prepare`` callbacks (None: none)."""
        return dataclasses.replace(self, progress=progress, prepare=prepare)


#: The options of a call that gives none.
DEFAULT_EXECUTION = Execution()
