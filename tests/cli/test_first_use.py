"""First use of the command line (issue 18, items 18 and 19): ``report`` needs ``--out``,
``--version``, and generated texts that say what is true (the template header, the ``[linear]``
and ``[montecarlo] runs`` comments, the bench figure's title)."""

import subprocess
import sys
import tomllib
from types import SimpleNamespace

import pytest

from wmrctl.cli import main as cli
from wmrctl.cli.main import build_parser


def test_report_requires_out_and_never_defaults_to_the_committed_reports(capsys, monkeypatch):
    """`wmrctl report` without --out is a usage error (exit 2) before anything runs: its default
    was the committed reports/, which `--quick --force` then overwrote with provisional results.
    --help no longer states a default folder."""
    from wmrctl.cli import common

    monkeypatch.setattr(common, "run_controllers", lambda *a, **k: pytest.fail("ran"))
    with pytest.raises(SystemExit) as exc:
        cli.main(["report", "--quick", "--force"])
    assert exc.value.code == 2
    assert "--out" in capsys.readouterr().err
    parser, _ = build_parser()
    sub = parser._subparsers._group_actions[0].choices["report"]
    (out,) = [a for a in sub._actions if "--out" in a.option_strings]
    assert out.required and out.default is None


def test_version_prints_the_installed_version():
    """`wmrctl --version` prints `wmrctl X.Y.Z` (importlib.metadata's version of the installed
    distribution) on stdout and exits 0; no command needed."""
    from importlib.metadata import version

    proc = subprocess.run(
        [sys.executable, "-m", "wmrctl", "--version"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0 and proc.stderr == ""
    assert proc.stdout == f"wmrctl {version('wmrctl')}\n"


@pytest.mark.parametrize("argv", [["scenario"], ["scenario", "--reference", "circle"]])
def test_scenario_output_does_not_claim_it_was_run(capsys, argv):
    """`wmrctl scenario` prints a scenario (or a template) nothing has run: its header does not
    say "as run" (the scenario.toml written beside results still does), and it parses."""
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "as run" not in text
    assert "every default filled in" in text.splitlines()[0] + text.splitlines()[1]
    tomllib.loads(text)


def test_run_folders_keep_the_as_run_header():
    """The scenario.toml beside a run's results keeps its "as run" first line (committed reports
    stay byte-identical)."""
    from wmrctl.controllers.scenarios import load_scenario
    from wmrctl.scenario import scenario_to_toml

    assert scenario_to_toml(load_scenario()).startswith("# wmrctl scenario (as run).")


def test_generated_comments_define_their_symbols_and_count_every_controller(capsys):
    """The [linear] comment names no undefined symbol (it used `a`): w_n is defined on the g line;
    the [montecarlo] runs comment does not say "both controllers" (six are registered)."""
    assert cli.main(["scenario"]) == 0
    lines = capsys.readouterr().out.splitlines()
    i = lines.index("[linear]")
    section = "\n".join(lines[i - 1 : i + 3])
    assert " a." not in section and "zeta a" not in section
    assert "k1 = 2 zeta w_n" in section and "w_n = sqrt(w_r^2 + g v_r^2)" in section
    (runs,) = [line for line in lines if line.startswith("runs = ")]
    assert "both" not in runs and "every controller" in runs


def test_bench_title_spells_out_the_suite_version():
    """The bench ranking title reads `suite wmr-track-v1 (version 1)`, never `wmr-track-v1 v1`."""
    from wmrctl.reporting.bench_figure import ranking_title

    result = SimpleNamespace(
        settings=SimpleNamespace(budget=60, tune=True),
        suite=SimpleNamespace(name="wmr-track-v1", version=1),
    )
    title = ranking_title(result, 6, 14)
    assert "suite wmr-track-v1 (version 1)" in title and "v1 v1" not in title
    assert "6 controllers tuned with budget 60 each, 14 held-out families" in title
