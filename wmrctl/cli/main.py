"""The ``wmrctl`` command line: the parser, the dispatch and the signal handling.

Exit codes are :mod:`wmrctl.cli.common`'s: 0 success; 2 bad input (one line on stderr, never a
traceback); 3 a run that is not a result (its files are still written); 4 a controller's own code
failed (one line naming the controller, run, time and line; nothing written); 5 a worker process
was lost (one line naming its chunk, nothing written); 130 / 143 interrupted by
SIGINT / SIGTERM (nothing written); 141 standard output closed by its reader (``| head``): a quiet
exit, as a tool that SIGPIPE kills, after the output folder is complete.

Each command lives in its own module (:mod:`~wmrctl.cli.compare`, :mod:`~wmrctl.cli.scenario`,
:mod:`~wmrctl.cli.report`, :mod:`~wmrctl.cli.montecarlo`, :mod:`~wmrctl.cli.tune`,
:mod:`~wmrctl.cli.sweep`, :mod:`~wmrctl.cli.bench`) as a factory ``cmd_x(subparsers) -> run``:
it adds its parser and returns the function that runs it.
A module lists its factories in ``COMMANDS``; a new command is one module and one line in
:data:`COMMAND_MODULES`. Command modules import :mod:`~wmrctl.cli.common`, never this module.

``--plugin MODULE_OR_FILE.py`` (repeatable, before or after the command name) registers the
controllers of a plug-in before the command runs, so that every command takes their names.
"""

from __future__ import annotations

import argparse
import contextlib
import sys

from . import bench, common, compare, montecarlo, report, scenario, sweep, tune

# Re-exported: the exit codes, the error and the runner were public names of this module.
from .common import (  # noqa: F401
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    EXIT_OK,
    CommandError,
    run_controllers,
)

#: The command modules, in the order of ``wmrctl --help``.
COMMAND_MODULES = (compare, scenario, report, montecarlo, tune, sweep, bench)

#: The command factories (see the module docstring).
COMMANDS = [factory for module in COMMAND_MODULES for factory in module.COMMANDS]


def build_parser():
    """The ``wmrctl`` parser and ``{command name: run function}``."""
    parser = argparse.ArgumentParser(
        prog="wmrctl",
        description="Trajectory-tracking controllers of differential-drive robots as "
        "python-control blocks: the paper's controller, its baselines and your own (--plugin).",
        epilog="exit codes: 0 ok, 2 bad input, 3 a run diverged or is not trustworthy "
        "(status unstable or inaccurate), 4 a controller's own code failed (a plug-in's law), "
        "5 a worker process died twice on one chunk, 130/143 interrupted, "
        "141 stdout closed by its reader",
    )
    common.add_version(parser)
    parser.add_argument(
        "--debug", action="store_true",
        help="when a controller's own code fails, print its traceback after the one line",
    )  # fmt: skip
    # Before the command name (`wmrctl --plugin my.py compare`) and after it: two destinations,
    # since a subparser's default would otherwise overwrite what was given before the name.
    common.add_plugin(parser, dest="plugins_before")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    runners = {}
    for factory in COMMANDS:
        run = factory(sub)
        name = list(sub.choices)[-1]
        common.add_plugin(sub.choices[name])
        runners[name] = run
    return parser, runners


def _signal_interrupt():
    from ..core.exceptions import SignalInterrupt

    return SignalInterrupt


class _Terminated(_signal_interrupt()):
    """SIGTERM, raised like Ctrl-C so that staged output folders are removed on the way out."""


class _Interrupted(_signal_interrupt()):
    """Ctrl-C, raised by our handler: a plain KeyboardInterrupt is then a plug-in's own."""


def _on_sigterm(signum, frame):
    raise _Terminated


def _on_sigint(signum, frame):
    raise _Interrupted


def _user_errors():
    # The exceptions that are bad input (one line, exit 2). Imported on use: ScenarioError and
    # the registry's errors are light; nothing here imports python-control.
    from ..compiled.loop import KernelError
    from ..core.mujoco_robot import MujocoNotInstalledError
    from ..output import OutputError
    from ..registry import PluginError, UnknownControllerError
    from ..scenario import ScenarioError

    return (
        ScenarioError, OutputError, CommandError, MujocoNotInstalledError, PluginError,
        UnknownControllerError, KernelError,
    )  # fmt: skip


def main(argv=None) -> int:
    """Entry point of the ``wmrctl`` console script; returns the exit code.

    A standard output that its reader closed (``wmrctl compare ... | head -1``) ends the command
    quietly with :data:`~wmrctl.cli.common.EXIT_SIGPIPE`, never a ``BrokenPipeError``
    traceback. Every command prints only after its output folder is in place, so the folder is
    complete whenever this happens.

    Run as the program (``argv`` None), it ends the process itself, after one warning line,
    when a thread that Python's exit would wait for is still running (a plug-in's): the command's
    work is done and its code is returned to the shell, instead of a hang.
    """
    try:
        code = _main(argv)
        # Flush here, where a closed pipe can still be answered: at interpreter exit Python
        # would print "Exception ignored ... BrokenPipeError" and exit 120 instead.
        sys.stdout.flush()
    except BrokenPipeError:
        _discard_stdout()
        code = common.EXIT_SIGPIPE
    if argv is None:
        _exit_if_threads_remain(code)
    return code


def _lingering_threads():
    """Threads that Python's exit would wait for: not daemons, and not the idle workers of a
    ``concurrent.futures`` thread pool (which its own exit hook stops)."""
    import threading
    from concurrent.futures import thread as futures_threads

    pooled = set(getattr(futures_threads, "_threads_queues", {}))
    return [
        t for t in threading.enumerate()
        if t is not threading.main_thread() and not t.daemon and t.is_alive() and t not in pooled
    ]  # fmt: skip


def _exit_if_threads_remain(code):
    """End the process now when a thread would keep it alive: a plug-in that started a
    non-daemon thread would otherwise hang the command at exit, its work done. Only for
    :func:`main` run as the program (no ``argv``): a caller that passes ``argv`` owns its
    process and its threads."""
    import os

    lingering = _lingering_threads()
    if not lingering:
        return
    names = ", ".join(repr(t.name) for t in lingering)
    common.warn(
        f"wmrctl: warning: exiting without waiting for {len(lingering)} thread(s) left running "
        f"({names}), started by a plug-in"
    )
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _discard_stdout():
    """Point the stdout file descriptor at /dev/null, so the final flush of what is still
    buffered cannot fail again (the recipe of Python's ``signal`` documentation)."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        # A stdout that is no file (captured in-process by a test or an embedding program):
        # nothing flushes it at exit.
        pass


def _parse(parser, argv):
    try:
        return parser.parse_args(argv)
    except SystemExit:
        # --help and argparse's usage errors exit from inside parse_args: flush now, so that a
        # closed pipe surfaces in main() (an exit code, no message) and not at interpreter exit.
        sys.stdout.flush()
        raise


def _main(argv) -> int:
    import signal
    import threading
    import warnings

    parser, runners = build_parser()
    args = _parse(parser, argv)
    # Imported after the parse: `--help` and argparse's usage errors exit inside it, and the
    # registry imports the scenario model, hence NumPy (0.2-0.8 s), which the help never needs.
    from ..engines.execution import WorkerLostError
    from ..registry import UserCodeError

    errors = _user_errors()
    # Python's default SIGTERM handling exits without unwinding, which would leave a staged
    # folder behind; signal handlers can only be set from the main thread.
    previous = previous_int = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
        # Ctrl-C raised as our own KeyboardInterrupt, so that one a plug-in's law raises is a
        # failure of that controller, not an interruption (wmrctl.controllers.guarded.guard). Left
        # alone when ignored (a background job): no Ctrl-C can come.
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous_int = signal.signal(signal.SIGINT, _on_sigint)
    # A warning on the terminal is one line, like an error (Python's own format adds the file,
    # the line number and the source line of the library).
    shown = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        # A bad $WMRCTL_KERNEL is one line here, not a failure in every worker's run.
        from ..compiled.loop import check_env

        check_env()
        common.load_plugins([*args.plugins_before, *args.plugins])
        # Refuse a bad destination before a long simulation, not after it.
        common.check_outputs(args)
        # The executor of --scheduler/--workers, for the commands that have them.
        with common.backend(args):
            code = runners[args.command](args)
    except UserCodeError as exc:
        common.warn(f"wmrctl: error: {exc}")
        if args.debug and exc.traceback:
            common.warn(exc.traceback.rstrip())
        code = common.EXIT_USER_CODE
    except errors as exc:
        common.warn(f"wmrctl: error: {exc}")
        code = EXIT_BAD_INPUT
    except WorkerLostError as exc:
        common.warn(f"wmrctl: error: {exc}")
        code = common.EXIT_WORKER_LOST
    except _Terminated:
        common.warn("wmrctl: terminated")
        code = common.EXIT_SIGTERM
    except KeyboardInterrupt:
        common.warn("wmrctl: interrupted")
        code = common.EXIT_SIGINT
    finally:
        warnings.showwarning = shown
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if previous_int is not None:
            signal.signal(signal.SIGINT, previous_int)
    return code


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """``warnings.showwarning`` of the command line: ``wmrctl: warning: <message>``."""
    common.warn(f"wmrctl: warning: {message}")


if __name__ == "__main__":
    sys.exit(main())
