"""User text made safe where wmrctl writes it: generated Markdown and figure text.

A scenario's ``name``, a bench suite's family names and descriptions, a plug-in controller's
label or citation are the user's text. Written raw, they become markup: ``<script>`` or
``<img onerror=...>`` in a README, a remote image or a link, a ``|`` that splits a table row, or
a ``$...$`` that matplotlib parses as mathtext (and, with ``$\\bad$``, fails to parse, which
crashed every figure). They are text, so every place that writes them goes through one of the
two functions here:

* :func:`markdown`: for every generated Markdown file (README.md, linearization/README.md,
  leaderboard.md, ...). One line, HTML special characters as entities, Markdown punctuation
  backslash-escaped, bare URLs defused; the text renders exactly as given, inside a table cell
  too.
* :func:`figure`: for every figure title, label, legend entry and tick label. Dollar signs are
  escaped, so matplotlib never enters mathtext; the text is drawn as given.

Controller names (``[a-z_]`` by the registry's contract) and numbers need neither.
"""

from __future__ import annotations

import re

__all__ = ["code", "figure", "markdown", "table_cell"]

# Markdown punctuation that can start syntax inside a line: code, emphasis, strike-through,
# link and image brackets (with "[" and "]" escaped, "!" and "(...)" are plain text), table
# columns, GitHub's math, and the backslash itself (one pass, so no escape is escaped again).
# "#", "+", "-" and "." only matter at a line's start, where wmrctl never puts user text
# (always after a label), so names like "paper-lemniscate" stay readable in the source.
# "_" inside a word ("line_offset") never starts emphasis in GitHub Markdown: only one at a
# word's edge is escaped, so that plain names read the same in the source.
_MD_PUNCTUATION = re.compile(r"([\\`*\[\]|~$]|(?<![0-9A-Za-z])_|_(?![0-9A-Za-z]))")
# Bare URLs (scheme:// and www.) that GitHub would turn into links: break the pattern.
_MD_URL = re.compile(r"(?i)(?<=[a-z])(://)|\b(www)\.")


def markdown(text) -> str:
    """``text`` as literal Markdown: it renders as given and introduces no markup.

    Line breaks and runs of white space become one space (a table row and a heading stay one
    line); ``&``, ``<``, ``>`` become HTML entities (no tag, no comment, no entity of the
    user's survives); Markdown punctuation is backslash-escaped, so that no link, image,
    emphasis, code span, table column or math comes from ``text``; ``scheme://`` and
    ``www.`` are broken so that GitHub does not auto-link them.

    Parameters
    ----------
    text : object
        Converted with ``str``.

    Returns
    -------
    str

    Examples
    --------
    >>> markdown("a | b <script>")
    'a \\\\| b &lt;script&gt;'
    """
    out = " ".join(str(text).split())
    out = out.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    out = _MD_PUNCTUATION.sub(r"\\\1", out)
    return _MD_URL.sub(lambda m: r"\:\/\/" if m.group(1) else m.group(2) + r"\.", out)


_UNESCAPED_PIPE = re.compile(r"(?<!\\)((?:\\\\)*)\|")


def table_cell(text) -> str:
    """Composed Markdown (already escaped user text, code spans, ...) safe in a table cell:
    one line, and every ``|`` not already escaped by :func:`markdown` escaped."""
    return _UNESCAPED_PIPE.sub(r"\1\\|", " ".join(str(text).split()))


def code(text) -> str:
    """``text`` as a Markdown code span (a file or folder name): one line, fenced by more
    backticks than it contains, so that it cannot close the span. Not for table cells."""
    out = " ".join(str(text).split())
    longest = max((len(run) for run in re.findall(r"`+", out)), default=0)
    fence = "`" * (longest + 1)
    pad = " " if out.startswith("`") or out.endswith("`") else ""
    return f"{fence}{pad}{out}{pad}{fence}"


def figure(text) -> str:
    """``text`` as literal figure text: matplotlib draws it as given, never as mathtext.

    Every ``$`` is escaped (``\\$``): matplotlib parses a string with an even number of
    unescaped dollars as mathtext, which fails on ``$\\bad$``; with every dollar escaped there
    is none, and matplotlib draws ``\\$`` as ``$``. Backslashes elsewhere are plain text.
    Only for user text: wmrctl's own labels may use mathtext on purpose.

    Examples
    --------
    >>> figure("a $x$ b")
    'a \\\\$x\\\\$ b'
    """
    return str(text).replace("$", r"\$")
