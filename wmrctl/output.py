"""Writing results safely: a whole output folder appears at once, or not at all.

Every command writes into a fresh temporary folder beside the destination and renames it into
place only when everything has been written, so a failed or killed run leaves no half-written
CSV behind. Files written one at a time (``write_text_atomic``) go through a temporary file and
``os.replace`` for the same reason.

Hostile cases handled here (``tests/cli/test_hardening.py``):

* An existing non-empty destination is refused unless ``force``; and ``force`` only replaces a
  folder that wmrctl wrote itself (it carries the marker file :data:`MARKER`), never one that is
  or contains the home folder, a filesystem root or a mount point: a marker copied or extracted
  into the wrong place must not make ``--force`` delete a home folder or another disk.
* The current folder, or one containing it, is refused even when empty (``--out .``, ``--out ''``):
  replacing it would leave the caller's shell in a deleted folder. A mount point is refused too
  (it cannot be renamed over).
* Everything that can be checked before a run is checked by :func:`check_destination` (the
  command line calls it before any simulation): a symlink loop, a path through a file, a parent
  that cannot be created or written (``/proc/x``: a temporary folder is created and removed there
  to know, since ``os.access`` says yes to root).
* A replacement that fails half-way puts the old folder back and leaves no ``.<name>.old-*``
  folder behind.
* The destination is checked again at the moment of the rename: a folder that another process
  filled while this run was simulating is not overwritten (the rename itself is atomic).
* A run killed by SIGKILL (or a power cut) cannot clean up; it leaves a hidden
  ``.<name>.partial-<pid>-*`` folder beside the destination, never a partial destination. The next
  write to that destination removes such leftovers of processes that no longer exist.
* Any ``OSError`` (unwritable parent, a path through a file, a full disk) becomes an
  :class:`OutputError` naming the folder: one line, no traceback, no partial output.
* The staged folder is created private by ``mkdtemp`` (mode 0700); it is given the usual
  permissions (0777 minus the umask) before it is renamed into place, as ``mkdir`` would.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import tempfile
from pathlib import Path

#: Name of the file that marks a folder as written by wmrctl (``--force`` may replace it).
MARKER = ".wmrctl-output"

_MARKER_TEXT = "This folder was written by wmrctl; `--force` may replace it as a whole.\n"


class OutputError(RuntimeError):
    """The destination cannot be written (exists and is not empty, or is not a folder)."""


def _resolve(path: Path, shown) -> Path:
    """``path`` made absolute with its symlinks resolved; a symlink loop is an OutputError."""
    try:
        return path.resolve()
    except RuntimeError:  # Python < 3.13: "Symlink loop from ..."
        raise OutputError(f"--out {shown}: goes through a symlink loop") from None
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise OutputError(f"--out {shown}: goes through a symlink loop") from None
        raise


def _mount_points() -> list[Path]:
    """The mount points of this process (``/proc/self/mounts``; empty where there is none)."""
    try:
        text = Path("/proc/self/mounts").read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    points = []
    for line in text.splitlines():
        fields = line.split()
        if len(fields) > 1:
            # The file escapes blanks, tabs, newlines and backslashes as octal (\040 ...).
            name = re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), fields[1])
            points.append(Path(name))
    return points


def _inside(path: Path, folder: Path) -> bool:
    """True if ``path`` is ``folder`` or below it (both resolved)."""
    return path == folder or folder in path.parents


def _never_used(path: Path) -> str:
    """Why ``path`` (resolved) must not be written at all, even when it is empty, or ``""``."""
    if _inside(Path.cwd().resolve(), path):
        return "is the current folder or contains it"
    if os.path.ismount(path):
        return "is a mount point"
    return ""


def _protected(path: Path) -> str:
    """Why ``path`` (resolved) must never be replaced as a whole, or ``""``."""
    why = _never_used(path)
    if why:
        return why
    try:
        home = Path.home().resolve()
    except (RuntimeError, KeyError, OSError):  # no home folder can be determined: none to keep
        home = None
    if home is not None and _inside(home, path):
        return "is the home folder or contains it"
    if path.parent == path:
        return "is a filesystem root"
    for point in _mount_points():
        if point != path and _inside(point, path):
            return f"contains the mount point {point}"
    return ""


def _check_creatable(path: Path, shown) -> None:
    """Refuse now a destination whose folder cannot be created or written (not after a run).

    The nearest existing folder above ``path`` must be a folder, and one in which a folder can
    be created: a temporary one is created there and removed again (``os.access`` cannot tell:
    it says yes to root, and nothing of ``/proc`` or a read-only mount).
    """
    above = path.parent
    while not above.exists() and not above.is_symlink() and above.parent != above:
        above = above.parent
    if not above.is_dir():
        raise OutputError(f"--out {shown}: cannot create it: {above} is not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{path.name}.probe-", dir=above))
    except OSError as err:
        raise OutputError(
            f"--out {shown}: cannot create it in {above}: {err.strerror or err}"
        ) from None


def check_destination(path, force=False) -> Path:
    """Refuse, before any run, a destination that cannot or must not be written.

    Refused: an empty name; a symlink loop; a file, or a path through a file; a folder that
    cannot be created or written there; the current folder or one containing it, or a mount
    point (even empty); a non-empty folder, unless ``force``. With ``force``, a non-empty folder
    is replaced only if it is a wmrctl output folder (it holds :data:`MARKER`) and is not, nor
    contains, the home folder, a root or a mount point.

    Raises
    ------
    OutputError
    """
    if not os.fspath(path).strip():
        raise OutputError(f"--out {os.fspath(path)!r}: empty name; name a folder")
    path = Path(path)
    try:
        real = _resolve(path, path)
        if real.exists() and not real.is_dir():
            raise OutputError(f"--out {path}: exists and is not a folder")
        why = _never_used(real)
        if why:
            raise OutputError(f"--out {path}: {why}; refusing to write into it")
        _check_creatable(real, path)
        if not (real.is_dir() and any(real.iterdir())):
            return path
        # Say at once which case this is: --force helps only with a folder wmrctl wrote.
        why = _protected(real)
        if why:
            raise OutputError(f"--out {path}: {why}; refusing to replace it, even with --force")
        if not (real / MARKER).is_file():
            raise OutputError(
                f"--out {path}: folder exists, is not empty and was not written by wmrctl (it has "
                f"no {MARKER} file); wmrctl never replaces it, even with --force: choose another "
                "folder or empty it"
            )
        if not force:
            raise OutputError(
                f"--out {path}: folder exists and holds an earlier wmrctl output; use --force "
                "to replace it"
            )
    except OSError as err:
        raise OutputError(f"--out {path}: {err.strerror or err}") from None
    return path


def check_file_destination(path, suffix, force=False) -> Path:
    """Refuse, before any run, a destination file that cannot or must not be written.

    Refused: a name without ``suffix``; a symlink loop; a folder; an existing file unless
    ``force``; a folder above it that does not exist or cannot be written.

    Raises
    ------
    OutputError
    """
    shown = os.fspath(path)
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise OutputError(f"--out {shown}: must be a {suffix} file")
    try:
        real = _resolve(path, shown)
        if real.is_dir():
            raise OutputError(f"--out {shown}: is a folder, expected FILE{suffix}")
        if real.exists() and not force:
            raise OutputError(f"--out {shown}: exists (use --force to replace it)")
        if not real.parent.is_dir():
            raise OutputError(f"--out {shown}: folder {path.parent} does not exist")
        fd, probe = tempfile.mkstemp(prefix=f".{real.name}.", dir=real.parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f"--out {shown}: cannot write it: {err.strerror or err}") from None
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _sweep_leftovers(path: Path) -> None:
    """Remove the staging and trash folders of dead processes beside ``path``."""
    for kind in ("partial", "old"):
        for left in path.parent.glob(f".{path.name}.{kind}-*-*"):
            pid = left.name[len(f".{path.name}.{kind}-") :].split("-", 1)[0]
            if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
                shutil.rmtree(left, ignore_errors=True)


def _default_mode() -> int:
    umask = os.umask(0o022)
    os.umask(umask)
    return 0o777 & ~umask


def _install(stage: Path, path: Path, force: bool) -> None:
    """Rename ``stage`` to ``path``, re-checking the destination now (it may have changed)."""
    if force:
        check_destination(path, force)
    if force and path.is_dir() and any(path.iterdir()):
        trash = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-{os.getpid()}-", dir=path.parent))
        old = trash / path.name
        try:
            os.replace(path, old)
            try:
                os.replace(stage, path)
            except BaseException:
                os.replace(old, path)  # put the earlier output back: never no folder at all
                raise
        finally:
            # Empty after a failure (nothing was moved, or it was moved back), the old output
            # after a success: removed either way.
            shutil.rmtree(trash, ignore_errors=True)
        return
    try:
        # Atomic, and refuses to overwrite a folder that became non-empty since the check.
        os.rename(stage, path)
    except OSError as err:
        if err.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR):
            raise OutputError(
                f"--out {path}: was filled by another process during this run; not replaced"
            ) from None
        raise


def _merge(stage: Path, path: Path) -> None:
    """Move every entry of ``stage`` into ``path``, each by one atomic rename; keep the others.

    An entry that exists already is first moved aside, so each file or subfolder is either the
    old one or the new one, never a mix; entries of ``path`` that the stage does not hold (other
    tools' results sharing the folder) are left as they are.
    """
    trash = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-{os.getpid()}-", dir=path.parent))
    try:
        for entry in sorted(stage.iterdir()):
            target = path / entry.name
            old = trash / entry.name
            if target.exists() or target.is_symlink():
                os.replace(target, old)
            try:
                os.replace(entry, target)
            except BaseException:
                if old.exists() or old.is_symlink():
                    os.replace(old, target)  # the old entry back, not into the trash
                raise
    finally:
        shutil.rmtree(trash, ignore_errors=True)
        shutil.rmtree(stage, ignore_errors=True)


@contextlib.contextmanager
def staged_folder(path, force=False, merge=False):
    """Yield a temporary folder; on success it replaces ``path`` as a whole.

    Parameters
    ----------
    path : path-like
        Destination folder.
    force : bool
        Replace a non-empty destination that wmrctl wrote (see :func:`check_destination`).
    merge : bool
        Into an existing wmrctl folder (with ``force``), replace only the files and subfolders
        this run wrote, each atomically, and keep the rest: for ``reports/``, which the report
        shares with the benchmarks, the hardening report and the fair comparison.

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.

    Raises
    ------
    OutputError
        If the destination is refused or cannot be written; nothing is left at ``path`` then.
    """
    path = check_destination(path, force).resolve()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _sweep_leftovers(path)
        stage = Path(
            tempfile.mkdtemp(prefix=f".{path.name}.partial-{os.getpid()}-", dir=path.parent)
        )
    except FileExistsError as err:  # mkdir(exist_ok=True) met a file on the way
        raise OutputError(
            f"--out {path}: cannot create it: {err.filename} is not a folder"
        ) from None
    except OSError as err:
        raise OutputError(f"--out {path}: cannot create it: {err.strerror or err}") from None
    try:
        yield stage
        (stage / MARKER).write_text(_MARKER_TEXT, encoding="utf-8")
        os.chmod(stage, _default_mode())
        if merge and force and path.is_dir() and any(path.iterdir()):
            check_destination(path, force)  # again: it may have changed during the run
            _merge(stage, path)
        else:
            _install(stage, path, force)
    except BaseException as exc:
        shutil.rmtree(stage, ignore_errors=True)
        if isinstance(exc, OSError):
            raise OutputError(f"--out {path}: cannot write it: {exc.strerror or exc}") from None
        raise


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
