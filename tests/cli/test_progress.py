"""Commands that show life (issue 18, item 17).

On a terminal, every command that can take more than a few seconds (simulate, compare, animate,
linearize, report) prints ``wmrctl: [12.3 s] <phase> …`` lines on stderr: the time since the
command started and what it does now, one line as each run finishes, and a last ``done``. When
stderr is not a terminal (a log file, a pipe, a test) or with ``--quiet`` it prints none of them,
so stderr holds only errors and warnings, as before.
"""

import io
import os
import re
import subprocess
import sys

import pytest

from wmrctl.cli import common
from wmrctl.cli import main as cli

SHORT = "[simulation]\nduration = 1.0\n"
LINE = re.compile(r"^wmrctl: \[\d+\.\d s\] \S")


@pytest.fixture()
def short_file(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def _run_with_stderr_on_a_pty(argv, cwd):
    """Run ``python -m wmrctl argv`` with stderr on a pseudo-terminal, stdout on a pipe."""
    pty = pytest.importorskip("pty")
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "wmrctl", *argv], cwd=cwd, stdout=subprocess.PIPE,
        stderr=slave, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal (Linux)
            break
        if not data:
            break
        chunks.append(data)
    out, _ = proc.communicate(timeout=300)  # stdout is a few lines: it cannot fill the pipe
    os.close(master)
    return proc.returncode, out.decode(), b"".join(chunks).decode().replace("\r\n", "\n")


COMPARE = ["compare", "short.toml", "--engine", "direct", "--out", "o"]


def test_compare_on_a_terminal_shows_each_phase_with_its_time(tmp_path, short_file):
    """compare with stderr on a pseudo-terminal prints the phases (simulating the controllers,
    each run done, writing, done), every line `wmrctl: [t s] ...`; stdout keeps the table."""
    code, out, err = _run_with_stderr_on_a_pty(COMPARE, tmp_path)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert lines and all(LINE.match(line) for line in lines), lines
    text = "\n".join(lines)
    assert "simulating fuzzy, backstepping (direct engine, 1 s) …" in text
    assert "1 of 2 runs done" in text and "2 of 2 runs done" in text
    assert "writing files and figures …" in text and lines[-1].endswith("] done")
    assert "wmrctl" not in out.split("wrote")[0] and "wrote o/" in out


def test_no_progress_without_a_terminal_or_with_quiet(tmp_path, short_file):
    """The same command with stderr on a pipe prints nothing on stderr; on a terminal with
    --quiet nothing either."""
    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", *COMPARE], cwd=tmp_path, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0 and proc.stderr == ""
    code, _, err = _run_with_stderr_on_a_pty([*COMPARE[:-1], "o2", "--quiet"], tmp_path)
    assert code == 0 and err.strip() == ""


COMMANDS = {
    "simulate": ("simulate {s} --engine direct --out {o}", "writing files"),
    "animate": ("animate {s} --engine direct --out {o}.gif", "drawing the"),
    # One controller studied (linearize) or the paper's pair only (report): kept short.
    "linearize": (
        "linearize {s} --quick --controllers backstepping --out {o}",
        "study 4: sampled data",
    ),
    "report": (
        "report {s} --quick --engine direct --no-linearization --controllers backstepping "
        "--out {o}",
        "figures",
    ),
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_long_command_shows_life_on_a_terminal(
    tmp_path, short_file, capsys, monkeypatch, command
):
    """simulate, animate, linearize and report print timed phase lines when stderr is a
    terminal (here: said to be one), ending with `done`. Without a terminal they print none:
    `test_no_progress_without_a_terminal_or_with_quiet`, and every test that asserts stderr."""
    argv, phase = COMMANDS[command]
    argv = [a.format(s=short_file, o=tmp_path / "o") for a in argv.split()]
    monkeypatch.setattr(common, "_is_terminal", lambda stream: True)
    assert cli.main(argv) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and all(LINE.match(line) for line in lines), lines
    assert any(phase in line for line in lines) and lines[-1].endswith("] done"), lines


def test_progress_is_off_when_stderr_is_not_a_terminal(monkeypatch):
    """`common.progress` gives None for a stream that is no terminal (or has no isatty), and a
    Progress for a terminal unless quiet."""
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert common.progress(quiet=False) is None

    class Tty(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stderr", Tty())
    assert isinstance(common.progress(quiet=False), common.Progress)
    assert common.progress(quiet=True) is None


def test_the_run_counter_counts_every_run():
    """The execution layer's callback adds the runs of each finished task: `k of n` lines."""
    stream = io.StringIO()
    say = common.Progress(stream)
    step = say.counter("runs", 3)
    step(1)
    step(2)
    lines = stream.getvalue().splitlines()
    assert [line.split("] ", 1)[1] for line in lines] == ["1 of 3 runs done", "3 of 3 runs done"]
