"""Marked sections of a generated report, so that two benchmark scripts can share one file.

``reports/benchmarks.md`` is written as a whole by ``bench_batch.py``; ``bench_execution.py``
owns one section of it, between ``<!-- section NAME -->`` and ``<!-- end NAME -->``. Each
script keeps the other's sections when it rewrites the file.
"""

from __future__ import annotations

import re
from pathlib import Path

_SECTION = re.compile(r"<!-- section (\S+) -->\n.*?<!-- end \1 -->\n", re.S)


def sections(path) -> dict:
    """The marked sections of the file at ``path`` (name -> text with its markers)."""
    path = Path(path)
    if not path.exists():
        return {}
    return {m.group(1): m.group(0) for m in _SECTION.finditer(path.read_text(encoding="utf-8"))}


def marked(name: str, text: str) -> str:
    """``text`` between the markers of section ``name``."""
    return f"<!-- section {name} -->\n{text.rstrip()}\n<!-- end {name} -->\n"


def put_section(path, name: str, text: str) -> None:
    """Replace section ``name`` of the file at ``path`` by ``text``, or append it."""
    path = Path(path)
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    new = marked(name, text)
    if name in sections(path):
        body = _SECTION.sub(lambda m: new if m.group(1) == name else m.group(0), old)
    else:
        body = old.rstrip("\n") + ("\n\n" if old.strip() else "") + new
    path.write_text(body, encoding="utf-8")
