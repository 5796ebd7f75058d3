"""The execution layer (wmrctl.engines.execution): one interface, three backends, same bytes.

Local in-process, a local process pool and a Dask cluster (a ``LocalCluster`` of process
workers, reached by its ``tcp://`` address as an external scheduler would be) must give the same
results in submission order, count progress in finished runs, run registered plug-ins in fresh
worker processes, report a failing chunk in one line naming its runs, survive a killed worker
with the same results, and stop everything on SIGTERM. Every Dask wait is bounded in time.
"""

import logging
import operator
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest

from wmrctl.cli import common
from wmrctl.cli.main import main
from wmrctl.engines.batch import run_batches
from wmrctl.engines.execution import (
    ChunkError,
    DaskExecutor,
    Execution,
    LocalExecutor,
    SchedulerError,
    Task,
    make_executor,
)
from wmrctl.scenario import with_overrides

from ..helpers import default_sigint

distributed = pytest.importorskip("distributed")


PLUGIN = '''
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.scenario import Section, key



@dataclass(frozen=True)
class XConfig(Section):
    """Gains of the test law."""

    k: float = key(2.0, "1/s", "gain on e_x and e_theta")
    ky: float = key(8.0, "1/m^2", "gain on e_y, times v_r")


def law(step):
    g, r = step.gains, step.reference
    if np.any(np.asarray(g["k"]) > 50.0):
        raise ValueError("k above 50 is refused by this test law")
    v = r.v * np.cos(step.e_theta) + g["k"] * step.e_x
    w = r.w + r.v * g["ky"] * step.e_y + g["k"] * step.e_theta
    return Command(v, w)


CONTROLLER = Controller(name="xtest", config=XConfig, law=law,
                        presentation=Presentation(label="proportional (execution test)"))
'''


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The test plug-in as a file, registered for the module (workers load it by path)."""
    from wmrctl.registry import controller_names, load_plugin, unregister_controller

    path = tmp_path_factory.mktemp("plug") / "xtest_law.py"
    path.write_text(PLUGIN)
    load_plugin(path)
    yield path
    if "xtest" in controller_names():
        unregister_controller("xtest")


@pytest.fixture(scope="module")
def small(paper):
    """The paper scenario cut to 3 s."""
    return with_overrides(paper, {"simulation.duration": 3.0})


def _cases(n):
    rng = np.random.default_rng(7)
    return {
        "plant.uncertainty": rng.uniform(-0.3, 0.3, n),
        "simulation.initial_pose": rng.uniform(-0.2, 0.2, (n, 3)),
    }


def _backends(cluster):
    return {
        "in-process": LocalExecutor(1),
        "pool": LocalExecutor(2),
        "dask": DaskExecutor(cluster.scheduler_address),
    }


def test_batches_are_identical_on_every_backend_with_a_plugin(cluster, plugin, small):
    """run_batches of two built-ins and a file plug-in, in 7-run chunks (so several chunks per
    controller, finishing in any order): the in-process, pool and Dask results are exactly equal
    (frames and divergence times), and progress sums to every run-sample on every backend."""
    names = ["fuzzy", "xtest", "backstepping"]
    cases = _cases(30)
    total = len(names) * 30 * small.n_samples
    frames = {}
    for label, ex in _backends(cluster).items():
        done = []
        with ex:
            res = run_batches(
                small, names, cases,
                execution=Execution(chunk_size=7, executor=ex, progress=done.append),
            )  # fmt: skip
        assert sum(done) == total, label
        frames[label] = pd.concat([res[c].frame() for c in names], ignore_index=True)
        assert (frames[label]["status"] == "ok").all(), label
    for label in ("pool", "dask"):
        pd.testing.assert_frame_equal(frames[label], frames["in-process"], check_exact=True)


def test_montecarlo_and_compare_files_are_byte_identical_on_every_backend(
    tmp_path, cluster, plugin
):
    """The files of ``wmrctl montecarlo`` and ``wmrctl compare`` (a plug-in included) are the
    same bytes with --workers 1, --workers 2 and --scheduler tcp://<LocalCluster>."""
    scenario = tmp_path / "s.toml"
    scenario.write_text("[simulation]\nduration = 3.0\n")
    backends = {
        "one": ["--workers", "1"],
        "two": ["--scheduler", "local", "--workers", "2"],
        "dask": ["--scheduler", cluster.scheduler_address],
    }
    for command, extra in (
        ("montecarlo", ["--runs", "25", "--seed", "3"]),
        ("compare", ["--engine", "direct", "--controllers", "fuzzy,xtest,backstepping"]),
    ):
        outs = {}
        for label, opts in backends.items():
            out = tmp_path / f"{command}_{label}"
            code = main([command, str(scenario), *extra, *opts, "--out", str(out)])
            assert code == 0, (command, label)
            outs[label] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
        assert outs["one"], command
        assert outs["two"] == outs["one"], command
        assert outs["dask"] == outs["one"], command


def _one_line(text):
    assert "\n" not in text.strip() and "Traceback" not in text, text
    return text


def test_a_failing_chunk_is_one_line_naming_its_runs_on_every_backend(cluster, plugin, small):
    """A chunk whose law raises (the plug-in refuses k > 50, set for runs 10-19 only) is a
    failure of the user's code: one UserCodeError line naming the controller, the runs 10-19,
    the original error and the plug-in's file, on every backend, without the broadcasting hint
    (the error is not a scalar-only mistake); the command line's backend() lets it through
    (exit 4, :data:`wmrctl.cli.common.EXIT_USER_CODE`)."""
    from wmrctl.registry import UserCodeError

    k = np.full(30, 2.0)
    k[10:20] = 60.0
    for label, ex in _backends(cluster).items():
        with ex, pytest.raises(UserCodeError) as info:
            run_batches(
                small, ["xtest"], {"xtest.k": k}, execution=Execution(chunk_size=10, executor=ex)
            )
        text = _one_line(str(info.value))
        assert "'xtest', runs 10-19" in text and "ValueError: k above 50" in text, (label, text)
        assert "xtest_law.py:" in text and "broadcast" not in text, (label, text)
    args = type("Args", (), {"scheduler": "local", "workers": "1"})()
    with pytest.raises(UserCodeError, match="runs 10-19"), common.backend(args):
        run_batches(small, ["xtest"], {"xtest.k": k}, execution=Execution(chunk_size=10))


def test_a_failing_task_of_any_function_is_reported_with_its_label(cluster):
    """Any task function that raises gives a ChunkError carrying the task's label and the
    exception type, and the results of the other tasks are not returned half-gathered."""
    tasks = [Task(operator.truediv, (1.0, 2.0), label="a"), Task(operator.truediv, (1.0, 0.0),
             label="b runs 5-9")]  # fmt: skip
    assert LocalExecutor(1).run(tasks[:1]) == [0.5]
    for ex in _backends(cluster).values():
        with ex, pytest.raises(ChunkError, match=r"b runs 5-9 failed: ZeroDivisionError"):
            ex.run(tasks)


def _fail_after(seconds, name):
    time.sleep(seconds)
    raise ValueError(name)


def _slow_unless_stopped(seconds, folder):
    """Wait ``seconds`` (writing ``finished`` then), or less if the file ``stop`` appears; the
    process's id in the file ``pid``."""
    with open(os.path.join(folder, "pid"), "w") as f:
        f.write(str(os.getpid()))
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if os.path.exists(os.path.join(folder, "stop")):
            return "stopped"
        time.sleep(0.05)
    with open(os.path.join(folder, "finished"), "w"):
        return "finished"


def test_a_failing_task_ends_the_run_before_a_later_slow_one_finishes(cluster, tmp_path):
    """A task that fails at once, and after it (in submission order) one that takes 30 s:
    every backend raises the failure while the slow task still runs (it has not written
    ``finished``), not after it; the pool has stopped the slow task's worker process by then.
    (The slow task is then told to stop, so that a Dask worker, which finishes a cancelled
    task that already runs, is free for the next test.)"""
    for label, ex in _backends(cluster).items():
        folder = tmp_path / label
        folder.mkdir()
        tasks = [
            Task(_fail_after, (0.0, "at once"), label="fast runs 0-9", cost=2.0),
            Task(_slow_unless_stopped, (30.0, str(folder)), label="slow runs 10-19", cost=1.0),
        ]
        try:
            with ex, pytest.raises(ChunkError, match=r"^fast runs 0-9 failed: ValueError"):
                ex.run(tasks)
            assert not (folder / "finished").exists(), label
            if label == "pool" and (folder / "pid").exists():
                with pytest.raises(ProcessLookupError):
                    os.kill(int((folder / "pid").read_text()), 0)  # the worker is gone
        finally:
            (folder / "stop").write_text("")


def test_the_failure_raised_is_the_first_in_submission_order_on_every_backend(cluster):
    """Two failing tasks, the later one failing first (at once, the earlier after 0.5 s): every
    backend raises the earlier one, as an in-process run does, so that the message does not
    depend on which worker was quicker; a task after both never changes it."""
    tasks = [
        Task(_sleep_then, (0.0, "ok"), label="ok runs 0-9"),
        Task(_fail_after, (0.5, "first"), label="first runs 10-19", cost=1.0),
        Task(_fail_after, (0.0, "second"), label="second runs 20-29", cost=2.0),
        Task(_sleep_then, (0.0, "ok"), label="ok runs 30-39"),
    ]
    for ex in _backends(cluster).values():
        with ex, pytest.raises(ChunkError, match=r"^first runs 10-19 failed: ValueError: first"):
            ex.run(tasks)


def test_results_are_in_submission_order_whatever_the_finishing_order(cluster):
    """Tasks that finish in reverse order (the first sleeps longest) come back in submission
    order on the pool and on Dask."""
    tasks = [Task(_sleep_then, (0.3 - 0.1 * i, i), label=str(i)) for i in range(3)]
    for ex in (LocalExecutor(3), DaskExecutor(cluster.scheduler_address)):
        with ex:
            assert ex.run(tasks) == [0, 1, 2]


def _sleep_then(seconds, value):
    time.sleep(seconds)
    return value


def test_scheduler_option_spellings_and_environment(monkeypatch):
    """make_executor: local (default), dask, tcp://HOST:PORT, $WMRCTL_SCHEDULER when no option
    is given; any other spelling is a SchedulerError naming the value."""
    monkeypatch.delenv("WMRCTL_SCHEDULER", raising=False)
    assert isinstance(make_executor(), LocalExecutor)
    assert isinstance(make_executor("dask", 2), DaskExecutor)
    assert make_executor("tcp://10.0.0.1:8786").address == "tcp://10.0.0.1:8786"
    monkeypatch.setenv("WMRCTL_SCHEDULER", "tcp://127.0.0.1:1")
    assert make_executor(None).address == "tcp://127.0.0.1:1"
    with pytest.raises(SchedulerError, match="'spark'"):
        make_executor("spark")


def test_without_dask_scheduler_dask_is_one_line_naming_the_extra(tmp_path, monkeypatch, capsys):
    """With the distributed module hidden, ``--scheduler dask`` exits 2 with one line naming
    the optional extra wmrctl[dask] and writes nothing; a bad spelling is exit 2 too."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    out = tmp_path / "mc"
    assert main(["montecarlo", "--runs", "2", "--scheduler", "dask", "--out", str(out)]) == 2
    err = _one_line(capsys.readouterr().err)
    assert "wmrctl[dask]" in err and "--scheduler dask" in err
    assert main(["montecarlo", "--runs", "2", "--scheduler", "yarn", "--out", str(out)]) == 2
    assert "'yarn'" in _one_line(capsys.readouterr().err)
    assert not out.exists()


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    """A tcp:// scheduler nobody listens on is exit 2, one line naming the address, no files."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free once closed: nothing listens there
    out = tmp_path / "mc"
    address = f"tcp://127.0.0.1:{port}"
    code = main(["montecarlo", "--runs", "2", "--scheduler", address, "--out", str(out)])
    assert code == 2
    assert address in _one_line(capsys.readouterr().err)
    assert not out.exists()


def test_a_killed_worker_is_replaced_and_the_study_gives_the_same_results(small):
    """SIGKILL one Dask worker process while a batch runs (at its first finished chunk, with
    chunks still queued): the nanny replaces it, Dask re-runs its chunks, and the results are
    exactly those of the in-process run. Bounded: the study must finish within 240 s."""
    names = ["fuzzy", "backstepping"]
    cases = _cases(120)
    expected = run_batches(small, names, cases, execution=Execution(chunk_size=10, workers=1))
    c = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
        silence_logs=logging.CRITICAL,
    )  # fmt: skip
    client = distributed.Client(c)
    before = set(client.run(os.getpid).values())
    killed = []

    def progress(_):
        if not killed:
            pid = sorted(before)[0]
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    box = {}

    def study():
        try:
            with DaskExecutor(c.scheduler_address) as ex:
                box["res"] = run_batches(
                    small, names, cases,
                    execution=Execution(chunk_size=10, executor=ex, progress=progress),
                )  # fmt: skip
        except BaseException as exc:  # noqa: BLE001 - reported by the assertion below
            box["exc"] = exc

    try:
        thread = threading.Thread(target=study, daemon=True)
        thread.start()
        thread.join(240)
        assert not thread.is_alive(), "the study did not finish in 240 s"
        assert "exc" not in box, box.get("exc")
        assert killed
        deadline = time.monotonic() + 60
        while len(client.scheduler_info()["workers"]) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        after = set(client.run(os.getpid).values())
        assert killed[0] not in after and len(after) == 2  # replaced, not just gone
    finally:
        client.close()
        c.close()
    for name in names:
        pd.testing.assert_frame_equal(box["res"][name].frame(), expected[name].frame())


@pytest.mark.parametrize("when", ["starting", "working"])
@pytest.mark.parametrize("scheduler", ["local", "dask"])
@pytest.mark.parametrize(
    ("sig", "code", "line"),
    [(signal.SIGTERM, 143, "wmrctl: terminated"), (signal.SIGINT, 130, "wmrctl: interrupted")],
    ids=["SIGTERM", "Ctrl-C"],
)
def test_sigterm_or_ctrl_c_during_a_parallel_study_leaves_nothing(
    tmp_path, sig, code, line, scheduler, when
):
    """SIGTERM to ``wmrctl montecarlo --workers 2`` on the local pool or a Dask LocalCluster
    (or SIGINT to its whole process group, as Ctrl-C in a terminal, which reaches the workers
    too), while the worker processes are still starting or while they work: exit 143 / 130,
    that one line on stderr (no worker's KeyboardInterrupt, no traceback about workers half
    started), no output or staging folder, and every process the command started gone within
    30 s. (Before the start-up was guarded, Ctrl-C in ``multiprocessing.Pool()`` left a worker
    behind and the command waiting for it forever.)"""
    psutil = pytest.importorskip("psutil")
    scenario = tmp_path / "long.toml"
    scenario.write_text("[simulation]\nduration = 60.0\n")
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "wmrctl", "montecarlo", str(scenario), "--runs", "4000",
           "--scheduler", scheduler, "--workers", "2", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=default_sigint,
    )  # fmt: skip
    seen = {}

    def look():
        for child in parent.children(recursive=True):
            seen.setdefault(child.pid, child)

    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + 90
        # "starting": the first process the command spawns (a pool worker, or multiprocessing's
        # resource tracker and then the cluster's workers, importing Python); "working": both
        # workers (and Dask's tracker; its nannies are threads of the command) and a few
        # seconds into the study.
        wanted = 1 if when == "starting" else {"local": 2, "dask": 3}[scheduler]
        while time.monotonic() < deadline and len(seen) < wanted:
            time.sleep(0.05)
            look()
        assert len(seen) >= wanted, "the workers did not start"
        if when == "working":
            time.sleep(6)  # past the cluster start-up, into the study
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)  # a terminal sends Ctrl-C to the whole group
        else:
            proc.send_signal(sig)
        while proc.poll() is None and time.monotonic() < deadline + 60:
            look()  # workers spawned after the signal must go too
            time.sleep(0.1)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)
    assert proc.returncode == code, err
    assert err.strip() == line, err
    assert "Traceback" not in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]
    _, alive = psutil.wait_procs(list(seen.values()), timeout=30)
    assert not alive, alive


def test_a_real_scheduler_on_loopback_gives_the_local_bytes(tmp_path):
    """``dask scheduler`` and ``dask worker --nworkers 2 --nthreads 1`` started as separate
    processes on 127.0.0.1 (what CI does): ``wmrctl montecarlo --scheduler tcp://...`` and
    ``WMRCTL_SCHEDULER=tcp://...`` write the same bytes as the local backend. Every wait is
    bounded; the scheduler and workers are stopped afterwards."""
    import json
    import shutil

    dask_cli = shutil.which("dask") or str(os.path.join(os.path.dirname(sys.executable), "dask"))
    if not os.path.exists(dask_cli):
        pytest.skip("the dask command is not installed")
    info = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen(
        [dask_cli, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(info)], **quiet,
    )  # fmt: skip
    procs = [scheduler]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(0.5)  # the file is written in one go, but give it a moment
        address = json.loads(info.read_text())["address"]
        procs.append(subprocess.Popen(
            [dask_cli, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
            **quiet,
        ))  # fmt: skip
        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        scenario = tmp_path / "s.toml"
        scenario.write_text("[simulation]\nduration = 3.0\n")
        run = [sys.executable, "-m", "wmrctl", "montecarlo", str(scenario), "--runs", "30",
               "--seed", "5"]  # fmt: skip
        env = {k: v for k, v in os.environ.items() if k != "WMRCTL_SCHEDULER"}
        outs = {}
        for label, opts, extra_env in (
            ("local", ["--scheduler", "local"], {}),
            ("tcp", ["--scheduler", address], {}),
            ("env", [], {"WMRCTL_SCHEDULER": address}),
        ):
            out = tmp_path / label
            proc = subprocess.run(
                [*run, *opts, "--out", str(out)], env={**env, **extra_env}, capture_output=True,
                text=True, timeout=180,
            )  # fmt: skip
            assert proc.returncode == 0, proc.stderr
            outs[label] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
        assert outs["tcp"] == outs["local"]
        assert outs["env"] == outs["local"]
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(10)


def test_dask_workers_run_chunks_with_the_allocator_tuned(cluster, small):
    """Every Dask worker process that ran a chunk has glibc's allocator tuned for the engine's
    short-lived arrays (prefer_heap_memory, as in the local pool's workers), so a chunk costs
    the same there as in a local worker: the tuning is the task's first step on any worker."""
    with DaskExecutor(cluster.scheduler_address) as ex:
        ran = set(ex.run([Task(os.getpid, (), label=f"pid {i}") for i in range(6)]))
        with distributed.Client(cluster.scheduler_address, timeout="30s") as client:
            state = client.run(
                lambda: (
                    os.getpid(),
                    __import__("wmrctl.engines.memory", fromlist=["_"])._HEAP_TUNED,
                )
            )
    tuned = dict(state.values())
    assert ran and ran <= set(tuned)
    assert all(tuned[pid] for pid in ran), tuned


def test_threaded_dask_workers_get_one_warning(cluster):
    """A scheduler whose worker runs two threads gets one ThreadedWorkersWarning per executor
    naming the address and the thread count (the chunks hold the GIL: the threads would run
    them one at a time); one-thread workers (the module's cluster) get none. The results are
    the same either way."""
    import warnings

    from wmrctl.engines.execution import ThreadedWorkersWarning

    tasks = [Task(operator.add, (i, 1), label=str(i)) for i in range(3)]
    c = distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=True, dashboard_address=":0",
        silence_logs=logging.ERROR,
    )  # fmt: skip
    address = c.scheduler_address
    try:
        with DaskExecutor(address) as ex:
            with pytest.warns(ThreadedWorkersWarning) as seen:
                assert ex.run(tasks) == [1, 2, 3]
                assert ex.run(tasks) == [1, 2, 3]
    finally:
        c.close()
    assert len(seen) == 1
    text = str(seen[0].message)
    assert address in text and "1 of 1 Dask workers run 2 threads" in text, text
    with warnings.catch_warnings():
        warnings.simplefilter("error", ThreadedWorkersWarning)
        with DaskExecutor(cluster.scheduler_address) as ex:
            assert ex.run(tasks) == [1, 2, 3]


def test_the_commands_own_local_cluster_workers_ignore_sigint():
    """Ctrl-C in a terminal reaches the whole process group; the command handles it and closes
    its cluster, so the worker processes of the LocalCluster it starts ignore SIGINT (had they
    handled it, each would print a KeyboardInterrupt traceback onto the terminal)."""
    with DaskExecutor(workers=1) as ex:
        assert ex.run([Task(operator.add, (1, 1), label="warm-up")]) == [2]
        # A lambda travels by value: the workers need not import this test module.
        ignoring = ex.client.run(lambda: signal.getsignal(signal.SIGINT) == signal.SIG_IGN)
    assert ignoring and all(ignoring.values()), ignoring
