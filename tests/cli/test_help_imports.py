"""``wmrctl --help`` and every ``wmrctl COMMAND --help`` stay interactive (issue 22).

Checked without a clock: in a fresh interpreter, the help imports none of the libraries that
make up a start-up's cost (NumPy 0.2-0.8 s, pandas, SciPy, scikit-fuzzy, python-control,
matplotlib), whatever it prints.
"""

import json
import subprocess
import sys

import pytest

#: Every library whose import costs a measurable part of the 0.5 s budget of the help.
LIBRARIES = ("numpy", "pandas", "scipy", "skfuzzy", "control", "matplotlib")

COMMANDS = (
    "simulate", "compare", "scenario", "report", "animate", "linearize", "montecarlo", "tune",
    "sweep", "bench",
)  # fmt: skip
HELP_RUNS = [["--help"], *[[c, "--help"] for c in COMMANDS]]


def _libraries_after(argv):
    code = (
        "import runpy, sys, contextlib, io, json\n"
        f"sys.argv = ['wmrctl', *{argv!r}]\n"
        "out = io.StringIO()\n"
        "with contextlib.redirect_stdout(out):\n"
        "    try:\n"
        "        runpy.run_module('wmrctl', run_name='__main__')\n"
        "    except SystemExit as exc:\n"
        "        assert exc.code == 0, exc.code\n"
        "assert 'usage: wmrctl' in out.getvalue()\n"
        f"print(json.dumps([m for m in {LIBRARIES!r} if m in sys.modules]))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", HELP_RUNS, ids=[" ".join(a) for a in HELP_RUNS])
def test_help_imports_no_numerical_library(argv):
    """The help (which builds every command's parser and names the default controllers) is
    text only: NumPy, pandas, SciPy, scikit-fuzzy, python-control and matplotlib stay
    unimported, so its time is the interpreter's start-up plus argparse."""
    assert _libraries_after(argv) == []


def test_building_the_parser_imports_no_numerical_library():
    """Building the parser alone (what every command does before its work) imports none of
    the numerical libraries either."""
    code = (
        "import json, sys\n"
        "from wmrctl.cli.main import build_parser\n"
        "build_parser()\n"
        f"print(json.dumps([m for m in {LIBRARIES!r} if m in sys.modules]))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []
