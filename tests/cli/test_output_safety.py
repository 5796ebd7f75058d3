"""Output destinations that are unsafe or unwritable (issue 18, items 0d and 8).

``--force`` never replaces a folder holding the home folder, the current folder or a mount point,
even one carrying the wmrctl marker; the current folder is never written, even empty (``--out .``,
``--out ''``); a replacement that fails half-way puts the old folder back and leaves no trash
folder; and every destination that cannot be written (a symlink loop, a path through a file, a
parent that cannot be created) is refused in one line before any simulation, on every command
that writes (a folder or animate's GIF).
"""

import os
import re

import pytest

from wmrctl import output
from wmrctl.cli import common
from wmrctl.cli import main as cli
from wmrctl.output import MARKER, OutputError, check_destination, staged_folder

SHORT = "[simulation]\nduration = 1.0\n"


def _marked(path, files=("metrics.csv",)):
    path.mkdir(parents=True, exist_ok=True)
    (path / MARKER).write_text("")
    for name in files:
        (path / name).write_text("old")
    return path


def _no_run(monkeypatch):
    """Make any simulation fail the test: a refusal must come before the runs."""

    def boom(*args, **kwargs):
        raise AssertionError("simulated although --out is refused")

    monkeypatch.setattr(common, "run_controllers", boom)
    from wmrctl.analysis import studies

    monkeypatch.setattr(studies, "run_all", boom)


def test_force_never_replaces_a_marked_folder_that_contains_home(tmp_path, monkeypatch):
    """A marker copied into a folder above $HOME does not let --force delete the home folder."""
    top = _marked(tmp_path / "top")
    home = top / "users" / "me"
    home.mkdir(parents=True)
    (home / "thesis.tex").write_text("precious")
    monkeypatch.setenv("HOME", str(home))
    with pytest.raises(OutputError, match="home folder or contains it"):
        check_destination(top, force=True)
    assert (home / "thesis.tex").read_text() == "precious"


def test_force_never_replaces_a_folder_with_a_mount_point_inside(tmp_path, monkeypatch):
    """A marked folder with a file system mounted below it (read from /proc/self/mounts) is
    refused with --force: the replacement would delete another disk's files."""
    top = _marked(tmp_path / "top")
    (top / "disk").mkdir()
    monkeypatch.setattr(output, "_mount_points", lambda: [top.resolve() / "disk"])
    with pytest.raises(OutputError, match="contains the mount point"):
        check_destination(top, force=True)


def test_a_mount_point_is_never_written_even_empty(tmp_path, monkeypatch):
    """An (empty) mount point as --out is refused up front: a rename cannot replace it."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    real_ismount = os.path.ismount
    monkeypatch.setattr(os.path, "ismount", lambda p: os.fspath(p) == str(mnt) or real_ismount(p))
    with pytest.raises(OutputError, match="is a mount point"):
        check_destination(mnt)


def test_the_mounts_table_is_read_with_its_escapes():
    """The mount points of this machine include the root, and blanks are unescaped (\\040)."""
    points = output._mount_points()
    if not points:
        pytest.skip("no /proc/self/mounts on this system")
    from pathlib import Path

    assert Path("/") in points
    assert not any("\\040" in str(p) for p in points)


@pytest.mark.parametrize("target", [".", ""])
def test_the_current_folder_is_never_written_even_empty(tmp_path, monkeypatch, capsys, target):
    """`--out .` in an empty folder (or `--out ''`) exits 2 in one line before any run; the
    folder is untouched (it was replaced by a fresh one: the caller's shell then sat in a
    deleted folder, and the command said "wrote /")."""
    work = tmp_path / "work"
    work.mkdir()
    inode = work.stat().st_ino
    monkeypatch.chdir(work)
    _no_run(monkeypatch)
    assert cli.main(["simulate", "--out", target]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--out" in err
    assert work.stat().st_ino == inode and not any(work.iterdir())


def test_a_failed_swap_puts_the_old_folder_back_and_leaves_no_trash(tmp_path, monkeypatch):
    """If renaming the new folder into place fails after the old one was moved aside, the old
    folder is back at its place, whole, and no `.o.old-*` (nor `.o.partial-*`) folder remains."""
    dest = _marked(tmp_path / "o")
    real_replace = os.replace

    def failing(src, dst):
        if ".partial-" in os.fspath(src):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OutputError, match="No space left"):
        with staged_folder(dest, force=True) as stage:
            (stage / "metrics.csv").write_text("new")
    assert (dest / "metrics.csv").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_failed_move_aside_leaves_no_trash(tmp_path, monkeypatch):
    """If even moving the old folder aside fails, nothing changes and no empty `.o.old-*`
    folder is left behind (it was)."""
    dest = _marked(tmp_path / "o")
    real_replace = os.replace

    def failing(src, dst):
        if os.fspath(src) == str(dest.resolve()):
            raise OSError(16, "Device or resource busy")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OutputError, match="busy"):
        with staged_folder(dest, force=True) as stage:
            (stage / "metrics.csv").write_text("new")
    assert (dest / "metrics.csv").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_failed_merge_entry_keeps_its_old_version(tmp_path, monkeypatch):
    """A merge whose rename of one entry fails keeps that entry's old version in place (it was
    moved to the trash and deleted with it)."""
    dest = _marked(tmp_path / "reports", ("README.md", "theirs.md"))
    real_replace = os.replace

    def failing(src, dst):
        if ".partial-" in os.fspath(src) and os.fspath(src).endswith("README.md"):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OutputError):
        with staged_folder(dest, force=True, merge=True) as stage:
            (stage / "README.md").write_text("new")
    assert (dest / "README.md").read_text() == "old"
    assert (dest / "theirs.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]


def _bad_outs(tmp_path):
    loop_a, loop_b = tmp_path / "loop_a", tmp_path / "loop_b"
    loop_a.symlink_to(loop_b)
    loop_b.symlink_to(loop_a)
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    return {
        "symlink loop": (loop_a, "symlink loop"),
        "below a symlink loop": (loop_a / "sub", "symlink loop"),
        "below a file": (blocker / "sub", "not a folder|does not exist"),
        "in /proc": ("/proc/wmrctl-test/x", "cannot create|does not exist"),
    }


COMMANDS = {
    "simulate": ["simulate", "{s}", "--out", "{o}"],
    "compare": ["compare", "{s}", "--out", "{o}"],
    "linearize": ["linearize", "{s}", "--quick", "--out", "{o}"],
    "report": ["report", "{s}", "--quick", "--no-linearization", "--out", "{o}"],
    # Below the case's path: a GIF is one file, so the loop or file is a folder above it.
    "animate": ["animate", "{s}", "--out", "{o}/anim.gif"],
    "montecarlo": ["montecarlo", "{s}", "--runs", "2", "--out", "{o}"],
    "sweep": ["sweep", "{s}", "--grid", "fuzzy.kv=1,2", "--out", "{o}"],
}


CASES = ["symlink loop", "below a symlink loop", "below a file", "in /proc"]


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unwritable_out_is_one_line_before_any_run(tmp_path, monkeypatch, capsys, command, case):
    """Each command that writes refuses an --out it cannot write (a symlink loop was a
    RuntimeError traceback; /proc/x and a path below a file failed only after the runs) in
    one line naming --out, exit 2, without starting a simulation."""
    if case == "in /proc" and not os.path.isdir("/proc"):
        pytest.skip("no /proc")
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT)
    out, expected = _bad_outs(tmp_path)[case]
    _no_run(monkeypatch)
    from wmrctl.analysis import montecarlo, sweep

    monkeypatch.setattr(montecarlo, "run_study", lambda *a, **k: pytest.fail("ran"))
    monkeypatch.setattr(sweep, "run_sweep", lambda *a, **k: pytest.fail("ran"))
    argv = [a.format(s=scenario, o=out) for a in COMMANDS[command]]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "--out" in err and re.search(expected, err), err
