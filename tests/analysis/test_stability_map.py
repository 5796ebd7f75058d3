"""``analyses/stability_map.py`` on a tiny grid: the gain-factor twins, the prediction it draws
and the report it writes from the computed numbers."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from wmrctl import simulate, with_overrides
from wmrctl.analysis import linearize as L

from ..helpers import assert_metrics_close

ROOT = Path(__file__).resolve().parents[2]


def _script():
    path = ROOT / "analyses" / "stability_map.py"
    spec = importlib.util.spec_from_file_location("stability_map_under_test", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def smap():
    """The script as a module; the twins it registers are unregistered afterwards, so that no
    later test sees twelve controllers."""
    from wmrctl import registry

    before = set(registry.controller_names())
    yield _script()
    for name in set(registry.controller_names()) - before:
        registry.unregister_controller(name)


@pytest.fixture(scope="module")
def tiny(paper):
    """The paper scenario cut to 6 s (dt up to 3 s keeps two samples)."""
    return with_overrides(paper, {"simulation.duration": 6.0})


@pytest.fixture(scope="module")
def result(smap, tiny):
    return smap.run(tiny, controllers=["backstepping"], dts=(0.1, 0.5, 1.5, 3.0),
                    gains=(1.0, 4.0), seeds=0)  # fmt: skip


def test_twin_at_gain_factor_one_is_the_controller(smap, tiny):
    """With g = 1 the twin's command u_r + g (u - u_r) is the original law's: the same run to
    rounding (1e-12 relative), for a stateless law and for one with states (the paper
    controller)."""
    twins = smap.load_twins()
    sc = twins.with_twins(tiny)
    for c in ("backstepping", "fuzzy"):
        a = dict(simulate(sc, c, engine="direct").metrics)
        b = dict(simulate(sc, twins.twin_name(c), engine="direct").metrics)
        assert b.pop("controller") == twins.twin_name(a.pop("controller"))
        # Two code paths: u_r + 1 (u - u_r) rounds differently from u in the last bit (seen
        # with numpy 2.4, scipy 1.17), so not bit-exact; 1e-12 relative, NaN equal to NaN.
        assert_metrics_close(b, a, rel=1e-12, what=c)


def test_twin_linearisation_is_linearize_gain_scale(smap, tiny):
    """The twin's feedback factor g in the loop is the factor of ``wmrctl linearize``'s gain
    sweep: the twin at gain factor g has the dt* that linearize predicts for the controller at
    gain_scale g, and a larger g needs a smaller dt (the e_x loop's 1 - g k_x dt)."""
    twins = smap.load_twins()
    sc = twins.with_twins(tiny)
    times = np.linspace(0.0, 6.0, 13)
    grid = np.geomspace(0.005, 10.0, 45)
    got = []
    for g in (1.0, 4.0):
        twin_sc = with_overrides(sc, {f"{twins.twin_name('backstepping')}.gain_factor": g})
        d_twin = L.stability_boundary(twin_sc, twins.twin_name("backstepping"), times, grid)[0]
        d_lin = L.stability_boundary(sc, "backstepping", times, grid, g)[0]
        assert d_twin == pytest.approx(d_lin, rel=1e-9)
        got.append(d_lin)
    assert got[1] < got[0]


def test_core_on_a_tiny_grid(result):
    """The table has one row per controller and gain factor with the prediction of linearize
    (smaller at the larger g); at the smallest dt every seed tracks, and at g = 4 the largest
    dt is unstable in simulation, above the predicted dt*."""
    t = result.table
    assert list(t["gain_factor"]) == [1.0, 4.0]
    pred = t["dt_star_predicted"].to_numpy()
    assert np.isfinite(pred).all() and pred[1] < pred[0]
    assert (t["dt_last_tracking"] >= 0.1).all()
    hi = t[t["gain_factor"] == 4.0].iloc[0]
    assert (
        np.isfinite(hi["dt_first_unstable"]) and hi["dt_first_unstable"] > hi["dt_star_predicted"]
    )
    assert hi["dt_last_tracking"] < hi["dt_first_unstable"]
    assert len(result.sweep.points) == 4 * 2


def test_report_is_written_from_the_numbers(smap, result, tmp_path):
    """The markdown quotes the computed dt* and simulated boundaries and a verdict for every
    row; the figure has one panel per controller and a colour bar."""
    text = smap.report(result, "tiny", 1.0)
    for r in result.table.itertuples():
        assert f"| {r.gain_factor:.3g} | {r.dt_star_predicted:.3g} |" in text
    assert "## Where they agree and where not" in text
    assert "Of the 2 (controller, g) pairs: in " in text
    fig = smap.figure(result)
    assert len(fig.axes) == 2
    from wmrctl.reporting import plots

    plots.save(fig, tmp_path / "map.png")
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_states_the_precision(smap, result):
    """The markdown ends with what a rerun reproduces: dt* to its printed digits, the
    simulated thresholds to a grid step (whose factor it quotes from the run's own grid)."""
    text = smap.report(result, "tiny", 1.0)
    assert "**Precision.**" in text
    assert f"a factor of about {smap._ratio(result.dts):.2f}" in text


def test_committed_prediction_reproduces_to_its_printed_digits(smap):
    """The predicted dt* of the committed ``reports/stability_map.csv`` (backstepping, analytic,
    at the smallest and largest g) is recomputed equal to the CSV's 6 significant digits: the
    part of the map that is well-conditioned reproduces; the simulated thresholds are
    grid values of an ill-conditioned criterion and are not compared here (docs/batch.md)."""
    import pandas as pd

    committed = pd.read_csv(ROOT / "reports" / "stability_map.csv")
    rows = committed[committed["controller"] == "backstepping"].iloc[[0, -1]]
    from wmrctl import load_scenario

    scenario = with_overrides(load_scenario(None), {"simulation.duration": smap.DURATION})
    got = smap.predicted_dt_star(scenario, "backstepping", rows["gain_factor"].tolist())
    # 6 significant digits: the CSV's float_format, far coarser than Brent's 1e-9.
    np.testing.assert_allclose(got, rows["dt_star_predicted"].to_numpy(float), rtol=5e-6)
