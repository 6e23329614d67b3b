"""Figures for PNG files: each on its own Agg canvas at the resolution of the file, with the
subplot margins fixed in inches instead of measured by ``tight_layout``.

``tight_layout`` lays out every text of the figure (tick labels, legends, titles) to measure it
and the PNG's draw lays it out again; fixed margins skip the first pass.  The margins of each
figure are set for what it shows: the y tick labels of up to seven characters, the axis labels
and the one- or two-line titles of ``synth.plot``; ``benchmarks/bench_plots.py --check`` checks
on every golden artifact that no text leaves the figure or enters another panel.  A figure made
here is not registered with ``pyplot``: it needs no ``close`` and is freed with its last reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Dots per inch of the PNG files (the figure is drawn at that resolution from the start, so the
#: text laid out while building it is measured on the renderer that writes the file).
DPI = 110


@dataclass(frozen=True)
class Margins:
    """Space (inches) between the figure's edges and the grid of panels (``left``, ``right``,
    ``bottom``, ``top``) and between neighbouring panels (``wgap`` across, ``hgap`` down)."""

    left: float
    right: float
    bottom: float
    top: float
    wgap: float = 0.0
    hgap: float = 0.0


def figure(nrows: int, ncols: int, figsize: tuple[float, float], margins: Margins, **subplots):
    """A ``Figure`` of ``figsize`` inches at ``DPI`` on its own Agg canvas and its grid of axes
    (``Figure.subplots`` with ``subplots``), the panels placed by ``margins``."""
    fig = Figure(figsize=figsize, dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, **subplots)
    place(fig, nrows, ncols, margins)
    return fig, axes


def place(fig: Figure, nrows: int, ncols: int, m: Margins) -> None:
    """Set ``fig``'s subplot parameters to the margins ``m`` (inches): ``wspace`` and ``hspace``
    are fractions of the mean panel width and height, as ``Figure.subplots_adjust`` takes them."""
    width, height = fig.get_size_inches()
    panel_w = (width - m.left - m.right - (ncols - 1) * m.wgap) / ncols
    panel_h = (height - m.bottom - m.top - (nrows - 1) * m.hgap) / nrows
    if panel_w <= 0 or panel_h <= 0:
        raise ValueError(f"margins {m} leave no panel in a {width:g} x {height:g} in figure")
    fig.subplots_adjust(left=m.left / width, right=1.0 - m.right / width,
                        bottom=m.bottom / height, top=1.0 - m.top / height,
                        wspace=m.wgap / panel_w, hspace=m.hgap / panel_h)


def pixel_columns(ax) -> int:
    """Width of ``ax``'s panel in pixels of the PNG (at ``DPI``)."""
    return max(1, int(np.ceil(ax.get_position().width * ax.figure.get_figwidth() * DPI)))


def pixel_decimated(x: np.ndarray, y: np.ndarray, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """The samples of the polyline (x, y) that draw it in ``columns`` pixel columns (M4): the
    x range cut into ``columns`` equal bins, in each the first, last, lowest and highest sample,
    in their order.  Every segment between bins is one of the line's own, and within a bin the
    kept samples reach the same vertical extent, so the drawn line is the same to a pixel.  A
    line of at most four samples per column, with a non-finite y or a decreasing x, is returned
    whole."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if (x.size <= 4 * columns or not np.all(np.isfinite(y)) or not np.all(np.isfinite(x))
            or np.any(np.diff(x) < 0) or x[-1] <= x[0]):
        return x, y
    bins = np.minimum(((x - x[0]) / (x[-1] - x[0]) * columns).astype(np.int64), columns - 1)
    first = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
    last = np.r_[first[1:], x.size] - 1
    by_value = np.lexsort((y, bins))            # within each bin (contiguous: x sorted) by y
    keep = np.unique(np.concatenate([first, last, by_value[first], by_value[last]]))
    return x[keep], y[keep]


def plot_line(ax, x, y, *args, **kwargs):
    """``ax.plot`` of the line (x, y) through its ``pixel_decimated`` samples at the panel's
    width; returns the ``Line2D``."""
    line, = ax.plot(*pixel_decimated(x, y, pixel_columns(ax)), *args, **kwargs)
    return line


def save(fig: Figure, path) -> Path:
    """Write ``fig`` to ``path`` as PNG at ``DPI``."""
    fig.savefig(path, dpi=DPI)
    return Path(path)


def text_overlaps(fig: Figure) -> list[str]:
    """What a fixed layout clipped, after a draw of ``fig``: each axes whose texts (tick labels,
    axis labels, title, legend) leave the figure, or enter the frame of another panel of the
    figure (a twin of the same panel excepted)."""
    renderer = fig.canvas.get_renderer()
    fig.draw_without_rendering()
    inside = fig.bbox
    frames = [ax.get_window_extent(renderer) for ax in fig.axes]
    found = []
    for i, ax in enumerate(fig.axes):
        box = ax.get_tightbbox(renderer)
        if box is None:
            continue
        if (box.x0 < inside.x0 - 0.5 or box.y0 < inside.y0 - 0.5 or box.x1 > inside.x1 + 0.5
                or box.y1 > inside.y1 + 0.5):
            found.append(f"axes {i} ({ax.get_ylabel()!r}) leaves the figure: {np.round(box.extents)}")
        for j, frame in enumerate(frames):
            if j == i or np.allclose(frame.extents, frames[i].extents):
                continue
            if box.overlaps(frame) and not frame.overlaps(frames[i]):
                dx = min(box.x1, frame.x1) - max(box.x0, frame.x0)
                dy = min(box.y1, frame.y1) - max(box.y0, frame.y0)
                if dx > 0.5 and dy > 0.5:
                    found.append(f"axes {i} ({ax.get_ylabel()!r}) enters axes {j}")
    if fig._suptitle is not None:
        title = fig._suptitle.get_window_extent(renderer)
        if any(title.overlaps(frame) for frame in frames) or title.y1 > inside.y1 + 0.5:
            found.append("the suptitle overlaps a panel or leaves the figure")
    return found
