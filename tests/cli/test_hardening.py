"""Hostile inputs and failure modes: every failure is loud, one line, and leaves no half output.

Three groups: bad scenarios at the command line (exit 2, one line naming file and key, nothing
written), output-folder safety (``--force`` limits, atomic folders under SIGTERM/SIGKILL, races,
write errors), and numerical honesty (a dt too large for the gains, an inaccurate integration
and a divergence are never reported as good results). ``tests/README.md`` lists every case.
"""

import errno
import glob
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
import scipy.linalg

import wmrctl
from wmrctl.cli import common
from wmrctl.cli import main as cli
from wmrctl.controllers.scenarios import load_scenario, parse_scenario
from wmrctl.engines.checks import INTEGRATION_TOLERANCE, integration_error, preflight
from wmrctl.output import MARKER, OutputError, staged_folder
from wmrctl.scenario import ScenarioError, with_overrides
from wmrctl.systems.stability import RHO_TOLERANCE, error_map, sampled_stability

from ..helpers import default_sigint

SHORT = "[simulation]\nduration = 2.0\n"


def _cli(tmp_path, capsys, text, *args, command="simulate"):
    """Run ``wmrctl <command> <file> --out <tmp>/out`` in-process; return code, stderr, out."""
    path = tmp_path / "hostile.toml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    out = tmp_path / "out"
    code = cli.main([command, str(path), "--out", str(out), "--engine", "direct", *args])
    return code, capsys.readouterr().err, out


# --------------------------------------------------------------------------------------------------
# Bad scenarios: exit 2, one line naming the file and the key, nothing written

HOSTILE = [
    ("[simulation]\nduration = 1e308\ndt = 1e-308\n", "duration", "overflowing duration / dt"),
    ("[simulation]\nduration = 1e6\ndt = 1e-6\n", "MAX_SAMPLES", "1e12 samples"),
    ("[simulation]\nduration = 1e-12\ndt = 1.0\n", "shorter than one sample", "zero samples"),
    ("[simulation]\nsubsteps = 100000000000000000000\n", "substeps", "huge substeps"),
    ("[disturbance]\nkind = 'noise'\ncomponents = 100000000\n", "components", "huge noise"),
    ("a = " + "[" * 2000 + "]" * 2000 + "\n", "nested too deeply", "deep nesting"),
    ("[simulation]\ninitial_pose = [1e308, 0, 0]\n", "initial_pose", "far initial pose"),
    ("[simulation]\ninitial_pose = [0, 0, 1e300]\n", "initial_pose", "frozen heading"),
    ("[reference]\nkind = 'circle'\nradius = 1e308\n", "[reference]", "infinite circle"),
    ("[reference]\nkind = 'circle'\nradius = 2e6\n", "+-1e+06 world", "circle too large"),
    ("[reference]\nperiod = 1e-300\n", "not finite", "infinite lemniscate speed"),
    ("[reference]\nkind = 'line'\nspeed = 1e300\n", "[reference]", "line speed 1e300"),
    (
        "[reference]\nkind = 'waypoints'\npoints = [[0, 0], [5e-324, 0], [1, 1]]\n",
        "[reference]",
        "collapsing knots",
    ),
    (
        "[reference]\nkind = 'waypoints'\npoints = [[0, 0], [1e308, 0], [-1e308, 1]]\n",
        "cannot build the reference",
        "overflowing chords",
    ),
    ("[reference]\nkind = 'waypoints'\npoints = [[0, 0], [0, 0], [1, 1]]\n", "equal", "repeat"),
    ("[fuzzy]\ngamma = 'fast'\n", "gamma", "string for an array"),
    ("[simulation]\ndt = nan\n", "dt", "nan"),
    ("[simulation]\nduration = 1979-05-27\n", "duration", "a date"),
    (b"\xff\xfe[simulation]\n", "not UTF-8", "binary file"),
    ("[simulation\n", "invalid TOML", "broken TOML"),
]


@pytest.mark.parametrize(("text", "needle", "_case"), HOSTILE, ids=[h[2] for h in HOSTILE])
def test_hostile_scenario_is_one_line_exit_2_and_writes_nothing(
    tmp_path, capsys, text, needle, _case
):
    """Each hostile scenario exits 2 with one stderr line naming the file and the problem, before
    any simulation, and leaves no output folder."""
    code, err, out = _cli(tmp_path, capsys, text)
    assert code == cli.EXIT_BAD_INPUT
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "hostile.toml" in lines[0] and needle in lines[0], lines[0]
    assert not out.exists()
    assert not glob.glob(str(tmp_path / ".out.*"))


def test_a_scenario_path_that_is_a_folder_is_a_clear_error(tmp_path, capsys):
    """A folder given as the scenario file is reported by name, exit 2."""
    code = cli.main(["simulate", str(tmp_path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and str(tmp_path) in err and len(err.strip().splitlines()) == 1


def test_hostile_scenario_from_the_console_script_has_no_traceback(tmp_path):
    """Through the real console entry point (a subprocess), an infinite reference is one line on
    stderr with exit code 2 and no traceback, not a crash deep inside the loop."""
    path = tmp_path / "wild.toml"
    path.write_text("[reference]\nkind = 'circle'\nradius = 1e308\n")
    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "compare", str(path), "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_simulate_api_rejects_a_non_finite_reference():
    """The library is as loud as the command line: simulate() raises ScenarioError naming
    [reference] for a reference that overflows, instead of a 'diverged' run or an FLC NaN error."""
    scenario = parse_scenario("[reference]\nperiod = 1e-300\n")
    with pytest.raises(ScenarioError, match=r"\[reference\].*not finite"):
        wmrctl.simulate(scenario, "fuzzy", engine="direct")
    preflight(load_scenario())  # the paper's reference is fine


# --------------------------------------------------------------------------------------------------
# Output folders


@pytest.fixture()
def short_file(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def _sim(short_file, out, *extra):
    return cli.main(
        ["simulate", str(short_file), "--controller", "backstepping", "--engine", "direct",
         "--out", str(out), *extra]
    )  # fmt: skip


def test_out_refuses_a_non_empty_folder_and_force_replaces_a_wmrctl_one(tmp_path, short_file):
    """A second run into the same folder exits 2 and leaves it as it was; with --force it
    replaces the folder as a whole (no file of the old run survives)."""
    out = tmp_path / "o"
    assert _sim(short_file, out) == 0
    (out / "extra.txt").write_text("from the first run")
    before = sorted(p.name for p in out.iterdir())
    assert _sim(short_file, out) == 2
    assert sorted(p.name for p in out.iterdir()) == before
    assert _sim(short_file, out, "--force") == 0
    assert not (out / "extra.txt").exists() and (out / MARKER).is_file()


def test_force_never_replaces_a_folder_wmrctl_did_not_write(tmp_path, short_file, capsys):
    """--force refuses a non-empty folder without the wmrctl marker (a user's folder), exit 2,
    its files untouched."""
    mine = tmp_path / "papers"
    mine.mkdir()
    (mine / "draft.tex").write_text("precious")
    assert _sim(short_file, mine, "--force") == 2
    assert "not written by wmrctl" in capsys.readouterr().err
    assert (mine / "draft.tex").read_text() == "precious"


@pytest.mark.parametrize("target", [".", ".."])
def test_force_never_replaces_the_current_folder_or_its_parents(
    tmp_path, short_file, capsys, monkeypatch, target
):
    """`--out . --force` (or ..) would delete the folder the user works in: refused, exit 2, even
    when it carries the wmrctl marker."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("keep me")
    (work / MARKER).write_text("")
    monkeypatch.chdir(work)
    assert _sim(short_file, target, "--force") == 2
    assert "current folder" in capsys.readouterr().err
    assert (work / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("kind", ["file", "through-a-file"])
def test_out_that_is_or_goes_through_a_file_is_one_line(tmp_path, short_file, capsys, kind):
    """--out naming a file, or a path below a file, exits 2 with one line; no traceback."""
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    out = blocker if kind == "file" else blocker / "sub" / "out"
    assert _sim(short_file, out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "blocker" in err


def test_bad_out_is_refused_before_the_simulation(tmp_path, short_file, monkeypatch):
    """A refused --out is reported at once, not after a long simulation: the runner is never
    called."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "f").write_text("x")

    def boom(*args, **kwargs):
        raise AssertionError("simulated although --out is refused")

    monkeypatch.setattr(common, "run_controllers", boom)
    assert _sim(short_file, out) == 2


def test_output_folder_gets_the_usual_permissions(tmp_path, short_file):
    """The staged folder (mkdtemp: mode 0700) is given 0777 minus the umask, as mkdir would."""
    out = tmp_path / "o"
    assert _sim(short_file, out) == 0
    umask = os.umask(0)
    os.umask(umask)
    assert (out.stat().st_mode & 0o777) == (0o777 & ~umask)


def test_a_folder_filled_during_the_run_is_not_overwritten(tmp_path):
    """If another process fills the destination while this run writes, the rename refuses
    (OutputError), the other process's files stay, and no staging folder is left."""
    dest = tmp_path / "o"
    with pytest.raises(OutputError, match="another process"):
        with staged_folder(dest) as stage:
            (stage / "metrics.csv").write_text("mine")
            dest.mkdir()
            (dest / "theirs.csv").write_text("theirs")
    assert (dest / "theirs.csv").read_text() == "theirs"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_write_error_is_one_line_and_leaves_nothing(tmp_path, short_file, capsys, monkeypatch):
    """A full disk (ENOSPC while writing a figure) exits 2 with one line naming the folder; the
    half-written folder is removed."""
    from wmrctl.reporting import plots

    def full(fig, path, dpi=120):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(plots, "save", full)
    out = tmp_path / "o"
    assert _sim(short_file, out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "No space left" in err and str(out.name) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.toml"]


def _start_and_kill_while_writing(tmp_path, sig, attempts=3):
    """Start a run, wait until its staged folder holds a file, then send ``sig``.

    On a loaded machine this test process may be scheduled out between seeing the file and
    sending the signal for as long as the run takes to finish writing: the run then completes
    (exit 0, a complete folder) before the signal arrives. That is the test's race, not the
    command's: the folder is removed and the run started again (up to ``attempts`` times).
    """
    scenario = tmp_path / "long.toml"
    scenario.write_text("[simulation]\nduration = 20.0\n")
    for _ in range(attempts):
        proc = subprocess.Popen(
            [sys.executable, "-m", "wmrctl", "simulate", str(scenario), "--controller",
             "backstepping", "--engine", "direct", "--out", str(tmp_path / "o")],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            preexec_fn=default_sigint,
        )  # fmt: skip
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            staged = glob.glob(str(tmp_path / ".o.partial-*"))
            if staged and os.listdir(staged[0]):
                proc.send_signal(sig)
                break
            if proc.poll() is not None:
                pytest.fail("the run finished before it could be killed")
            time.sleep(0.002)
        _, err = proc.communicate(timeout=60)
        if proc.returncode == 0 and (tmp_path / "o" / MARKER).is_file():
            shutil.rmtree(tmp_path / "o")  # finished before the signal arrived: again
            continue
        return proc.returncode, err
    pytest.fail(f"the run finished before the signal arrived, {attempts} times")


@pytest.mark.parametrize(
    ("sig", "code", "line"),
    [(signal.SIGTERM, 143, "wmrctl: terminated"), (signal.SIGINT, 130, "wmrctl: interrupted")],
    ids=["SIGTERM", "SIGINT"],
)
def test_sigterm_or_ctrl_c_while_writing_leaves_no_half_written_csv(tmp_path, sig, code, line):
    """SIGTERM or Ctrl-C in the middle of writing the outputs: exit 143 / 130, one line, no
    destination folder and no staging folder (SIGTERM is made to unwind like Ctrl-C)."""
    returncode, err = _start_and_kill_while_writing(tmp_path, sig)
    assert returncode == code and err.strip() == line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]


@pytest.mark.slow  # the quick suite's heaviest (issue 22: README command <= 5 min); CI runs -m slow
def test_sigkill_while_writing_leaves_no_destination_and_the_next_run_cleans_up(tmp_path):
    """SIGKILL cannot be handled: the destination never appears (only a complete folder is
    renamed into place), a hidden staging folder of the dead process remains, and the next run
    into the same destination removes it and writes a complete folder."""
    code, _ = _start_and_kill_while_writing(tmp_path, signal.SIGKILL)
    assert code == -signal.SIGKILL
    assert not (tmp_path / "o").exists()
    assert glob.glob(str(tmp_path / ".o.partial-*"))
    short = tmp_path / "short.toml"
    short.write_text(SHORT)
    assert _sim(short, tmp_path / "o") == 0
    assert not glob.glob(str(tmp_path / ".o.partial-*"))
    ts = pd.read_csv(tmp_path / "o" / "timeseries.csv")
    assert len(ts) == 201


# --------------------------------------------------------------------------------------------------
# A closed pipe (``wmrctl compare ... | head -1``): a quiet exit 141, the output folder complete

ONE_SECOND = "[simulation]\nduration = 1.0\n"

# Every command that prints, cheap enough for the quick suite, and the files its folder must
# hold. `{s}` is the scenario file, `{o}` the output. The others (report, linearize, animate)
# print through the same main() and run in `-m slow`.
PRINTING = [
    pytest.param("scenario {s}", None, id="scenario"),
    pytest.param(
        "scenario {s} --reference circle --disturbance noise --plant mujoco", None,
        id="scenario-template",
    ),
    pytest.param(
        "simulate {s} --out {o} --engine direct", ("timeseries.csv", "metrics.csv", "commands.png"),
        id="simulate",
    ),
    pytest.param(
        "compare {s} --out {o} --engine direct", ("timeseries_fuzzy.csv", "metrics.csv"),
        id="compare", marks=pytest.mark.slow,  # issue 22: the quick suite <= 5 min
    ),
    pytest.param(
        "montecarlo {s} --runs 2 --out {o}", ("runs.csv", "summary.csv", "distributions.png"),
        id="montecarlo", marks=pytest.mark.slow,  # issue 22: the quick suite <= 5 min
    ),
    pytest.param(
        "tune {s} --controller backstepping --budget 5 --population 5 --training-runs 1 --out {o}",
        ("tuned.toml", "history.csv", "convergence.png"), id="tune",
    ),
    pytest.param(
        "report {s} --quick --quiet --no-linearization --out {o}", ("README.md",), id="report",
        marks=pytest.mark.slow,
    ),
    pytest.param(
        "linearize {s} --quick --quiet --out {o}", ("README.md",), id="linearize",
        marks=pytest.mark.slow,
    ),
    pytest.param("animate {s} --out {o}.gif", (), id="animate", marks=pytest.mark.slow),
]  # fmt: skip


def _run_into_closed_pipe(tmp_path, command, close_stderr=False):
    """Run ``python -m wmrctl <command>`` with stdout (and stderr) a pipe whose reader has
    closed it before the command starts: every write gets EPIPE, deterministically."""
    scenario = tmp_path / "one.toml"
    scenario.write_text(ONE_SECOND)
    argv = command.format(s=scenario, o=tmp_path / "o").split()
    read, write = os.pipe()
    os.close(read)
    err_file = tmp_path / "stderr.txt"
    try:
        with open(err_file, "w") as err:
            proc = subprocess.run(
                [sys.executable, "-m", "wmrctl", *argv], stdin=subprocess.DEVNULL, stdout=write,
                stderr=write if close_stderr else err, timeout=600,
            )  # fmt: skip
    finally:
        os.close(write)
    return proc.returncode, err_file.read_text()


def _complete(tmp_path, files):
    """The output folder is in place with the files it documents, and nothing half-written
    (no staging folder) beside it."""
    out = tmp_path / "o"
    if files == ():  # animate: one file
        assert (tmp_path / "o.gif").stat().st_size > 0
        return
    assert (out / MARKER).is_file()
    for name in files:
        assert (out / name).stat().st_size > 0, name
    assert not glob.glob(str(tmp_path / ".o.*"))


@pytest.mark.parametrize(("command", "files"), PRINTING)
def test_a_closed_stdout_is_a_quiet_exit_141_after_a_complete_folder(tmp_path, command, files):
    """Every command that prints, its stdout closed by the reader: exit 141 (128 + SIGPIPE, as
    a shell reports for a tool SIGPIPE killed), nothing on stderr (no BrokenPipeError
    traceback, no "Exception ignored" at interpreter exit), and its output folder complete:
    the commands print only after the folder is in place."""
    code, err = _run_into_closed_pipe(tmp_path, command)
    assert (code, err) == (common.EXIT_SIGPIPE, "")
    if files is not None:
        _complete(tmp_path, files)


@pytest.mark.slow  # the quick suite's heaviest (issue 22: README command <= 5 min); CI runs -m slow
def test_a_closed_stdout_and_stderr_keep_the_exit_codes_of_errors(tmp_path):
    """With stdout and stderr both closed (``2>&1 | head``): a run is still a quiet 141 with
    its folder complete, and bad input is still exit 2 (its one line has nowhere to go; it is
    dropped, not turned into a traceback or another code)."""
    code, _ = _run_into_closed_pipe(tmp_path, "compare {s} --out {o} --engine direct", True)
    assert code == common.EXIT_SIGPIPE
    _complete(tmp_path, ("metrics.csv", "commands.png"))
    code, _ = _run_into_closed_pipe(tmp_path, "scenario {s} --reference spiral", True)
    assert code == common.EXIT_BAD_INPUT
    code, _ = _run_into_closed_pipe(tmp_path, "compare {s} --out {o}", True)
    assert code == common.EXIT_BAD_INPUT  # {o} now holds an earlier output: refused


def test_a_closed_stdout_before_a_bad_input_error_still_says_it_on_stderr(tmp_path):
    """Bad input with stdout closed (``wmrctl scenario --reference spiral | head``): exit 2
    and the one line on stderr, as without the pipe."""
    code, err = _run_into_closed_pipe(tmp_path, "scenario {s} --reference spiral")
    assert code == common.EXIT_BAD_INPUT
    assert len(err.strip().splitlines()) == 1 and "--reference" in err


def test_progress_on_a_closed_stderr_goes_quiet_and_the_command_carries_on(monkeypatch):
    """A progress printer whose stderr reader has gone (``wmrctl report 2>&1 | head -3``)
    drops that message and every later one without raising: a progress line is not a result,
    and an OSError inside the staged folder would read as "cannot write --out"."""
    writes = []

    class ClosedPipe:
        def write(self, text):
            writes.append(text)
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(errno.EPIPE, "Broken pipe")

        def isatty(self):  # progress lines are printed to a terminal only
            return True

    monkeypatch.setattr(sys, "stderr", ClosedPipe())
    say = common.progress(quiet=False)
    say("simulating")
    say("writing figures")
    assert len(writes) == 1  # tried once, then quiet
    common.warn("wmrctl: a warning with nowhere to go")  # dropped, no exception


# --------------------------------------------------------------------------------------------------
# Numerical honesty


def test_error_map_of_the_python_control_loop_is_the_sampled_linear_error_dynamics():
    """On a circle (constant v_r, w_r) the linearised one-sample error map that wmrctl.stability
    extracts from the python-control loop equals the textbook sampled-data model: eq. (5)
    linearised at zero error, ZOH-discretised (Φ, Γ from one matrix exponential), closed with the
    linearised backstepping law. This ties the check to the physics, independently of the code."""
    vr = wr = 2 * np.pi / 20
    kx, ky, kt = 1.0, 10.0, 3.0
    # Tolerances: finite differences (~1e-8) and, at large dt, RK4's O((w h)^4) error.
    for dt, tol in ((0.01, 1e-7), (0.3, 1e-6), (1.0, 1e-5)):
        scenario = with_overrides(
            load_scenario(),
            {"simulation.dt": dt, "simulation.duration": 20 * dt, "plant.uncertainty": 0.0,
             "disturbance": {"kind": "none"},
             "reference": {"kind": "circle", "radius": 1.0, "period": 20.0}},
        )  # fmt: skip
        A0 = np.array([[0, wr, 0], [-wr, 0, vr], [0, 0, 0]])
        B0 = np.array([[-1, 0], [0, 0], [0, -1.0]])
        K = np.array([[kx, 0, 0], [0, vr * ky, vr * kt]])
        big = np.zeros((5, 5))
        big[:3, :3], big[:3, 3:] = A0, B0
        E = scipy.linalg.expm(big * dt)
        expected = E[:3, :3] + E[:3, 3:] @ K
        for k in (3, 11):
            np.testing.assert_allclose(error_map(scenario, "backstepping", k), expected, atol=tol)


def test_a_gain_that_overshoots_in_one_sample_is_found_unstable():
    """On a line (w_r = 0) e_x decouples: the nominal robot (the check's operating point, Δ = 0
    even though the scenario has Δ = 0.1) realises v = v_r + k_x e_x, so sampled
    e_{k+1} = (1 − k_x dt) e_k. k_x dt = 3 gives the eigenvalue −2 (ρ = 2: errors flip sign and
    grow each sample), k_x dt = 0.5 gives 0.5 (stable)."""
    base = with_overrides(
        load_scenario(),
        {
            "simulation.dt": 0.1,
            "simulation.duration": 5.0,
            "reference": {"kind": "line"},
        },
    )
    assert base.plant.uncertainty != 0  # ignored: the map is of the nominal loop
    for kx, expected in ((30.0, -2.0), (5.0, 0.5)):
        scenario = with_overrides(base, {"backstepping.kx": kx})
        eig = np.linalg.eigvals(error_map(scenario, "backstepping", 10))
        assert np.min(np.abs(eig - expected)) < 1e-6
        st = sampled_stability(scenario, "backstepping")
        assert st.stable == (abs(expected) <= 1 + RHO_TOLERANCE)


@pytest.mark.parametrize(("controller", "dt"), [("fuzzy", 1.0), ("backstepping", 1.5)])
def test_dt_too_large_for_the_gains_is_not_reported_as_ok(controller, dt):
    """The paper's scenario at dt = 1 s (fuzzy) or 1.5 s (backstepping) stays bounded (the FLCs
    saturate) and used to come out 'ok' with metrics; now its status is 'unstable', the message
    names the spectral radius of the nominal loop, and at the paper's dt = 0.01 s the same loop
    is ok."""
    bad = with_overrides(load_scenario(), {"simulation.dt": dt})
    result = wmrctl.simulate(bad, controller, engine="direct")
    assert result.status == "unstable" and not result.ok
    assert "spectral radius" in result.message and result.checks["rho_max"] > 1.0
    assert "nominal loop" in result.message
    good = wmrctl.simulate(
        with_overrides(load_scenario(), {"simulation.duration": 5.0}), controller, engine="direct"
    )
    assert good.status == "ok" and good.checks["rho_max"] < 1.0


def test_unstable_run_exits_3_with_its_files_written(tmp_path, capsys):
    """At the command line an unstable run exits 3, says why on stderr (one line per run), and
    still writes its files with status = unstable in metrics.csv."""
    code, err, out = _cli(tmp_path, capsys, "[simulation]\ndt = 1.0\n", "--controller", "fuzzy")
    assert code == cli.EXIT_DIVERGED
    assert "unstable" in err.lower() and len(err.strip().splitlines()) == 1
    assert pd.read_csv(out / "metrics.csv").loc[0, "status"] == "unstable"


def test_inaccurate_integration_is_flagged_and_more_substeps_fix_it():
    """dt = 0.5 s with a single RK4 step per sample: the per-sample plant error against solve_ivp
    exceeds the tolerance and the run is 'inaccurate'; 16 substeps bring it below 1e-7."""
    base = with_overrides(load_scenario(), {"simulation.dt": 0.5, "simulation.duration": 30.0})
    coarse = wmrctl.simulate(with_overrides(base, {"simulation.substeps": 1}), "backstepping",
                             engine="direct")  # fmt: skip
    assert coarse.status == "inaccurate" and "substeps" in coarse.message
    assert coarse.checks["integration_error"] > INTEGRATION_TOLERANCE
    fine = wmrctl.simulate(with_overrides(base, {"simulation.substeps": 16}), "backstepping",
                           engine="direct")  # fmt: skip
    assert fine.status == "ok" and fine.checks["integration_error"] < 1e-7


def test_integration_check_compares_with_solve_ivp_on_the_papers_grid(short):
    """On the paper's grid the checked per-sample plant error is ~1e-13: far below tolerance."""
    result = wmrctl.simulate(short, "fuzzy", engine="direct", checks=False)
    err, at = integration_error(short, result.timeseries)
    assert 0.0 < err < 1e-10 and np.isfinite(at)


def test_diverged_run_has_nan_metrics_blanked_samples_and_an_explanation():
    """A gain of 1e150 throws the robot 1e147 m in one sample: status diverged, every metric NaN,
    samples from the divergence on blanked (figures keep sane axes), the message explains it,
    and no RuntimeWarning escapes (pytest turns warnings into errors here)."""
    scenario = with_overrides(load_scenario(), {"simulation.duration": 2.0, "fuzzy.kv": 1e150})
    result = wmrctl.simulate(scenario, "fuzzy", engine="direct")
    assert result.status == "diverged"
    assert all(np.isnan(v) for k, v in result.metrics.items() if k not in ("controller", "status"))
    ts = result.timeseries
    assert np.isfinite(ts["x"].iloc[0]) and ts.drop(columns="time").iloc[1:].isna().all().all()
    assert "exceeds the bound" in result.message and "UNSTABLE" in result.message
