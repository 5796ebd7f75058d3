"""The docs agree with the repository and the program: links, generated pages, listed files.

A reader on GitHub sees the repository as committed, not a build folder or a developer's
checkout: every relative link of the README, the manual's Markdown pages and the committed
reports must name a file (or a folder holding files) that ``git ls-files`` lists. The generated
manual pages are committed for that reason, so they must be current; and the pages that list what
a command writes or how a script runs must say what the program does.
"""

import os
import re
import subprocess
import sys
import urllib.parse
from pathlib import Path

import pytest

from wmrctl.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\[[^\]]*\]\(<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", flags=re.S | re.M)
REGENERATE = "python docs/_ext/wmrctl_reference.py"


def _tracked():
    """The repository's files as committed (tracked), relative POSIX paths; None outside git."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return {p for p in out.decode("utf-8").split("\0") if p}


TRACKED = _tracked()
needs_git = pytest.mark.skipif(TRACKED is None, reason="not a git checkout (e.g. an sdist)")


def relative_links(text):
    """The relative link targets of Markdown text, anchors and queries cut off (no URLs, no
    pure anchors, nothing inside code fences or inline code)."""
    text = FENCE.sub("", text)
    text = re.sub(r"`[^`\n]*`", "", text)
    for target in LINK.findall(text):
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target) or target.startswith(("#", "/")):
            continue
        target = urllib.parse.unquote(target.split("#")[0].split("?")[0])
        if target:
            yield target


def missing_links(page, text, tracked):
    """The links of ``text`` (the page ``page``, relative to ROOT) that name nothing tracked."""
    folder = Path(page).parent
    missing = []
    for target in relative_links(text):
        path = os.path.normpath(folder / target).replace(os.sep, "/")
        if path.startswith("../") or not (
            path in tracked or any(p.startswith(path + "/") for p in tracked)
        ):
            missing.append(target)
    return missing


def _pages():
    if TRACKED is None:
        return []
    pages = {"README.md", "tests/README.md"}
    pages |= {p for p in TRACKED if re.fullmatch(r"(docs|reports)/.*\.md", p)}
    return sorted(pages)


@needs_git
@pytest.mark.parametrize("page", _pages())
def test_every_relative_link_resolves_in_the_repository_as_committed(page):
    """Every relative link (anchors optional) of the README, tests/README.md, every Markdown
    page of docs/ and every committed report names a tracked file or a folder with tracked files:
    an ignored or build-time file (docs/_build/, an untracked page) does not count."""
    text = (ROOT / page).read_text(encoding="utf-8")
    assert missing_links(page, text, TRACKED) == []


def test_a_link_to_an_untracked_or_outside_file_is_caught():
    """The check is on the tracked list, not the disk: a link to an ignored page, an anchor on
    a missing page and a path out of the repository are reported; a URL, an anchor of the page,
    a link inside code and a link to a tracked folder are not."""
    tracked = {"docs/a.md", "examples/x.py"}
    text = (
        "[ok](a.md) [ok](a.md#part) [folder](../examples/) [url](https://x.org/y.md) [me](#top)\n"
        "[gone](generated/ref.md) [anchor](b.md#part) [out](../../elsewhere.md)\n"
        "`[code](nope.md)`\n```\n[fenced](nope.md)\n```\n"
    )
    assert missing_links("docs/page.md", text, tracked) == [
        "generated/ref.md",
        "b.md",
        "../../elsewhere.md",
    ]


@needs_git
def test_the_generated_pages_are_committed_and_current():
    """docs/generated/scenario-reference.md and controllers.rst (the links of scenarios.md and
    controllers.md) are tracked and equal what the Sphinx extension writes from the schema and
    the built-in registry today (computed in a fresh process: no test plug-in registered)."""
    code = (
        "import sys; sys.path.insert(0, 'docs/_ext'); import wmrctl_reference as r; "
        "sys.stdout.write(repr((r.scenario_reference(), r.controller_pages())))"
    )
    env = {k: v for k, v in os.environ.items() if k != "WMRCTL_DOCS_PLUGINS"}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    ).stdout
    reference, controllers = eval(out)  # noqa: S307 - our own repr of two strings
    for name, text in (("scenario-reference.md", reference), ("controllers.rst", controllers)):
        assert f"docs/generated/{name}" in TRACKED, name
        committed = (ROOT / "docs" / "generated" / name).read_text(encoding="utf-8")
        assert committed == text, f"docs/generated/{name} is stale: run `{REGENERATE}`"


def _listed_files(bullet):
    """The file names a getting-started bullet lists (``DIR/x.csv`` -> ``x.csv``)."""
    text = (ROOT / "docs" / "getting-started.md").read_text(encoding="utf-8")
    (item,) = re.findall(rf"^- `{bullet}` writes (.*?)(?=^\S|^- |\Z)", text, flags=re.S | re.M)
    return {
        n.removeprefix("DIR/")
        for n in re.findall(r"`([^`]+)`", item)
        if re.fullmatch(r"(DIR/)?[\w<>]+\.\w+", n)
    }


@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_getting_started_lists_the_files_each_command_writes(command, tmp_path, capsys):
    """The getting-started page's list of what ``simulate`` / ``compare`` write is what a run
    writes (``timeseries_<name>.csv`` once per controller): no file missing (commands.png was),
    none extra."""
    sc = tmp_path / "short.toml"
    sc.write_text("[simulation]\nduration = 1.0\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main([command, str(sc), "--out", str(out)]) == 0, capsys.readouterr().err
    written = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    listed = _listed_files(command)
    if command == "compare":
        (pattern,) = [n for n in listed if "<name>" in n]
        listed.remove(pattern)
        per = {n for n in written if re.fullmatch(pattern.replace("<name>", r"\w+"), n)}
        assert len(per) == 2, written  # the paper's pair
        written -= per
    assert written == listed


def test_examples_page_lists_every_script_and_how_it_runs():
    """docs/examples.md names every script of examples/ (sweep.py was missing) and gives the
    invocation the scripts take: every runnable one has an ``--out`` option, and the page shows
    ``--out DIR``, not a positional folder."""
    page = (ROOT / "docs" / "examples.md").read_text(encoding="utf-8")
    scripts = sorted(p for p in (ROOT / "examples").glob("*.py"))
    assert scripts
    for script in scripts:
        assert f"| `{script.name}` |" in page, script.name
        source = script.read_text(encoding="utf-8")
        if script.name != "my_controller.py":  # the plug-in, loaded with --plugin
            assert 'add_argument("--out"' in source, script.name
    assert "python examples/NAME.py [--out DIR]" in page
    assert "[OUTDIR]" not in page
