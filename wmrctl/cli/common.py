"""What every ``wmrctl`` command shares: exit codes, errors, options, loading and running.

Exit codes: 0 success; 2 bad input (a malformed scenario, a bad option, an unknown controller, a
broken plug-in, an output folder that cannot be written); 3 a run that is not a result: it
diverged, or the checks of :mod:`wmrctl.engines.checks` found its sampled loop unstable or its
integration inaccurate (its files are still written, with ``status = diverged | unstable |
inaccurate``); 4 a controller's own code failed while it ran (a plug-in's law raised or returned
what the contract forbids; nothing written); 130 / 143 interrupted by SIGINT / SIGTERM (nothing
written); 141 the reader of
standard output closed it (``wmrctl compare ... | head -1``): wmrctl stops printing and exits
quietly with the status a shell reports for a tool killed by SIGPIPE (128 + 13). Errors are one
line on stderr, never a traceback.

Every option used by more than one command is declared here, once (``add_*``). The command
modules import this module and never :mod:`wmrctl.cli.main`, which imports them.

Nothing heavy is imported at module level: ``wmrctl --help`` builds every command's parser, and
must not pay for python-control, SciPy's signal package or matplotlib (tests/test_layers.py).
Controller names are never argparse ``choices``: a plug-in loaded with ``--plugin`` registers its
controllers after the parser is built, so names are checked at run time against the registry.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time

#: When the command started, near enough: the command line imports this module first. The
#: progress lines give the time since then.
STARTED = time.monotonic()

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
#: A controller's own code (a plug-in's law, update, setup or initial state) failed while it ran:
#: it raised (``sys.exit`` included) or returned what the contract forbids. One line names the
#: controller, the run, the sample time and the line of the user's file; ``--debug`` adds the
#: traceback. Nothing is written (``compare --keep-going`` writes the controllers that ran).
EXIT_USER_CODE = 4
#: A worker process died on the same chunk twice (killed, crashed, or ended by a plug-in's
#: ``os._exit``): one line naming the chunk, nothing written.
EXIT_WORKER_LOST = 5
EXIT_SIGINT = 130
EXIT_SIGTERM = 143
#: Standard output was closed by its reader. 128 + SIGPIPE is what a shell reports for ``cat``,
#: ``seq`` or any C tool that SIGPIPE killed, so ``set -o pipefail`` treats wmrctl as it treats
#: them; 0 would claim the whole output reached the reader, and 1 is Python's code for a crash.
#: Output folders are complete by then: every command prints only after its folder is in place.
EXIT_SIGPIPE = 141

#: Simulation engines of ``--engine`` (the same names as :data:`wmrctl.engines.simulate.ENGINES`;
#: tests/cli/test_cli.py checks it, so that ``--help`` need not import the engines).
ENGINES = ("interconnect", "direct")


class CommandError(Exception):
    """A user-facing error: printed as one line, exit code ``EXIT_BAD_INPUT``."""


# ----------------------------------------------------------------------------------------------
# Options shared by several commands


def add_scenario(p):
    """The optional positional scenario file."""
    p.add_argument(
        "scenario", nargs="?", help="scenario TOML file (default: the built-in paper scenario)"
    )


def add_out(p, default=None, dest="out", help="output folder"):
    """``--out``: required unless a default is given (then ``--help`` states it)."""
    if default is not None:
        help = f"{help} (default: {default})"
    p.add_argument("--out", dest=dest, default=default, required=default is None, help=help)


def add_force(p, help="replace a non-empty output folder"):
    """``--force``."""
    p.add_argument("--force", action="store_true", help=help)


def add_engine(p):
    """``--engine {interconnect,direct}``."""
    p.add_argument(
        "--engine", choices=ENGINES, default=ENGINES[0],
        help="python-control interconnection (default) or the direct loop over the same blocks",
    )  # fmt: skip


def add_run_options(p, out_default=None):
    """The scenario, ``--out``, ``--force`` and ``--engine`` of the commands that simulate."""
    add_scenario(p)
    add_out(p, default=out_default)
    add_force(p)
    add_engine(p)


def version() -> str:
    """The installed distribution's version (``importlib.metadata``), else the package's own."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("wmrctl")
    except PackageNotFoundError:  # run from a source tree that was never installed
        from .._version import __version__

        return __version__


def add_version(p):
    """``--version``: ``wmrctl X.Y.Z`` on stdout, exit 0; looked up only when asked for."""
    import argparse

    class _Version(argparse.Action):
        def __init__(self, option_strings, dest, **kwargs):
            super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

        def __call__(self, parser, namespace, values, option_string=None):
            print(f"wmrctl {version()}")
            parser.exit()

    p.add_argument("--version", action=_Version, help="print the version of wmrctl and exit")


class RegistryDefault:
    """The default of a controller option, named by the registry only when it is shown or used.

    ``--help`` states defaults with argparse's ``%(default)s``, which formats this object only
    when the help is printed: building the parser (every ``wmrctl`` run) never imports the
    controllers, which import scikit-fuzzy and SciPy. :func:`controller` and :func:`controllers`
    treat it as "option absent".

    Parameters
    ----------
    names : callable
        Returns the default names (e.g. :func:`wmrctl.registry.default_controllers`).
    """

    def __init__(self, names, shown=None):
        self._names = names
        self._shown = shown

    def names(self):
        """The default names, from the registry now (after the plug-ins are loaded)."""
        return tuple(self._names())

    def __str__(self):
        # The help names the built-in defaults from a constant: asking the registry imports
        # every built-in controller (scikit-fuzzy, SciPy: 1-2 s), which `--help` must not pay.
        # `--plugin` is loaded after the parse, so the help's registry holds only the built-ins.
        if self._shown is not None:
            return ",".join(self._shown)
        return ",".join(self.names())


#: The paper's pair as ``--help`` names it (:data:`wmrctl.controllers.builtin.PAPER_PAIR`;
#: tests/cli/test_cli.py checks it, so that ``--help`` need not import the controllers).
PAPER_PAIR = ("fuzzy", "backstepping")


def _paper_pair():
    from ..registry import default_controllers

    return default_controllers()


def _paper_proposed():
    from ..registry import paper_roles

    return (paper_roles()["proposed"],)


def add_controllers(p, default=None):
    """``--controllers a,b,c | all``; resolved at run time by :func:`controllers`.

    ``default`` is the text ``--help`` gives for the default; None: the paper's pair, named.
    """
    if default is None:
        value, shown = RegistryDefault(_paper_pair, PAPER_PAIR), "%(default)s, the paper's pair"
    else:
        value, shown = None, default
    p.add_argument(
        "--controllers", metavar="NAMES", default=value,
        help=f"comma-separated registered controllers, or 'all' (default: {shown}); "
        "see --plugin for your own",
    )  # fmt: skip


def add_controller(p, required=False):
    """``--controller NAME``; resolved at run time by :func:`controller`.

    Not ``required``: the paper's proposed controller by default, named in ``--help``.
    """
    if required:
        value, text = None, "a registered controller (required)"
    else:
        value = RegistryDefault(_paper_proposed, PAPER_PAIR[:1])
        text = "the controller to run, any registered name (default: %(default)s, the paper's "
        text += "proposed controller)"
    p.add_argument(
        "--controller", metavar="NAME", default=value,
        help=f"{text}; see --plugin for your own",
    )  # fmt: skip


def add_quick(p):
    """``--quick``: short runs and coarse studies (for tests)."""
    p.add_argument(
        "--quick", action="store_true",
        help="short runs and coarse studies (for tests); every file is still written",
    )  # fmt: skip


def add_quiet(p):
    """``--quiet``: no progress messages."""
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")


def add_workers(p, help="worker processes (default: one per core for big studies)"):
    """``--workers W`` and ``--scheduler`` (checked at run time, so that a bad value is one
    line); :func:`backend` turns them into the command's executor."""
    p.add_argument("--workers", metavar="W", help=help)
    p.add_argument(
        "--scheduler", metavar="local|dask|tcp://HOST:PORT",
        help="where the runs go: local processes (default), dask (a Dask LocalCluster here) or "
        "a running Dask scheduler; default $WMRCTL_SCHEDULER, else local",
    )  # fmt: skip


def add_kernel(p):
    """``--kernel``: the loop of a batch's runs (:mod:`wmrctl.compiled.loop`), NumPy by default."""
    p.add_argument(
        "--kernel", choices=("numpy", "auto", "numba"), default="numpy",
        help="the runs' loop: numpy (default: the same numbers with or without numba), auto "
        "(compiled where numba is installed and it applies) or numba (compiled, or an error "
        "saying why not); the compiled loop gives the same numbers to 1e-9",
    )  # fmt: skip


def add_plugin(p, dest="plugins"):
    """``--plugin MODULE_OR_FILE.py`` (repeatable); main adds it before and after the command."""
    p.add_argument(
        "--plugin", dest=dest, action="append", default=[], metavar="MODULE_OR_FILE.py",
        help="load controllers from a Python file or an importable module first (repeatable)",
    )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Checking option values at run time (one line each, exit 2)


def integer(option, text, minimum, what=None):
    """Parse an integer option; a bad value is one line naming the option (not argparse's two)."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise CommandError(f"{option}: expected an integer, got {text!r}") from None
    if value < minimum:
        bound = what if what is not None else minimum
        raise CommandError(f"{option}: must be >= {bound}, got {value}")
    return value


def weight(option, text):
    """Parse a finite number >= 0."""
    import math

    try:
        value = float(text)
    except (TypeError, ValueError):
        raise CommandError(f"{option}: expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise CommandError(f"{option}: must be a finite number >= 0, got {text}")
    return value


def workers(args):
    """``--workers`` as an int >= 1, or None."""
    return None if args.workers is None else integer("--workers", args.workers, 1)


def execution(args):
    """The command's execution options (:class:`wmrctl.engines.execution.Execution`), built once
    from ``--workers``: the executor is :func:`backend`'s (the current one), and this process's
    allocator is tuned (a command is the whole process). A progress bar is added with
    ``.with_progress(bar.update)``."""
    from ..engines.execution import Execution

    return Execution(workers=workers(args), tune_memory=True)


@contextlib.contextmanager
def backend(args):
    """The executor of ``--scheduler``/``--workers`` as the default of the studies run in the
    block (:func:`wmrctl.engines.execution.use_executor`); a Dask cluster is started on first use
    and stopped on the way out, interrupted or not. A bad or unavailable scheduler, or a task
    that failed, is one line (``CommandError``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``scheduler``, ``workers``).

    Yields
    ------
    wmrctl.engines.execution.Executor or None
        The executor in use in the block; None for a command without execution options.
    """
    from ..engines.execution import (
        ChunkError,
        SchedulerError,
        WorkerLostError,
        make_executor,
        use_executor,
    )

    if not hasattr(args, "scheduler"):
        yield None
        return
    n = workers(args)
    try:
        executor = make_executor(args.scheduler, n)
    except SchedulerError as exc:
        raise CommandError(str(exc)) from None
    try:
        with use_executor(executor):
            yield executor
    except WorkerLostError:
        raise  # its own exit code (main)
    except (ChunkError, SchedulerError) as exc:
        raise CommandError(str(exc)) from None


def controllers(args, default=None):
    """The names of ``--controllers``, checked against the registry (default: the paper's pair).

    ``default`` is a function returning the default names (called only when the option is
    absent, after the plug-ins are loaded).
    """
    from .. import registry

    text = getattr(args, "controllers", None)
    if isinstance(text, RegistryDefault):
        return text.names()
    if text is None:
        return tuple((default or registry.default_controllers)())
    try:
        return registry.resolve_names(text)
    except registry.UnknownControllerError as exc:
        raise CommandError(f"--controllers: {exc}") from None


def controller(args, required=False):
    """The name of ``--controller``, checked against the registry.

    Without the option: an error naming the registered controllers when ``required``, else the
    paper's proposed controller.
    """
    from .. import registry

    name = getattr(args, "controller", None)
    if isinstance(name, RegistryDefault):
        (name,) = name.names()
    if name is None:
        if required:
            names = ", ".join(registry.controller_names())
            raise CommandError(f"--controller: required, one of {names}")
        return registry.paper_roles()["proposed"]
    try:
        return registry.check_controller(name)
    except registry.UnknownControllerError as exc:
        raise CommandError(f"--controller: {exc}") from None


# ----------------------------------------------------------------------------------------------
# Loading, running, writing


def load(path):
    """The scenario of ``path`` (None: the built-in one), preflighted (a one-line error if bad)."""
    from ..controllers.scenarios import load_scenario
    from ..engines.checks import preflight

    scenario = load_scenario(path)
    # A reference that is not finite is bad input: say so, naming the file, before any run.
    preflight(scenario, source=str(path) if path is not None else "paper.toml")
    return scenario


def check_outputs(args):
    """Refuse a bad ``--out`` at once, before any simulation (one line, exit 2).

    Every command that writes has its destination here: a folder (``args.out``, checked by
    :func:`wmrctl.output.check_destination`: a symlink loop, a path through a file, a parent that
    cannot be written, a folder that is not wmrctl's...) or a GIF file (``args.gif``, by
    :func:`wmrctl.output.check_file_destination`). The writers check again when they write.
    """
    from ..output import check_destination, check_file_destination

    force = getattr(args, "force", False)
    if getattr(args, "out", None) is not None:
        check_destination(args.out, force)
    if getattr(args, "gif", None) is not None:
        check_file_destination(args.gif, ".gif", force)


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed file
        return False


class Progress:
    """Prints ``wmrctl: [12.3 s] <phase> …`` on stderr: the time since the command started,
    then what it does now; :meth:`Progress.done` ends with the total. See :func:`progress`."""

    def __init__(self, stream=None):
        self._stream = stream
        self._closed = False

    def _print(self, text):
        if self._closed:
            return
        stream = self._stream if self._stream is not None else sys.stderr
        try:
            print(f"wmrctl: [{time.monotonic() - STARTED:.1f} s] {text}", file=stream, flush=True)
        except BrokenPipeError:
            # Not an OSError to raise: inside staged_folder it would read "cannot write --out".
            self._closed = True

    def __call__(self, msg):
        """Say that the phase ``msg`` starts now."""
        self._print(f"{msg} …")

    def counter(self, what, total):
        """A ``progress(runs)`` callback of the execution layer: ``1 of 6 <what> done`` as each
        task finishes (the tasks of :func:`run_controllers` are one run each)."""
        done = 0

        def step(runs=1):
            nonlocal done
            done += runs
            self._print(f"{done} of {total} {what} done")

        return step

    def done(self):
        """The last line: the total time."""
        self._print("done")


def progress(quiet):
    """A :class:`Progress` on stderr, or None when ``quiet`` or when stderr is not a terminal.

    The lines are for a person watching a command that can take more than a few seconds
    (simulate, compare, animate, linearize, report; the batch commands have a tqdm bar): a log
    file, a pipe or a test that reads stderr gets only the errors and warnings, as before.
    Once its reader has closed stderr (``wmrctl report 2>&1 | head -3``) it prints no more and
    the command carries on: a progress line is not a result, and the output folder still
    appears whole (or, should the command fail later, not at all).
    """
    if quiet or not _is_terminal(sys.stderr):
        return None
    return Progress()


def load_plugins(targets):
    """Register the controllers of each ``--plugin`` (a one-line error if one is broken)."""
    if not targets:
        return []
    from ..registry import PluginError, load_plugin

    found = []
    for target in targets:
        try:
            found += load_plugin(target)
        except PluginError as exc:
            # A contract violation raised while the plug-in builds its Controller names the
            # controller, not the file: say which --plugin it came from.
            text = str(exc)
            if not text.startswith("--plugin"):
                text = f"--plugin {target}: {text}"
            raise PluginError(text) from None
    return found


def plugin_sources(controllers=None):
    """What a fresh process must load before it can unpickle a scenario (see
    :func:`wmrctl.engines.execution.plugin_sources`; ``controllers`` is kept for the signature:
    a scenario holds the section of every registered controller, so all of them are needed)."""
    from ..engines.execution import plugin_sources as sources

    return sources()


def _simulate_one(scenario, controller, engine):
    from ..engines.simulate import simulate

    return simulate(scenario, controller, engine=engine)


def run_controllers(
    scenario,
    controllers,
    engine="interconnect",
    parallel=True,
    workers=None,
    start_method=None,
    progress=None,
    simulate=None,
):
    """Simulate each of ``controllers`` on ``scenario``; the results in the order given.

    Each run is one task of the execution layer (:mod:`wmrctl.engines.execution`): the
    ``--scheduler`` of the command (:func:`backend`), else local worker processes.

    Parameters
    ----------
    scenario : wmrctl.scenario.Scenario
    controllers : sequence of str
        Any number of registered controllers.
    engine : {"interconnect", "direct"}
    parallel : bool
        Run in worker processes when there is more than one run and more than one core, and
        the workers are forked (spawned or forkserver ones only with ``workers``) (False: in
        this process, whatever the scheduler). The workers load the registered plug-ins
        again (:func:`plugin_sources`), so that they run there whatever the start method.
    workers : int, optional
        Local worker processes when the command has no executor (:func:`backend`; default: one
        per core, at most one per run).
    start_method : {"fork", "spawn", "forkserver"}, optional
        Of local worker processes (default: multiprocessing's default for the platform).
    progress : Progress, optional
        Says when the runs start and as each finishes (:func:`progress`).
    simulate : callable, optional
        ``simulate(scenario, controller, engine)``, the task of one run (default: the
        simulation itself; ``compare --keep-going`` passes one that returns a controller's
        :class:`~wmrctl.registry.UserCodeError` as a value).

    Returns
    -------
    list of wmrctl.engines.simulate.SimulationResult
    """
    # Imported here, before any worker is forked: forked workers inherit python-control and
    # the engines instead of importing them again (2.6 s of CPU each); the parent needs them
    # anyway for the metrics.
    from ..engines import simulate as _engines  # noqa: F401
    from ..engines.execution import LocalExecutor, Task, current_executor

    if engine == "direct":
        from ..engines.direct import precheck_compiled

        for c in controllers:
            precheck_compiled(scenario, c)
    simulate = _simulate_one if simulate is None else simulate
    tasks = [Task(simulate, (scenario, c, engine), runs=1, label=f"{c} run 0") for c in controllers]
    executor = current_executor(workers, start_method) if parallel else LocalExecutor(1)
    # min_cost 0: a forked worker starts in milliseconds and one run costs seconds. Spawned or
    # forkserver workers import python-control again, which costs more than the run they
    # would take over: in-process then, unless --workers asks for processes.
    min_cost = 0.0 if _forks(executor) else math.inf
    step = None
    if progress is not None:
        names = ", ".join(controllers)
        progress(f"simulating {names} ({engine} engine, {scenario.simulation.duration:g} s)")
        step = progress.counter("runs" if len(tasks) > 1 else "run", len(tasks))
    return executor.run(tasks, progress=step, min_cost=min_cost)


def _forks(executor) -> bool:
    """Whether ``executor``'s workers would be forked from this process (else: not local, or
    spawned / forkserver workers that start from nothing)."""
    import multiprocessing

    from ..engines.execution import LocalExecutor

    if not isinstance(executor, LocalExecutor):
        return True  # a Dask cluster's workers are already running; min_cost is ignored there
    return multiprocessing.get_context(executor.start_method).get_start_method() == "fork"


def write_run_files(stage, scenario, results, suffix_by_controller):
    """Time series, ``metrics.csv``, the as-run ``scenario.toml`` and the figures of a run."""
    from ..core.csvfile import write_csv
    from ..engines.simulate import metrics_table
    from ..reporting import plots
    from ..scenario import scenario_to_toml

    for r in results:
        suffix = f"_{r.controller}" if suffix_by_controller else ""
        # The bytes of to_csv(index=False, float_format="%.10g"), one format call per row.
        write_csv(r.timeseries, stage / f"timeseries{suffix}.csv", float_format="%.10g")
    table = metrics_table(results)
    table.to_csv(stage / "metrics.csv", index=False, float_format="%.10g")
    (stage / "scenario.toml").write_text(scenario_to_toml(scenario), encoding="utf-8")
    plots.save(plots.path_figure(results), stage / "path.png")
    plots.save(plots.errors_figure(results), stage / "errors.png")
    # The commands against the [robot] limits: for one controller too (simulate), since a
    # command sitting on a limit explains a tracking error the other figures only show.
    plots.save(plots.commands_figure(results), stage / "commands.png")
    return table


SUMMARY_COLUMNS = (
    "status", "iae_err_x", "iae_err_y", "itae_e_theta", "rmse_err_x", "rmse_err_y",
    "rmse_ss_err_x", "rmse_ss_err_y", "maxabs_err_x", "maxabs_err_y", "settle_err_x",
    "settle_err_y", "effort_v", "effort_w",
)  # fmt: skip


def summary(table) -> str:
    """The printed metrics table: one column per controller."""
    cols = list(SUMMARY_COLUMNS)
    return table.set_index("controller")[cols].T.to_string(float_format=lambda v: f"{v:.4g}")


def warn(line):
    """Print one line on stderr, unless its reader has closed it (then the line is dropped)."""
    with contextlib.suppress(BrokenPipeError):
        print(line, file=sys.stderr, flush=True)


def finish(results) -> int:
    """Exit code of a set of runs; one stderr line per run that is not a result."""
    bad = [r for r in results if not r.ok]
    for r in bad:
        warn(f"wmrctl: {r.controller}: {r.message}")
    return EXIT_DIVERGED if bad else EXIT_OK


def check_budget(estimate):
    """Refuse work that cannot fit in memory (one line, exit 2); print the estimate of long work.

    The estimate is for a person watching, like the progress bar that follows it: on a terminal
    only, so that a log, a pipe or a test that reads stderr gets only errors and warnings. The
    refusal is an error and is printed wherever stderr goes. See :mod:`wmrctl.engines.budget`.
    """
    from ..engines import budget

    def say(line):
        if _is_terminal(sys.stderr):
            warn(line)

    try:
        budget.check(estimate, say)
    except budget.BudgetError as exc:
        raise CommandError(str(exc)) from None


def planned_workers(workers):
    """Worker processes a batch command will use at most (``--workers`` or the cores)."""
    import os

    return int(workers) if workers else max(1, os.cpu_count() or 1)


def finish_statuses(counts, runs, where, messages=None) -> int:
    """Exit code of a batch study; one stderr line per controller and status that is not ok.

    Parameters
    ----------
    counts : mapping
        Controller -> ``{status: number of its runs}`` (``diverged``, ``unstable``,
        ``inaccurate``; ``ok`` is ignored).
    runs : int
        Runs per controller.
    where : str
        Where the user finds them (e.g. ``"status in runs.csv"``).
    messages : mapping, optional
        Controller -> ``{status: why}``, appended to its line.
    """
    bad = False
    for c, by in counts.items():
        for status, n in by.items():
            if n and status != "ok":
                bad = True
                why = (messages or {}).get(c, {}).get(status)
                warn(f"wmrctl: {c}: {n} of {runs} runs {status} (see {where})"
                     + (f": {why}" if why else ""))  # fmt: skip
    return EXIT_DIVERGED if bad else EXIT_OK


def finish_batch(n_diverged, runs, where) -> int:
    """Exit code of a batch study; one stderr line per controller with diverged runs.

    Parameters
    ----------
    n_diverged : mapping
        Controller -> number of its runs that diverged.
    runs : int
        Runs per controller.
    where : str
        Where the user finds them (e.g. ``"status in runs.csv"``).
    """
    bad = {c: n for c, n in n_diverged.items() if n}
    for c, n in bad.items():
        warn(f"wmrctl: {c}: {n} of {runs} runs diverged (see {where})")
    return EXIT_DIVERGED if bad else EXIT_OK
