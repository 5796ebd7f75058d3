"""Figures a reader of the paper can trust (issue 18, items 21-26).

Each test checks a property of the artists, not pixels: a heading marker points along the
heading, a legend lies inside the saved image, a path panel has equal aspect, the colour of
ρ = 1 differs from the "no data" colour, a title is computed from the data it describes.
Runs are short (a few seconds of simulated time) and made once per module.
"""

import numpy as np
import pytest

from wmrctl.controllers.scenarios import load_scenario
from wmrctl.engines.execution import Execution
from wmrctl.engines.simulate import simulate
from wmrctl.registry import controller_names
from wmrctl.scenario import with_overrides

from ..figure_checks import equal_aspect, inside_figure, made_outside_pyplot, tick_labels

#: The six built-in controllers.
BUILT_INS = ("fuzzy", "backstepping", "linear", "pure_pursuit", "lqr", "integral_backstepping")


@pytest.fixture(scope="module")
def six():
    """Every built-in controller on the paper's lemniscate for 8 s (a transient and the start
    of the steady state)."""
    sc = with_overrides(load_scenario(), {"simulation.duration": 8.0})
    # The built-ins by name: other test modules may have registered plug-ins by now.
    names = [n for n in controller_names() if n in BUILT_INS]
    assert len(names) == len(BUILT_INS)
    return [simulate(sc, n, engine="direct") for n in names]


# --------------------------------------------------------------------------------------------
# 21. animation


@pytest.mark.parametrize("theta", np.linspace(-np.pi, np.pi, 13))
def test_heading_marker_points_along_the_heading(theta):
    """The animation's marker for heading θ points along θ (tip direction from its centroid;
    was θ + 90°: the unrotated triangle of ``MarkerStyle(">").get_path()``)."""
    from wmrctl.reporting import animation

    got = animation.marker_direction(animation._heading_marker(theta))
    assert abs(np.angle(np.exp(1j * (got - theta)))) < 1e-9


def test_animation_frames_markers_legend(six):
    """Every robot's marker in a frame points along its logged θ; the legend (eight entries
    with six controllers) lies inside the frame; frames are at least 700 × 600 pixels; the
    markers of robots at one pose are of decreasing size, each drawn above the larger."""
    from wmrctl.reporting import animation

    fig, update, n = animation.animation_figure(six, 40)
    k = n // 2
    update(k)
    bodies = [line for line in fig.axes[0].lines if line.get_linestyle() == "None"][1:]
    assert len(bodies) == len(six)
    sample = min(k * 40, len(six[0].timeseries) - 1)
    for body, r in zip(bodies, six, strict=True):
        theta = r.timeseries["theta"].to_numpy()[sample]
        got = animation.marker_direction(body._marker)
        assert abs(np.angle(np.exp(1j * (got - theta)))) < 1e-9, r.controller
    sizes = [b.get_markersize() for b in bodies]
    orders = [b.get_zorder() for b in bodies]
    assert sizes == sorted(sizes, reverse=True) and len(set(sizes)) == len(sizes)
    assert orders == sorted(orders)
    assert len(fig.legends) == 1 and len(fig.legends[0].get_texts()) == len(six) + 2
    inside_figure(fig)
    w, h = (fig.get_size_inches() * animation.DEFAULT_DPI).round()
    assert w >= 700 and h >= 600


# --------------------------------------------------------------------------------------------
# 22. paths


def _lines_of(ax, label):
    return [ln for ln in ax.lines if ln.get_label() == label]


def test_path_figure_reference_on_top_distinct_title_above_subtitle(six):
    """fig5/path.png: the reference is drawn above every robot's line, in a colour no
    controller uses, over a band; the title (figure) sits above the subtitle (axes: the
    plant); one metre is as long in x as in y; the legend is inside the image."""
    from matplotlib.colors import to_rgba

    from wmrctl.reporting import figures, plots

    fig = made_outside_pyplot(lambda: figures.path_figure(six))
    ax = fig.axes[0]
    (ref,) = _lines_of(ax, "reference")
    robots = [ln for r in six for ln in _lines_of(ax, plots.label(r.controller))]
    assert len(robots) == len(six)
    assert all(ref.get_zorder() > ln.get_zorder() for ln in robots)
    assert all(to_rgba(ref.get_color()) != to_rgba(ln.get_color()) for ln in robots)
    band = [ln for ln in ax.lines if ln.get_linewidth() >= 5]
    assert band and band[0].get_zorder() < min(ln.get_zorder() for ln in robots)
    fig.canvas.draw()
    title = fig._suptitle.get_window_extent()
    subtitle = ax.title.get_window_extent()
    assert fig._suptitle.get_text().startswith("Fig. 5") and "plant" in ax.get_title()
    assert title.y0 >= subtitle.y1 - 1
    equal_aspect(ax)
    inside_figure(fig)


# --------------------------------------------------------------------------------------------
# 23. errors


def test_error_figure_zooms_the_steady_state_with_the_band(six):
    """Fig. 7a: below the whole run, the final steady_fraction zoomed: its x range is that
    window, its y range that of the data in the window (with the band in view), much
    narrower than the whole run's; both panels draw the settling band at ±band; the label
    names the world frame."""
    from wmrctl.reporting import figures

    sc = six[0].scenario
    fig = figures.error_figure(six, "err_x", "x_r − x [m]\n(world frame)", "Fig. 7a")
    main, zoom = fig.axes[:2]
    t_end = six[0].timeseries["time"].iloc[-1]
    t0 = t_end - sc.metrics.steady_fraction * t_end
    assert zoom.get_xlim() == pytest.approx((t0, t_end))
    window = [r.timeseries.loc[r.timeseries["time"] >= t0, "err_x"].abs().max() for r in six]
    lo, hi = zoom.get_ylim()
    assert hi >= max(max(window), sc.metrics.band) and lo <= -sc.metrics.band
    assert (hi - lo) < 0.5 * np.ptp(main.get_ylim())
    for ax in (main, zoom):
        levels = {round(ln.get_ydata()[0], 12) for ln in ax.lines if len(set(ln.get_ydata())) == 1}
        assert {sc.metrics.band, -sc.metrics.band} <= levels
    assert "world frame" in main.get_ylabel()
    inside_figure(fig)


def test_errors_figure_heading_band_is_band_theta(six):
    """compare's errors.png: the e_θ row's band is ``[metrics] band_theta`` (the figure looked
    for a ``heading_band`` that does not exist and drew none); every row has its zoom."""
    from wmrctl.reporting import plots

    runs = [
        type(r)(
            **{**r.__dict__, "scenario": with_overrides(r.scenario, {"metrics.band_theta": 0.2})}
        )
        for r in six[:2]
    ]
    fig = plots.errors_figure(runs)
    assert len(fig.axes) == 6
    heading, heading_zoom = fig.axes[4], fig.axes[5]
    for ax in (heading, heading_zoom):
        levels = {round(ln.get_ydata()[0], 12) for ln in ax.lines if len(set(ln.get_ydata())) == 1}
        assert {0.2, -0.2} <= levels
    assert "robot" not in fig.axes[0].get_ylabel() and "world frame" in fig.axes[0].get_ylabel()
    legends_text = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "settling band ±0.2 rad" in legends_text


# --------------------------------------------------------------------------------------------
# 24. FLC figures


def test_surfaces_have_colour_bars_round_ticks_and_read_the_same_way():
    """flc_surfaces.png: every surface has a colour bar; a 3-D axis has at most six ticks; the
    top row's first input increases to the right and its second into the page (up the
    screen), as on the bottom row's maps (x right, y up: neither axis reversed)."""
    from mpl_toolkits.mplot3d import proj3d

    from wmrctl.reporting import figures

    config = load_scenario().controller_config("fuzzy")
    fig = figures.surfaces_figure(config, n=15)
    fig.canvas.draw()
    surfaces = [ax for ax in fig.axes if ax.name == "3d"]
    maps = [ax for ax in fig.axes if ax.name != "3d" and ax.get_label() != "<colorbar>"]
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(surfaces) == 2 and len(maps) == 2 and len(bars) == 4
    for ax in surfaces:
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            lo, hi = sorted(axis.get_view_interval())
            shown = [t for t in axis.get_ticklocs() if lo - 1e-9 <= t <= hi + 1e-9]
            assert len(shown) <= 6, shown
        M = ax.get_proj()

        def screen(x, y, ax=ax, M=M):
            return np.array(proj3d.proj_transform(x, y, 0.0, M)[:2])

        assert screen(1, 0)[0] > screen(-1, 0)[0], "first input runs right to left"
        assert screen(0, 1)[1] > screen(0, -1)[1], "second input runs towards the viewer"
    for ax in maps:
        assert not ax.xaxis_inverted() and not ax.yaxis_inverted()


def test_firing_map_reads_from_nl_at_the_origin():
    """flc_firing.png: on both axes the terms run NL → PL away from the origin (bottom-left),
    and the axis label gives the physical input first."""
    from wmrctl.core.fuzzy import TERMS
    from wmrctl.reporting import figures

    config = load_scenario().controller_config("fuzzy")
    fig = figures.firing_figure(config, [0.2, 0.05, -0.1], 0.1, 1.0)
    for ax in [a for a in fig.axes if a.get_label() != "<colorbar>"]:
        fig.canvas.draw()
        lo, hi = ax.get_ylim()
        assert lo < hi, "rows run top to bottom"
        labels = [t.get_text() for t in ax.get_yticklabels()]
        assert labels == list(TERMS) and TERMS[0] == "NL"
        assert ax.get_ylabel().split("(")[1].startswith(("e_x =", "e_y ="))


# --------------------------------------------------------------------------------------------
# 25. linearisation figures


def _rho_inputs(with_hole):
    import pandas as pd

    dts = [0.01, 0.1, 1.0]
    rows = []
    for g in (0.5, 1.0, 2.0):
        for dt in dts:
            rho = 1.0 if dt == 0.1 else (0.8 if dt < 0.1 else 1.3)
            if with_hole and g == 2.0 and dt == 1.0:
                rho = np.nan
            rows.append({"controller": "fuzzy", "gain_scale": g, "dt": dt, "rho_max": rho})
    table = pd.DataFrame(rows)
    bounds = pd.DataFrame({"controller": ["fuzzy"] * 3, "gain_scale": [0.5, 1.0, 2.0],
                           "dt_star": [0.2, 0.1, 0.05]})  # fmt: skip
    return table, bounds, {"fuzzy": 0.1}, 0.01, load_scenario().reference.kind, ["fuzzy"]


def test_rho_map_no_data_is_not_the_colour_of_rho_one():
    """sampled_rho.png: the colour of ρ = 1 (the boundary, white) and the colour of a cell with
    no data differ clearly, and the colour bar says what the grey is when there is one."""
    from matplotlib.collections import QuadMesh

    from wmrctl.reporting import studies

    fig = studies._rho_figure(*_rho_inputs(with_hole=True))
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    (mesh,) = [c for ax in maps for c in ax.collections if isinstance(c, QuadMesh)]
    one = np.array(mesh.cmap(mesh.norm(1.0))[:3])
    bad = np.array(mesh.cmap.get_bad()[:3])
    assert np.abs(one - bad).max() > 0.4
    assert np.ma.is_masked(mesh.get_array())
    facecolour = np.array(mesh.axes.get_facecolor()[:3])
    assert np.abs(one - facecolour).max() > 0.4, "the axes' background shows as ρ = 1"
    bar = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"][0]
    assert "no data" in bar.get_ylabel()


def test_confirmation_title_is_computed_from_its_runs():
    """sampled_confirmation.png's title says the prediction holds in all runs only when every
    run agrees; with 9 of 48 disagreeing it says so (the title claimed agreement)."""
    import pandas as pd

    from wmrctl.reporting import studies

    ok = pd.DataFrame({"controller": ["fuzzy"] * 48, "agrees": [True] * 48})
    assert "in all 48 runs" in studies.confirmation_title(ok)
    bad = ok.copy()
    bad.loc[:8, "agrees"] = False
    text = studies.confirmation_title(bad)
    assert "39 of 48 runs" in text and "9 disagree" in text and "in all" not in text
    assert "decays below dt* and grows above it" not in text


def test_eigenvalue_figure_one_plane_per_controller_with_the_boundary():
    """closed_loop_eigenvalues.png: one complex plane per controller (six clouds on one plane
    hid each other), each drawing Re λ = 0 in view; the real-part panel draws it too."""
    import pandas as pd

    from wmrctl.reporting import studies

    names = list(controller_names())
    rng = np.random.default_rng(0)
    table = pd.DataFrame([
        {"controller": c, "time": t, "real": -rng.uniform(0.2, 2), "imag": rng.normal(),
         "wn": 1.0, "zeta": 0.7}
        for c in names for t in range(5)
    ])  # fmt: skip
    fig = studies._eigenvalue_figure(table, names, "lemniscate")
    planes = [ax for ax in fig.axes if ax.get_xlabel().startswith("Re λ")]
    assert len(planes) == len(names)
    for ax in planes:
        vertical = [ln for ln in ax.lines if np.allclose(ln.get_xdata(), 0.0)]
        assert vertical and ax.get_xlim()[0] < 0 < ax.get_xlim()[1]
    real = [ax for ax in fig.axes if ax.get_title() == "Real parts over time"][0]
    assert any(np.allclose(ln.get_ydata(), 0.0) for ln in real.lines)
    inside_figure(fig)


@pytest.mark.parametrize("lo, hi", [(0.45, 1.3), (0.02, 0.3), (1.0, 29.4), (3.0, 9.0)])
def test_log_ticks_label_a_short_range_at_round_values(lo, hi):
    """:func:`plots.log_ticks` on a log axis of less than three decades: at least three
    labels, each a round number (two significant digits at most), written plainly (was: one
    or two labels, ``10⁰`` and ``6×10⁻¹``)."""
    from wmrctl.reporting import plots

    fig, ax = plots.subplots()
    ax.semilogy([0, 1], [lo, hi])
    ax.set_ylim(lo, hi)
    plots.log_ticks(ax.yaxis, lo, hi)
    labels = tick_labels(ax.yaxis)
    assert len(labels) >= 3, labels
    for text in labels:
        v = float(text)
        assert float(f"{v:.2g}") == v, text


# --------------------------------------------------------------------------------------------
# 26. batch figures


def test_distributions_leave_never_settled_runs_out_and_drop_max_panels():
    """mc/distributions.png: a never-settled run (settling time inf) is not in the box or the
    mean but counted over it ("n never settled"); no max|·| panel (it is the initial offset,
    the same for every controller)."""
    from wmrctl.analysis import montecarlo
    from wmrctl.reporting.montecarlo import distribution_figure

    sc = with_overrides(load_scenario(), {"simulation.duration": 2.0, "metrics.band": 0.001})
    study = montecarlo.run_study(sc, runs=3, seed=0, controllers=["backstepping"],
                                 execution=Execution(workers=1))  # fmt: skip
    settle = study.runs["settle_err_x"].to_numpy()
    assert np.isinf(settle).all(), "the test needs never-settled runs"
    fig = distribution_figure(study)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert not any("max |·|" in t for t in titles)
    (ax,) = [a for a in fig.axes if a.get_title() == "settling time of x_ref − x"]
    texts = [t.get_text() for t in ax.texts]
    assert any("3 never" in t and "settled" in t for t in texts), texts
    drawn = np.concatenate([ln.get_ydata() for ln in ax.lines])
    assert not np.isfinite(drawn).any() or np.nanmax(drawn) < sc.simulation.duration


def test_sweep_map_says_none_diverged_and_ticks_round():
    """A sweep's diverged map with no divergence says "none diverged" in each panel; a
    ``log:`` grid's axis is labelled at round values, not at 0.646 and 1.39; the colour bar
    says in words what it shows, not the summary.csv column."""
    from wmrctl.analysis import sweep as sw
    from wmrctl.reporting.sweep import map_figure

    sc = with_overrides(load_scenario(), {"simulation.duration": 1.0})
    result = sw.run_sweep(sc, ["fuzzy.kv=log:0.3:3:3", "fuzzy.kw=1,3"], controllers=["fuzzy"],
                          metrics=["diverged"], execution=Execution(workers=1))  # fmt: skip
    fig = map_figure(result, "diverged")
    ax = fig.axes[0]
    assert any(t.get_text() == "none diverged" for t in ax.texts)
    for text in tick_labels(ax.xaxis):
        v = float(text)
        assert float(f"{v:.2g}") == v, text
    bar = [a for a in fig.axes if a.get_label() == "<colorbar>"][0]
    assert "diverged_fraction" not in bar.get_ylabel() and "diverged" in bar.get_ylabel()


def test_plant_comparison_paths_are_equal_aspect(six):
    """physics/plants.png: every path panel draws one metre in x as long as one in y."""
    from wmrctl.reporting import physics

    fig = physics.comparison_figure(six[:3])
    paths = [ax for ax in fig.axes if ax.get_visible() and ax.get_xlabel() == "x [m]"]
    assert len(paths) == 3
    for ax in paths:
        equal_aspect(ax)
