"""How Ctrl-C and SIGTERM reach a command and the worker processes it starts.

Ctrl-C in a terminal sends SIGINT to the whole foreground process group: the command *and* the
worker processes of its local pool or of its Dask ``LocalCluster``. The command handles it (it
cancels the remaining chunks, stops its workers and exits 130 with one line; SIGTERM, sent to
the command alone, likewise exits 143). A worker that handled SIGINT as well would die printing
a ``KeyboardInterrupt`` traceback onto the user's terminal. Two measures keep the terminal to
the command's one line, whenever the signal comes:

- :func:`held` defers SIGINT and SIGTERM in the command while it starts its workers: their
  handlers run once the pool or the cluster is complete, so that stopping it does not trip over
  workers still starting (a ``multiprocessing.Pool`` interrupted in its constructor leaves a
  worker behind and the command waiting for it forever; Dask asserts on workers still
  starting). It also *blocks* SIGINT meanwhile: a child process keeps its parent's signal mask
  (through ``fork`` and ``exec``), so a worker starting up (importing Python's ``site`` and
  Dask, before any hook of ours can run) cannot be interrupted half-way. SIGTERM is not
  blocked: it is how a pool or a nanny stops a worker, at any moment of its life.
- :func:`settle_worker`, a worker's first step (the Dask workers' preload
  :func:`dask_setup`; for the local pool, :func:`forks_settled`), makes it ignore SIGINT for
  good and take SIGTERM with its default action.
- :func:`forks_settled`, around the life of a local (forked) pool, settles every process
  forked meanwhile at the fork itself, with SIGTERM blocked across it. A forked child starts
  with its parent's Python handlers, and CPython drops a signal caught between ``fork`` and
  its after-fork clean-up: a pool's ``terminate`` that came that early would be lost and its
  ``join`` would wait forever (measured: one start-up in twenty on a loaded machine). Blocked,
  the signal waits in the kernel until the child has its default action.

Workers started by the user (``--scheduler tcp://...``) are the user's and are left alone.
"""

import contextlib
import os
import signal
import threading
from multiprocessing import resource_tracker

#: The module name given to ``LocalCluster(preload=...)``: Dask calls its :func:`dask_setup`.
PRELOAD = __name__

_DEFERRED = (signal.SIGINT, signal.SIGTERM)


def _in_main_thread():
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def held(spawns=False):
    """Defer SIGINT and SIGTERM to the end of the block, and block SIGINT in it.

    A signal that arrives in the block is delivered at its end to the handler in place before
    it (Ctrl-C's ``KeyboardInterrupt``, the command line's SIGTERM). Threads and processes
    started in the block inherit the blocked SIGINT. Outside the main thread (where Python runs
    no signal handler) this does nothing.

    Parameters
    ----------
    spawns : bool
        Processes will be *spawned* in the block, from threads it starts (Dask's
        ``LocalCluster``). multiprocessing starts its resource tracker for spawned processes,
        with SIGINT and SIGTERM blocked, and then *unblocks* them in the starting thread; were
        that Dask's event-loop thread, the workers it spawns would inherit an open mask. With
        ``spawns`` the tracker is started here first, so not again there (a forked pool needs
        no tracker).

    Yields
    ------
    None
        The block runs with the signals deferred.
    """
    if not _in_main_thread():
        yield
        return
    if spawns:
        resource_tracker.ensure_running()
    arrived = []
    previous = {}
    for sig in _DEFERRED:
        if signal.getsignal(sig) is not None:  # None: a handler Python cannot put back
            previous[sig] = signal.signal(sig, lambda signum, frame: arrived.append(signum))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a held Ctrl-C is recorded here
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(arrived):
            signal.raise_signal(sig)  # now to the real handler (or default action)


def settle_worker():
    """In a worker process: ignore SIGINT, take SIGTERM with its default action.

    Dispositions can only be set from the main thread (a pool worker's initializer and a
    Nanny-spawned Dask worker's preload run there); elsewhere this does nothing.
    """
    if _in_main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


_forking = threading.local()
_settling = 0  # pools of this process in their life (see forks_settled)


def _before_fork():
    if _settling:
        _forking.mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(_DEFERRED))


def _after_fork_in_parent():
    mask = getattr(_forking, "mask", None)
    if mask is not None:
        _forking.mask = None
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _after_fork_in_child():
    if getattr(_forking, "mask", None) is not None:
        _forking.mask = None
        # The forking thread is this process's main (and only) thread now.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})  # a held one acts now


os.register_at_fork(
    before=_before_fork, after_in_parent=_after_fork_in_parent, after_in_child=_after_fork_in_child
)


@contextlib.contextmanager
def forks_settled():
    """Settle every process this process forks in the block at the fork (see the module).

    For the whole life of a forked pool: it forks replacement workers too, for workers that
    died.

    Yields
    ------
    None
        The block runs with the settling in place.
    """
    global _settling
    _settling += 1
    try:
        yield
    finally:
        _settling -= 1


def dask_setup(worker):
    """Dask's preload hook: :func:`settle_worker` in each worker of the ``LocalCluster``.

    Parameters
    ----------
    worker : distributed.Worker
        The worker being started (unused: the settings are the process's).
    """
    settle_worker()
