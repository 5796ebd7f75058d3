"""User text in generated Markdown and in figures is text (issue 18, items 0e and 5).

A scenario name, a suite's family names and descriptions, a plug-in's label: each goes through
:func:`wmrctl.reporting.text.markdown` in every generated Markdown file and through
:func:`wmrctl.reporting.text.figure` in every figure. Hostile names: HTML tags and event
handlers, remote images, links, bare URLs, table pipes, mathtext and backslashes.
"""

import re

import pytest

from wmrctl.analysis.claims import judge
from wmrctl.cli.main import main
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.engines.simulate import simulate
from wmrctl.registry import paper_roles
from wmrctl.reporting import report, text
from wmrctl.scenario import with_overrides

# A scenario name is at most 200 characters.
HOSTILE = (
    "<script>x</script><img src=x onerror=y> ![p](http://evil.example/p.png) "
    "[l](http://evil.example) www.evil.example a|b `c` *e* _e_ ~~s~~ $\\bad$ $x$ \\| &amp; <!--c-->"
)
MATH_NAMES = ("$\\bad$", "a $x$ b", "back\\slash \\$", "$$", "\\")

_TAG = re.compile(r"<[A-Za-z!/?]")


def _no_markup_from_user_text(md):
    """No HTML tag or comment, no link or image, no bare URL and no math from the hostile
    text in ``md`` (wmrctl's own text may use brackets and "<" with spaces)."""
    assert not _TAG.search(md), _TAG.search(md)
    assert not re.search(r"(?<!\\)\[(p|l)(?<!\\)\]", md), "a link or image from user text"
    assert "http://" not in md and "www.evil" not in md
    assert not re.search(r"(?<!\\)\$", md), "an unescaped $ starts GitHub math"
    assert not re.search(r"(?<![\\`])`c", md), "a code span from user text"


def _columns(row):
    """Cells of a Markdown table row: split at the pipes that are not escaped."""
    return len(re.split(r"(?<!\\)\|", row.strip().strip("|")))


def test_markdown_escape_leaves_no_markup_and_keeps_one_cell():
    """:func:`text.markdown` of a hostile text: no tag, link, image, URL or math survives,
    a table row holding it keeps its column count, and it stays on one line."""
    md = text.markdown(HOSTILE + "\nsecond line")
    _no_markup_from_user_text(md)
    assert "\n" not in md
    assert _columns(f"| a | {md} | c |") == 3
    # What remains is the text itself: unescaping gives it back.
    plain = re.sub(r"\\(.)", r"\1", md.replace("\\:\\/\\/", "://"))
    plain = plain.replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")
    assert plain == " ".join((HOSTILE + " second line").split())


def test_table_cell_does_not_double_escape():
    """:func:`text.table_cell` of already escaped text escapes no pipe twice (``\\\\|`` would
    be an escaped backslash and a column break) and escapes every raw pipe."""
    user = text.table_cell(text.markdown("a | b \\\\| c"))
    row = f"| {user} | {text.table_cell('x | y')} |"
    assert _columns(row) == 2


@pytest.fixture(scope="module")
def hostile_runs():
    """The paper's pair for 1 s on a scenario whose name is hostile."""
    sc = with_overrides(load_scenario(), {"name": HOSTILE, "simulation.duration": 1.0})
    return {n: simulate(sc, n, engine="direct") for n in paper_roles().values()}


def test_report_readme_escapes_the_scenario_name(hostile_runs):
    """The report's README with a hostile scenario name: no markup from it anywhere, and every
    table row has as many columns as its header."""
    sc = next(iter(hostile_runs.values())).scenario
    md = report.readme_text(sc, hostile_runs, judge(hostile_runs), [], "animation.gif")
    own = md.replace("![animation](animation.gif)", "").replace("(animation.gif)", "")
    own = re.sub(r"\[`[\w./]+`\]\([\w./]+\)", "", own)  # wmrctl's own links to its files
    _no_markup_from_user_text(own)
    assert text.markdown(HOSTILE) in md
    header = None
    for line in md.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        if header is None:
            header = _columns(line)
        assert _columns(line) == header, line


def test_leaderboard_and_ranking_escape_family_names_and_descriptions(tmp_path, capsys):
    """``wmrctl bench`` on a suite whose family name and descriptions are hostile: the command
    succeeds (the ranking figure draws the name as text) and leaderboard.md has no markup from
    them, its tables keeping their column counts."""
    import tomllib

    suite = tmp_path / "suite.toml"
    fam = "fam <img src=x onerror=alert(1)> | $\\bad$ [l](http://evil.example)"
    data = {
        "suite": {"name": "tiny", "version": "1", "description": HOSTILE},
        "base": {"simulation": {"duration": 2.0, "dt": 0.05}, "montecarlo": {"runs": 2}},
        "training": {"description": HOSTILE, "montecarlo": {"runs": 2, "seed": 0}},
        "family": {fam: {"description": HOSTILE, "montecarlo": {"seed": 1}}},
    }
    suite.write_text(_toml(data))
    assert tomllib.loads(suite.read_text())["family"][fam]["description"] == HOSTILE
    out = tmp_path / "out"
    argv = ["bench", "--suite", str(suite), "--controllers", "backstepping", "--no-tune",
            "--bootstrap", "20", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    md = (out / "leaderboard.md").read_text()
    _no_markup_from_user_text(md.replace("(`wmrctl.bench.compare_manifests`)", ""))
    assert text.markdown(fam) in md
    header = None
    for line in md.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        header = header or _columns(line)
        assert _columns(line) == header, line


def _toml(data, prefix=()):
    """A minimal TOML writer for the nested dict above (strings, numbers, tables)."""
    import json

    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    for k, v in tables:
        name = ".".join(json.dumps(p) for p in (*prefix, k))
        lines.append(f"[{name}]")
        lines.append(_toml(v, (*prefix, k)))
    return "\n".join(lines)


@pytest.mark.parametrize("name", MATH_NAMES)
def test_figure_text_is_drawn_as_given(name):
    """:func:`text.figure` of a name with mathtext or backslashes draws without a mathtext
    parse, and the drawn string is the name itself."""
    from wmrctl.reporting import plots

    fig, ax = plots.subplots()
    t = ax.set_title(plots.text(name))
    fig.canvas.draw()
    shown, is_math = t._preprocess_math(t.get_text())
    assert not is_math and shown == name


@pytest.mark.parametrize("command", ["montecarlo", "sweep"])
def test_batch_figures_draw_a_mathtext_scenario_name(tmp_path, capsys, command):
    """``montecarlo`` and ``sweep`` on a scenario named ``$\\bad$ a $x$ b`` write their figures
    (was: ParseSyntaxException from matplotlib's mathtext, no output)."""
    path = tmp_path / "s.toml"
    main(["scenario"])
    toml = capsys.readouterr().out.replace(
        'name = "paper-lemniscate"', "name = 'a $x$ b $\\bad$ back\\slash'"
    )
    toml = toml.replace("duration = 60.0", "duration = 1.0")
    path.write_text(toml)
    args = {
        "montecarlo": ["--runs", "2", "--workers", "1"],
        "sweep": [
            "--grid",
            "plant.uncertainty=0:0.1:2",
            "--grid",
            "fuzzy.kv=1:2:2",
            "--controllers",
            "fuzzy",
            "--workers",
            "1",
        ],
    }[command]
    out = tmp_path / "out"
    assert main([command, str(path), *args, "--out", str(out)]) == 0, capsys.readouterr().err
    assert list(out.glob("*.png"))
