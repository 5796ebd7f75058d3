"""Animation of simulated runs: every robot following the reference, with trail and heading.

:func:`animate` draws, frame by frame, the reference path (faint, whole), the reference's current
pose, and for every run its trail so far and its current pose as an arrow-shaped marker pointing
along its heading θ. It writes a GIF with matplotlib's Pillow writer. The frames are every
``every``-th sample, so a 60 s run at dt = 0.01 s with ``every=25`` and 10 fps plays in 24 s; a
GIF's size grows with frames × pixels, hence the modest defaults.

The figure is a plain :class:`matplotlib.figure.Figure` with an Agg canvas
(:func:`wmrctl.reporting.plots.figure`), never registered with pyplot: animating needs no backend
and shows nothing in a notebook.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.markers import MarkerStyle
from matplotlib.transforms import Affine2D
from PIL import Image

from . import plots

# Frame rate [1/s], samples per frame target (see frame_step), resolution [dpi], size [in]:
# 720 × 640 pixels, so that six robots' markers and a three-row legend stay readable.
DEFAULT_FPS = 10
DEFAULT_FRAMES = 150
DEFAULT_DPI = 80
# Colours of the shared GIF palette.
PALETTE_COLOURS = 64
FIGSIZE = (9.0, 8.0)
# Marker size of the first robot [pt]; each further one is smaller and drawn above it, so that
# robots at one pose (at the start, all of them) show as nested arrows, not one.
MARKER_SIZE = 22.0
MARKER_SHRINK = 3.0
MARKER_MIN = 7.0


class PalettePillowWriter(PillowWriter):
    """The Pillow writer of matplotlib, with one shared palette for all frames.

    The stock writer hands Pillow RGB frames that it quantises one by one, each to its own
    palette: slow, and consecutive frames differ in most pixels' indices, so the GIF cannot
    store only what changed. Quantising every frame to one palette (taken from the final frame,
    which shows every trail in full) makes consecutive frames differ only where the robots
    moved, which Pillow's GIF encoder exploits.

    Parameters
    ----------
    palette : PIL.Image.Image
        A ``"P"`` image whose palette every frame is quantised to.
    **kwargs
        Passed to matplotlib's ``PillowWriter``.
    """

    def __init__(self, palette, **kwargs):
        super().__init__(**kwargs)
        self._palette = palette

    def grab_frame(self, **savefig_kwargs):
        """Grab the figure as the next frame, quantised to the shared palette.

        Parameters
        ----------
        **savefig_kwargs
            Passed to matplotlib's ``PillowWriter.grab_frame``.
        """
        super().grab_frame(**savefig_kwargs)
        frame = self._frames[-1].convert("RGB")
        self._frames[-1] = frame.quantize(palette=self._palette, dither=Image.Dither.NONE)


def _palette(fig, update, n_frames):
    """The shared palette: the final frame (every trail drawn) quantised to a few colours."""
    update(n_frames - 1)
    fig.canvas.draw()
    rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    return rgb.quantize(PALETTE_COLOURS, dither=Image.Dither.NONE)


def frame_step(n_samples, max_frames=DEFAULT_FRAMES):
    """Samples per frame so that a run of ``n_samples`` gives at most ``max_frames`` frames."""
    return max(1, int(np.ceil(n_samples / max_frames)))


# The triangle pointing along +x: ">"'s path with its own transform applied (``get_path()``
# alone is the unrotated triangle, which points along +y: the markers were 90° off).
_ARROW = MarkerStyle(">")
_ARROW_PATH = _ARROW.get_path().transformed(_ARROW.get_transform())


def _heading_marker(theta):
    """A triangle marker rotated to point along ``theta`` [rad] (θ = 0: along +x)."""
    return MarkerStyle(_ARROW_PATH, transform=Affine2D().rotate(theta))


def marker_direction(marker):
    """The direction [rad] a heading marker points in: from its centroid to its tip (the
    vertex farthest from the centroid), in the marker's own frame after its transform. For
    the tests: it equals the heading the marker was made for."""
    v = marker.get_transform().transform(marker.get_path().vertices)
    centre = v[:-1].mean(axis=0) if len(v) > 3 else v.mean(axis=0)
    tip = v[np.argmax(np.hypot(*(v - centre).T))]
    return float(np.arctan2(tip[1] - centre[1], tip[0] - centre[0]))


def animation_figure(results, every):
    """Build the figure and the ``update(frame)`` function of the animation.

    Returns
    -------
    fig : matplotlib.figure.Figure
    update : callable
        ``update(i)`` draws frame ``i`` (sample ``i * every``) and returns the changed artists.
    n_frames : int
    """
    ts0 = results[0].timeseries
    t = ts0["time"].to_numpy()
    idx = np.arange(0, t.size, every)
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    fig, ax = plots.subplots(figsize=FIGSIZE)
    ax.plot(ts0["x_ref"], ts0["y_ref"], alpha=0.5, label="reference path", **plots.REFERENCE_STYLE)
    xs = [ts0["x_ref"].to_numpy()] + [r.timeseries["x"].to_numpy() for r in results]
    ys = [ts0["y_ref"].to_numpy()] + [r.timeseries["y"].to_numpy() for r in results]
    allx, ally = np.concatenate(xs), np.concatenate(ys)
    pad = 0.08 * max(np.nanmax(allx) - np.nanmin(allx), np.nanmax(ally) - np.nanmin(ally), 1e-3)
    ax.set_xlim(np.nanmin(allx) - pad, np.nanmax(allx) + pad)
    ax.set_ylim(np.nanmin(ally) - pad, np.nanmax(ally) + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    # Above the robots' markers: where they have converged, it would be hidden under them.
    (ref_dot,) = ax.plot([], [], "o", color="0.35", markersize=6, label="reference now", zorder=4)
    runs = []
    for i, r in enumerate(results):
        style = plots.style(r.controller)
        colour = style.get("color")
        (trail,) = ax.plot(
            [], [], color=colour, linewidth=1.3, linestyle=style.get("linestyle", "-"),
            label=plots.label(r.controller),
        )  # fmt: skip
        size = max(MARKER_MIN, MARKER_SIZE - MARKER_SHRINK * i)
        (body,) = ax.plot(
            [], [], linestyle="none", color=colour, markersize=size,
            markeredgewidth=0.0, zorder=3 + 0.01 * i,
        )  # fmt: skip
        ts = r.timeseries
        runs.append((trail, body, ts["x"].to_numpy(), ts["y"].to_numpy(), ts["theta"].to_numpy()))
    # Two columns up to six entries (the paper's pair with the reference), three beyond: at
    # this width three columns of the longest built-in labels fit, four did not (clipped).
    n_entries = len(results) + 2
    fig.legend(loc="outside lower center", ncol=2 if n_entries <= 6 else 3, fontsize=9)
    kind = results[0].scenario.reference.kind

    def caption(time):
        return f"Tracking the {kind}: t = {time:5.1f} s (markers point along θ)"

    title = ax.set_title(caption(t[-1]))
    # Lay the figure out once, with the longest title, then freeze it: the constrained layout
    # would otherwise be recomputed for every frame, which costs more than drawing it. (Two
    # passes: the first one's result moves the title once the equal aspect shrinks the axes.)
    fig.canvas.draw()
    fig.canvas.draw()
    fig.set_layout_engine("none")
    xr, yr = ts0["x_ref"].to_numpy(), ts0["y_ref"].to_numpy()

    def update(i):
        k = idx[i]
        ref_dot.set_data([xr[k]], [yr[k]])
        changed = [ref_dot, title]
        for trail, body, x, y, th in runs:
            trail.set_data(x[: k + 1], y[: k + 1])
            if np.isfinite(th[k]):
                body.set_data([x[k]], [y[k]])
                body.set_marker(_heading_marker(th[k]))
            changed += [trail, body]
        title.set_text(caption(t[k]))
        return changed

    return fig, update, idx.size


def animate(results, path, fps=DEFAULT_FPS, every=None, dpi=DEFAULT_DPI):
    """Write a GIF of ``results`` (runs on the same scenario) following their reference.

    Parameters
    ----------
    results : list of wmrctl.engines.simulate.SimulationResult
    path : path-like
        Destination ``.gif``; written through a temporary file and renamed, so a failure leaves
        no partial GIF.
    fps : int
        Frames per second of the GIF.
    every : int, optional
        Samples per frame; default :func:`frame_step` (at most ``DEFAULT_FRAMES`` frames).
    dpi : int
        Resolution; the GIF is ``FIGSIZE × dpi`` pixels.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    n = len(results[0].timeseries)
    every = frame_step(n) if every is None else max(1, int(every))
    fig, update, n_frames = animation_figure(results, every)
    writer = PalettePillowWriter(_palette(fig, update, n_frames), fps=fps)
    anim = FuncAnimation(fig, update, frames=n_frames, blit=False)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".gif", dir=path.parent or ".")
    os.close(fd)
    try:
        anim.save(tmp, writer=writer, dpi=dpi)
        # mkstemp makes the file private; give it the permissions open() would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    finally:
        fig.clear()
    return path
