"""Checks shared by the tests of the analysis figures: made outside pyplot, legends off the data.

Not a test module (no ``test_`` prefix): the test files import these helpers.
"""

import contextlib

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg


@contextlib.contextmanager
def outside_pyplot():
    """A block whose figures must be made outside pyplot: on leaving it, the backend is
    unchanged and pyplot holds no new figure. Run it before any ``plots.save``, which would
    close a pyplot figure and so hide the leak."""
    import matplotlib.pyplot as plt

    backend, before = matplotlib.get_backend(), plt.get_fignums()
    yield
    assert matplotlib.get_backend() == backend
    assert plt.get_fignums() == before, "a figure was registered with pyplot"


def made_outside_pyplot(make):
    """``make()`` in :func:`outside_pyplot`; the figure it returns draws on its own Agg canvas,
    whatever backend the session selected. Returns the figure."""
    with outside_pyplot():
        fig = make()
    assert isinstance(fig.canvas, FigureCanvasAgg), type(fig.canvas)
    return fig


def legends_clear_of_data(fig):
    """Every legend of ``fig`` lies outside every axes that draws data (axes with their frame
    on: a free grid cell holding a legend has its axis off), so it covers no data point.
    Returns the number of legends (at least one)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert legends, "the figure has no legend"
    data_axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison and ax.has_data()]
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in data_axes:
            frame = ax.get_window_extent(renderer)
            assert not box.overlaps(frame), (
                f"legend {[t.get_text() for t in legend.get_texts()][:3]} covers the axes "
                f"{ax.get_title()!r}: {box.bounds} vs {frame.bounds}"
            )
    return len(legends)


def inside_figure(fig, *, pad=0.5):
    """Every legend, axes title, axes label and figure title of ``fig`` lies inside the figure
    (within ``pad`` pixels): nothing is clipped at the edge of the saved image. Returns the
    number of artists checked."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    page = fig.bbox
    artists = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    for ax in fig.axes:
        if ax.get_visible():
            artists += [ax.title, ax.xaxis.label, ax.yaxis.label]
    if fig._suptitle is not None:
        artists.append(fig._suptitle)
    checked = 0
    for a in artists:
        if a is None or not a.get_visible() or (hasattr(a, "get_text") and not a.get_text()):
            continue
        box = a.get_window_extent(renderer)
        assert (
            box.x0 >= page.x0 - pad
            and box.y0 >= page.y0 - pad
            and box.x1 <= page.x1 + pad
            and box.y1 <= page.y1 + pad
        ), f"{type(a).__name__} {getattr(a, 'get_text', lambda: '')()!r} clipped: {box.bounds}"
        checked += 1
    return checked


def equal_aspect(ax, rtol=0.02):
    """``ax`` draws one metre in x as long as one metre in y (its data aspect, after layout)."""
    ax.figure.canvas.draw()
    box = ax.get_window_extent()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    px_per_x = box.width / abs(x1 - x0)
    px_per_y = box.height / abs(y1 - y0)
    assert abs(px_per_x / px_per_y - 1.0) < rtol, (px_per_x, px_per_y, ax.get_title())


def tick_labels(axis):
    """The non-empty tick labels ``axis`` draws (major and minor, in its view limits)."""
    axis.figure.canvas.draw()
    lo, hi = sorted(axis.get_view_interval())
    out = []
    for ticks in (axis.get_major_ticks(), axis.get_minor_ticks()):
        for t in ticks:
            label = t.label1 if t.label1.get_visible() else t.label2
            if label.get_visible() and label.get_text() and lo <= t.get_loc() <= hi:
                out.append(label.get_text())
    return out
