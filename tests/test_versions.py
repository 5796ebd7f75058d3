"""The supported versions: pyproject.toml's bounds are the tested pins, and what differs between
the lowest and the newest releases is handled.

CI runs the suite twice: with the newest releases (the README's test command) and with
``constraints/lowest.txt`` (``.ci/run``). The checks below keep the declared bounds equal to
what those runs test, and pin down the two version differences wmrctl works around.
"""

import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from packaging.requirements import Requirement
from packaging.version import Version

from wmrctl.core.metrics import trapezoid
from wmrctl.reporting import plots

ROOT = Path(__file__).resolve().parents[1]


def _requirements():
    """Every requirement of the package and of the extras the README's test command installs."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = project["optional-dependencies"]
    return [Requirement(r) for r in [*project["dependencies"], *extras["test"], *extras["mujoco"]]]


def _pins(name):
    """``{package: Version}`` of a constraints file's ``==`` pins (names normalised)."""
    text = (ROOT / "constraints" / name).read_text(encoding="utf-8")
    pins = re.findall(r"^([A-Za-z0-9_.-]+)==(\S+)$", text, flags=re.M)
    return {_norm(n): Version(v) for n, v in pins}


def _norm(name):
    return re.sub(r"[-_.]+", "-", name).lower()


def test_lower_bounds_are_the_tested_pins_and_upper_bounds_hold_the_newest():
    """Each requirement has a lower bound equal to its pin in constraints/lowest.txt (the run
    that tests it) and an upper bound; the newest tested release (constraints/newest.txt) lies
    within the bounds. A bound raised in one file but not the other fails here."""
    lowest, newest = _pins("lowest.txt"), _pins("newest.txt")
    for req in _requirements():
        name = _norm(req.name)
        lower = [Version(s.version) for s in req.specifier if s.operator == ">="]
        assert lower == [lowest[name]], (req, lowest.get(name))
        assert lowest[name] in req.specifier, req
        assert any(s.operator == "<" for s in req.specifier), f"{req}: no upper bound"
        assert newest[name] in req.specifier, (req, newest[name])


def test_trapezoid_is_numpys_trapezoidal_rule():
    """core.metrics.trapezoid (np.trapezoid, or np.trapz on NumPy < 2.0) integrates along the
    first axis: ∫_0^1 t dt = 1/2 and ∫_0^1 t² dt = 1/3 + h²/6 for the trapezoidal rule."""
    t = np.linspace(0.0, 1.0, 11)
    got = trapezoid(np.stack([t, t**2], axis=1), t)
    np.testing.assert_allclose(got, [0.5, 1.0 / 3.0 + 0.1**2 / 6.0], rtol=1e-12)


def test_saving_a_figure_with_shared_log_axes_raises_no_warning(tmp_path):
    """plots.save writes and clears a figure whose log-scaled axes are shared (the physics
    comparison's error row) without a warning: Matplotlib < 3.11.2 warns about its own
    non-positive limit while clearing, which the CLI would print as a warning line."""
    fig = Figure()
    axes = fig.subplots(2, 2, sharex="row", sharey="row")
    for ax in axes[1]:
        ax.semilogy([0.0, 1.0, 2.0], [1e-6, 1e-3, 1e-2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plots.save(fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not fig.axes


def test_ci_runs_the_suite_under_the_lowest_pins():
    """.ci/run builds a second fresh environment from constraints/lowest.txt and runs pytest on
    test files that exist (a renamed file would otherwise silently drop out of that run)."""
    text = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert 'pip install -e ".[test,mujoco]" -c constraints/lowest.txt' in text
    (listing,) = re.findall(r"^LOWEST=\((.*?)\)", text, flags=re.S | re.M)
    files = listing.split()
    assert files and all((ROOT / f).is_file() for f in files), files
    assert 'python -m pytest -q -x "${LOWEST[@]}"' in text
