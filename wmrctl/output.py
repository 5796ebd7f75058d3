"""Writing results safely: a whole output folder appears at once, or not at all.

Every command writes into a fresh temporary folder beside the destination and renames it into
place only when everything has been written, so a failed or killed run leaves no half-written
CSV behind. Files written one at a time (``write_text_atomic``) go through a temporary file and
``os.replace`` for the same reason.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path


class OutputError(RuntimeError):
    """The destination cannot be written (exists and is not empty, or is not a folder)."""


def check_destination(path, force=False) -> Path:
    """Refuse a destination that is a file, or a non-empty folder unless ``force``."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"--out {path}: exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise OutputError(
            f"--out {path}: folder exists and is not empty (use --force to replace it)"
        )
    return path


@contextlib.contextmanager
def staged_folder(path, force=False):
    """Yield a temporary folder; on success it replaces ``path`` as a whole.

    Parameters
    ----------
    path : path-like
        Destination folder.
    force : bool
        Replace a non-empty destination.
    """
    path = check_destination(path, force).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.parent))
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    if path.exists():
        trash = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
        os.replace(path, trash / path.name)
        os.replace(stage, path)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.replace(stage, path)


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
