"""Signals and the worker processes of the ``LocalCluster`` that wmrctl starts.

Ctrl-C in a terminal sends SIGINT to the whole foreground process group: the command *and* the
worker processes its ``LocalCluster`` spawned. The command handles it (it cancels the futures,
closes the cluster and exits 130 with one line). A worker that handled it as well would stop its
event loop with a ``KeyboardInterrupt`` and print that traceback onto the user's terminal. Two
measures keep the terminal to the command's one line:

- :func:`signals_held` blocks SIGINT and SIGTERM in the command while the cluster starts. A
  spawned process keeps its parent's signal mask through ``exec``, so a worker starting up
  (importing Python's ``site`` and Dask, before any hook of ours can run) cannot be interrupted
  half-way; and the command's own handler runs only once the cluster is complete, so that
  closing it does not trip over workers still starting (Dask asserts on those).
- :func:`dask_setup`, the workers' preload, then makes each worker ignore SIGINT for good and
  take SIGTERM again (the nanny's ``terminate`` is how a stuck worker is stopped).

Workers started by the user (``--scheduler tcp://...``) are the user's and are left alone.
"""

import contextlib
import signal
import threading
from multiprocessing import resource_tracker

#: The module name given to ``LocalCluster(preload=...)``.
PRELOAD = __name__

_HELD = {signal.SIGINT, signal.SIGTERM}


def _in_main_thread():
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM for the duration of the block; deliver them at its end.

    Threads and processes started in the block inherit the held mask. Outside the main thread
    (where signals are not handled anyway) this does nothing.
    """
    if not _in_main_thread():
        yield
        return
    # multiprocessing starts its resource tracker with these two signals blocked and then
    # *unblocks* them in the starting thread; were that Dask's event-loop thread, inside the
    # block, the workers it spawns would inherit an open mask. Started here first, it is not
    # started again there.
    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        # A signal that arrived in the block is delivered here, and its handler (Ctrl-C's
        # KeyboardInterrupt, the command's SIGTERM) runs now that the cluster is whole.
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def dask_setup(worker):
    """Make this worker process ignore SIGINT and take SIGTERM (Dask calls this at start).

    Parameters
    ----------
    worker : distributed.Worker
        The worker being started (unused: the settings are the process's).
    """
    # Dispositions can only be set from the main thread; a Nanny-spawned worker runs its event
    # loop, and so this preload, there.
    if _in_main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
