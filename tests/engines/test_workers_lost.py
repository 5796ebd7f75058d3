"""Dead workers, plug-in threads and scheduler addresses (issue 18, items 0b, 6 and 10).

A local pool worker that dies (killed, crashed, ended by a plug-in's ``os._exit``) is seen at
once: its chunk runs once more on a fresh worker, with the same results, and a chunk that loses
its worker twice is one line naming it (exit 5). SIGTERM always stops the command and every
worker. A plug-in's leftover thread does not keep the command alive. A ``--scheduler`` address
is checked before any connection, and a server that is not a Dask scheduler is one line within
a bounded time. Every wait here is bounded (subprocess timeouts, thread joins).
"""

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

from wmrctl.cli import common
from wmrctl.cli.main import main
from wmrctl.engines import execution
from wmrctl.engines.execution import (
    ChunkError,
    Execution,
    LocalExecutor,
    SchedulerError,
    Task,
    WorkerLostError,
    make_executor,
)

from ..helpers import default_sigint, one_line_error

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX processes and signals")

#: A plug-in whose law kills its own worker process: once (at the first chunk that reaches
#: t > 0.5 s in any worker, recorded in $WMRCTL_TEST_MARKER), always (os._exit), or never; in
#: the command's own process it never does (the first-use check runs there).
PLUGIN = '''
import multiprocessing
import os
import signal
from dataclasses import dataclass

import numpy as np

from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.scenario import Section, key

MODE = os.environ.get("WMRCTL_TEST_MODE", "never")


@dataclass(frozen=True)
class DConfig(Section):
    """Gains of the test law."""

    k: float = key(2.0, "1/s", "gain on e_x and e_theta")


def _die():
    if MODE == "exit":
        os._exit(0)
    try:
        fd = os.open(os.environ["WMRCTL_TEST_MARKER"], os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.close(fd)
    os.kill(os.getpid(), signal.SIGKILL)


def law(step):
    if MODE != "never" and step.t > 0.5 and multiprocessing.parent_process() is not None:
        _die()
    r, k = step.reference, step.gains["k"]
    v = r.v * np.cos(step.e_theta) + k * step.e_x
    w = r.w + r.v * 8.0 * step.e_y + k * step.e_theta
    return Command(v, w)


CONTROLLER = Controller(name="dying", config=DConfig, law=law,
                        presentation=Presentation(label="kills its worker (test)"))
'''


@pytest.fixture
def files(tmp_path):
    """The plug-in and a 1 s scenario in ``tmp_path``."""
    (tmp_path / "dying.py").write_text(PLUGIN)
    (tmp_path / "s.toml").write_text("[simulation]\nduration = 1.0\n")
    return tmp_path


def _wmrctl(files, *args, mode="never", timeout=180):
    env = {**os.environ, "WMRCTL_TEST_MODE": mode, "WMRCTL_TEST_MARKER": str(files / "marker")}
    env.pop("WMRCTL_SCHEDULER", None)
    return subprocess.run(
        [sys.executable, "-m", "wmrctl", *args], cwd=files, env=env, capture_output=True,
        text=True, timeout=timeout,
    )  # fmt: skip


def _folder(path):
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())}


# ----------------------------------------------------------------------------------------------
# The local pool


def _die_once(marker, value):
    """``value``, after SIGKILL-ing the first worker process that gets here."""
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return value
    os.kill(os.getpid(), signal.SIGKILL)
    return None  # never reached


def _die_always(how):
    if how == "SIGKILL":
        os.kill(os.getpid(), signal.SIGKILL)
    os._exit(7)


def test_a_worker_killed_in_a_task_is_replaced_and_the_task_runs_again(tmp_path):
    """One task SIGKILLs its worker the first time it runs: the pool sees the death, runs the
    task once more on a fresh worker, and returns every result in submission order. (A
    multiprocessing.Pool replaced the worker and waited for the lost task forever.)"""
    marker = str(tmp_path / "marker")
    tasks = [Task(_die_once, (marker, i), label=f"t{i}") for i in range(5)]
    box = {}

    def run():
        box["out"] = LocalExecutor(2).run(tasks)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(120)
    assert not thread.is_alive(), "the pool did not finish in 120 s"
    assert os.path.exists(marker)
    assert box["out"] == [0, 1, 2, 3, 4]


@pytest.mark.parametrize(
    ("how", "said"), [("SIGKILL", "killed by SIGKILL"), ("exit", "exit code 7")]
)
def test_a_task_that_loses_its_worker_twice_is_one_line_naming_it(how, said):
    """A task whose worker dies every time (SIGKILL, or os._exit as a plug-in might) is a
    WorkerLostError (a ChunkError) of one line naming the task and how its worker ended, twice;
    the other tasks' workers are stopped and nothing hangs."""
    tasks = [Task(int, ("1",), label="ok 0"), Task(_die_always, (how,), label="xtest runs 5-9")]
    box = {}

    def run():
        try:
            LocalExecutor(2).run(tasks)
        except BaseException as exc:  # noqa: BLE001 - checked below
            box["exc"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(120)
    assert not thread.is_alive(), "the pool did not finish in 120 s"
    exc = box.get("exc")
    assert isinstance(exc, WorkerLostError) and isinstance(exc, ChunkError), exc
    text = str(exc)
    assert "\n" not in text and text.startswith("xtest runs 5-9: its worker process died twice")
    assert f"({said}, then {said})" in text, text


def test_sys_exit_in_a_task_is_a_failure_of_that_task():
    """``sys.exit(0)`` inside a task in a pool worker (a plug-in's law ending "its" process) is a
    ChunkError naming the task and SystemExit, not a worker that vanishes or a silent success."""
    tasks = [Task(int, ("1",), label="ok 0"), Task(sys.exit, (0,), label="xtest runs 5-9")]
    with pytest.raises(ChunkError, match=r"^xtest runs 5-9 failed: SystemExit: 0") as info:
        LocalExecutor(2).run(tasks)
    assert not isinstance(info.value, WorkerLostError)


def test_a_worker_killed_in_a_batch_gives_exactly_the_in_process_results(files, paper, monkeypatch):
    """run_batches on a pool of 2, whose plug-in law SIGKILLs one worker once in the middle of
    a chunk: the chunk runs again and every result (metrics, statuses, divergence times, in
    order) is exactly the in-process run's."""
    import numpy as np
    import pandas as pd

    from wmrctl.engines.batch import run_batches
    from wmrctl.registry import load_plugin, unregister_controller
    from wmrctl.scenario import with_overrides

    monkeypatch.setenv("WMRCTL_TEST_MODE", "once")
    monkeypatch.setenv("WMRCTL_TEST_MARKER", str(files / "marker"))
    load_plugin(files / "dying.py")  # MODE is read at import; the pool forks from here
    try:
        scenario = with_overrides(paper, {"simulation.duration": 1.0})
        rng = np.random.default_rng(3)
        cases = {"simulation.initial_pose": rng.uniform(-0.2, 0.2, (24, 3))}
        expected = run_batches(
            scenario, ["dying"], cases, execution=Execution(chunk_size=6, workers=1)
        )
        box = {}

        def study():
            box["res"] = run_batches(
                scenario, ["dying"], cases,
                execution=Execution(chunk_size=6, executor=LocalExecutor(2)),
            )  # fmt: skip

        thread = threading.Thread(target=study, daemon=True)
        thread.start()
        thread.join(120)
        assert not thread.is_alive(), "the pool did not finish in 120 s"
    finally:
        unregister_controller("dying")
    assert (files / "marker").exists(), "no worker was killed: the test tested nothing"
    got, want = box["res"]["dying"].frame(), expected["dying"].frame()
    pd.testing.assert_frame_equal(got, want, check_exact=True)


@pytest.mark.slow  # the quick suite's heaviest (issue 22: README command <= 5 min); CI runs -m slow
def test_a_law_that_ends_its_worker_every_time_exits_5_in_one_line(files):
    """A plug-in law calling ``os._exit(0)`` inside a pool worker: montecarlo exits 5
    (EXIT_WORKER_LOST) with one line naming the controller's runs, writes nothing, and does not
    hang (before: it waited until killed)."""
    proc = _wmrctl(
        files, "montecarlo", "s.toml", "--plugin", "dying.py", "--controllers", "dying",
        "--runs", "1001", "--workers", "2", "--out", "o", mode="exit",
    )  # fmt: skip
    assert proc.returncode == common.EXIT_WORKER_LOST == 5, proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "dying runs " in err and "worker process died twice (exit code 0" in err, err
    assert not (files / "o").exists()


def test_sigterm_to_the_group_after_a_worker_was_killed_stops_everything(tmp_path):
    """``kill -9`` one worker of a long ``montecarlo --workers 2``, then SIGTERM to the whole
    process group (what ``timeout``, CI runners and systemd send): exit 143, the one line
    ``wmrctl: terminated``, no output folder, and every process of the command gone. (Before, the
    command was stuck in Pool.terminate and only SIGKILL ended it.)"""
    psutil = pytest.importorskip("psutil")
    (tmp_path / "long.toml").write_text("[simulation]\nduration = 60.0\n")
    cmd = [sys.executable, "-m", "wmrctl", "montecarlo", "long.toml", "--runs", "4000",
           "--scheduler", "local", "--workers", "2", "--out", "o"]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=default_sigint,
    )  # fmt: skip
    seen = {}
    try:
        parent = psutil.Process(proc.pid)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and len(seen) < 2:
            for child in parent.children(recursive=True):
                seen.setdefault(child.pid, child)
            time.sleep(0.05)
        assert len(seen) >= 2, "the workers did not start"
        time.sleep(2)  # into the study
        workers = parent.children()  # (a short-lived helper process may be in ``seen``)
        assert len(workers) >= 2, workers
        workers[0].kill()
        time.sleep(2)  # the pool replaces it
        for child in parent.children(recursive=True):
            seen.setdefault(child.pid, child)
        os.killpg(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(30)
    assert proc.returncode == 143, err
    assert err.strip() == "wmrctl: terminated", err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]
    _, alive = psutil.wait_procs(list(seen.values()), timeout=30)
    assert not alive, alive


# ----------------------------------------------------------------------------------------------
# A plug-in's thread


#: The plug-in above, plus a non-daemon thread started at import that sleeps for an hour.
THREAD_PLUGIN = (
    PLUGIN
    + """
import threading
import time

threading.Thread(target=time.sleep, args=(3600,), name="plugin-sleeper").start()
"""
)


@pytest.mark.parametrize(
    ("args", "code"),
    [
        (["scenario"], 0),
        (["montecarlo", "--runs", "2", "--controllers", "nosuch", "--out", "o"], 2),
    ],
    ids=["ok", "bad-input"],
)
def test_a_plugin_thread_left_running_does_not_hang_the_command(tmp_path, args, code):
    """A plug-in that starts a non-daemon thread (sleeping an hour) at import: the command does
    its work (``scenario`` prints the whole TOML; a bad option is its one error line), warns in
    one line naming the thread, and exits at once with its own code (Python's normal exit waits
    for every such thread: the command hung)."""
    (tmp_path / "sleeper.py").write_text(THREAD_PLUGIN)
    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "--plugin", "sleeper.py", *args], cwd=tmp_path,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr
    assert lines[-1] == (
        "wmrctl: warning: exiting without waiting for 1 thread(s) left running "
        "('plugin-sleeper'), started by a plug-in"
    ), proc.stderr
    assert len(lines) == 1 + (code != 0), proc.stderr
    if code == 0:
        assert "[simulation]" in proc.stdout and proc.stdout.endswith("\n")


def test_main_called_with_arguments_leaves_the_threads_to_its_caller(capsys):
    """``main(argv)`` (a test, an embedding program) returns its code and never ends the
    caller's process, even with a non-daemon thread alive: only the program's own main (no
    argv) exits early."""
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, args=(60,), name="caller-thread")
    thread.start()
    try:
        assert main(["scenario"]) == 0
    finally:
        stop.set()
        thread.join(10)
    assert "caller-thread" not in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# Scheduler addresses


@pytest.mark.parametrize(
    "address",
    ["tcp://127.0.0.1", "tcp://host:abc", "tcp://127.0.0.1:abc/", "tcp://", "tcp://h:0",
     "tcp://h:70000", "tcp://h:8786/x", "tcp://h:８７", "tcp://[::1]"],
)  # fmt: skip
def test_a_malformed_scheduler_address_is_one_line_naming_the_option(address, tmp_path, capsys):
    """A tcp:// address without a port, with a port that is not a number in 1-65535, or with
    anything after the port is refused before any connection: make_executor raises
    SchedulerError, and the command exits 2 with one line naming --scheduler and the value
    (before: a ValueError traceback), writing nothing."""
    with pytest.raises(SchedulerError, match="^--scheduler: expected tcp://HOST:PORT"):
        make_executor(address)
    out = tmp_path / "mc"
    assert main(["montecarlo", "--runs", "2", "--scheduler", address, "--out", str(out)]) == 2
    one_line_error(capsys, "--scheduler", repr(address))
    assert not out.exists()


def test_a_malformed_scheduler_in_the_environment_names_the_variable(monkeypatch, capsys, tmp_path):
    """``WMRCTL_SCHEDULER=tcp://127.0.0.1:abc/`` with no --scheduler: one line naming the
    environment variable (the user gave no option), exit 2; a good address parses as given."""
    monkeypatch.setenv("WMRCTL_SCHEDULER", "tcp://127.0.0.1:abc/")
    out = tmp_path / "mc"
    assert main(["montecarlo", "--runs", "2", "--out", str(out)]) == 2
    one_line_error(capsys, "WMRCTL_SCHEDULER: expected tcp://HOST:PORT", "'tcp://127.0.0.1:abc/'")
    assert execution.parse_address("tcp://[::1]:8786") == "tcp://[::1]:8786"


def _server(answer):
    """A TCP server on loopback in a daemon thread: it accepts, sends ``answer`` (garbage) or
    nothing, and keeps every connection open. Returns its address and a stop function."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    listener.settimeout(0.2)
    kept = []
    done = threading.Event()

    def serve():
        while not done.is_set():
            try:
                conn, _ = listener.accept()
            except OSError:
                continue
            kept.append(conn)
            if answer:
                conn.sendall(answer)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()

    def stop():
        done.set()
        thread.join(5)
        for c in kept:
            c.close()
        listener.close()

    return f"tcp://127.0.0.1:{listener.getsockname()[1]}", stop


@pytest.mark.parametrize(
    ("answer", "said"),
    [
        (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" * 8, "is not a Dask scheduler"),
        (b"", "did not answer as a Dask scheduler within 1 s"),
    ],
    ids=["garbage", "silent"],
)
def test_a_server_that_is_not_a_dask_scheduler_is_one_line(
    answer, said, monkeypatch, tmp_path, capsys
):
    """A port where a non-Dask server answers garbage (Dask read it as a frame of 3 EiB: a
    MemoryError traceback) or accepts and stays silent (a hang): exit 2 within the connection
    timeout (1 s here), one line naming the address, nothing written."""
    pytest.importorskip("distributed")
    monkeypatch.setattr(execution, "CONNECT_TIMEOUT", 1.0)
    address, stop = _server(answer)
    out = tmp_path / "mc"
    box = {}

    def run():
        box["code"] = main(["montecarlo", "--runs", "2", "--scheduler", address, "--out", str(out)])

    try:
        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        thread.join(60)
        assert not thread.is_alive(), "the command did not give up on the server in 60 s"
    finally:
        stop()
    assert box["code"] == 2
    one_line_error(capsys, f"--scheduler: {address} {said}")
    assert not out.exists()
