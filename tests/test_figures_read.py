"""Figures a reader of the paper can trust (issue 18, items 21-26).

Each test checks a property of the artists, not pixels: a heading marker points along the
heading, a legend lies inside the saved image, a path panel has equal aspect, the colour of
ρ = 1 differs from the "no data" colour, a title is computed from the data it describes.
Runs are short (a few seconds of simulated time) and made once per module.
"""

import numpy as np
import pytest

from wmrctl.engines.simulate import simulate
from wmrctl.registry import controller_names
from wmrctl.scenario import load_scenario, with_overrides

from .figure_checks import equal_aspect, inside_figure, made_outside_pyplot, tick_labels  # noqa: F401


@pytest.fixture(scope="module")
def six():
    """Every built-in controller on the paper's lemniscate for 8 s (a transient and the start
    of the steady state)."""
    sc = with_overrides(load_scenario(), {"simulation.duration": 8.0})
    return [simulate(sc, n, engine="direct") for n in controller_names()]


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
