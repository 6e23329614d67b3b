"""``synth.plot_layout``: the fixed margins where they were asked for, the M4 decimation against
a per-bin loop and against the full line's rasterization, and the clipping check."""

import io

import matplotlib.image as mpimg
import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from synth.plot_layout import (DPI, Margins, figure, pixel_columns, pixel_decimated, place,
                               text_overlaps)


def test_the_panels_sit_at_the_margins_in_inches():
    m = Margins(left=0.9, right=0.3, bottom=0.6, top=0.8, wgap=0.7, hgap=0.25)
    fig, axes = figure(3, 2, (9.0, 8.0), m, squeeze=False)
    assert fig.dpi == DPI
    boxes = np.array([[ax.get_position().bounds for ax in row] for row in axes])   # x0, y0, w, h
    x0, y0, w, h = (boxes[..., i] for i in range(4))
    assert x0[0, 0] * 9.0 == pytest.approx(0.9)
    assert 9.0 - (x0[0, 1] + w[0, 1]) * 9.0 == pytest.approx(0.3)
    assert (x0[0, 1] - x0[0, 0] - w[0, 0]) * 9.0 == pytest.approx(0.7)
    assert y0[2, 0] * 8.0 == pytest.approx(0.6)
    assert 8.0 - (y0[0, 0] + h[0, 0]) * 8.0 == pytest.approx(0.8)
    assert (y0[0, 0] - y0[1, 0] - h[1, 0]) * 8.0 == pytest.approx(0.25)
    # 9 in less 0.9 + 0.3 + 0.7 of margins over two panels, at 110 dots per inch
    assert pixel_columns(axes[0, 0]) == int(np.ceil((9.0 - 1.9) / 2 * DPI))
    with pytest.raises(ValueError, match="no panel"):
        place(fig, 3, 2, Margins(5.0, 5.0, 0.5, 0.5))


def _by_loop(x, y, columns):
    """Per bin [x0 + k s, x0 + (k + 1) s) (the last one closed), by a plain loop: the kept
    indexes must hold the bin's first and last sample and reach its minimum and maximum."""
    edges = x[0] + (x[-1] - x[0]) * np.arange(columns + 1) / columns
    bins = []
    for k in range(columns):
        inside = [i for i in range(x.size) if edges[k] <= x[i] < edges[k + 1] or (k == columns - 1 and x[i] == x[-1])]
        if inside:
            bins.append((inside[0], inside[-1], min(y[i] for i in inside), max(y[i] for i in inside)))
    return bins


def test_decimation_keeps_each_bins_ends_and_extremes():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0.0, 2.0, 3000))
    y = np.cumsum(rng.normal(size=x.size))
    xd, yd = pixel_decimated(x, y, 50)
    assert xd.size < x.size / 5
    kept = np.searchsorted(x, xd)
    np.testing.assert_array_equal(x[kept], xd)
    np.testing.assert_array_equal(y[kept], yd)
    assert np.all(np.diff(kept) > 0)                        # in order, no sample twice
    for first, last, low, high in _by_loop(x, y, 50):
        mine = kept[(kept >= first) & (kept <= last)]
        assert first in mine and last in mine
        assert y[mine].min() == low and y[mine].max() == high
    # few samples per column, a gap (NaN) or a non-monotone x: the line is drawn whole
    for xs, ys in ((x[:150], y[:150]), (x, np.where(x > 1.0, np.nan, y)), (x[::-1], y)):
        out = pixel_decimated(xs, ys, 50)
        np.testing.assert_array_equal(out[0], xs)
        np.testing.assert_array_equal(out[1], ys)


def _png(x, y, columns_of_data: bool) -> np.ndarray:
    fig, ax = figure(1, 1, (4.0, 1.5), Margins(0.0, 0.0, 0.0, 0.0))
    ax.set_axis_off()
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y.min() - 0.5, y.max() + 0.5)
    xs, ys = pixel_decimated(x, y, pixel_columns(ax)) if columns_of_data else (x, y)
    ax.plot(xs, ys, color="k", lw=1.0, antialiased=False)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    return mpimg.imread(io.BytesIO(buf.getvalue()))


def test_the_decimated_line_draws_the_same_pixels_to_one_pixel():
    """A 20 000-sample random walk on a 440-pixel wide panel, drawn without antialiasing whole
    and through its M4 samples (under 4 per column): every pixel either lights has a lit
    neighbour (3 x 3) in the other; 3.4 % of the lit pixels differ (matplotlib's own path
    simplification of the whole line moves 0.6 %, also within one pixel)."""
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 1.0, 20_000)
    y = np.cumsum(rng.normal(size=x.size))
    whole, drawn = _png(x, y, False)[..., 0] < 0.5, _png(x, y, True)[..., 0] < 0.5
    assert pixel_decimated(x, y, 440)[0].size < 4 * 440
    assert whole.sum() > 5_000
    ring = np.ones((3, 3), bool)
    assert not np.any(drawn & ~binary_dilation(whole, ring))
    assert not np.any(whole & ~binary_dilation(drawn, ring))
    assert np.sum(whole != drawn) <= 0.05 * whole.sum()


def test_the_clipping_check_finds_a_label_outside_and_a_label_in_the_neighbour():
    def two_panels(m):
        fig, axes = figure(1, 2, (6.0, 3.0), m)
        for ax in axes:
            ax.plot([0, 1], [-1000.5, 1000.5])
            ax.set_ylabel("torque (N m)")
        return fig
    assert text_overlaps(two_panels(Margins(0.9, 0.2, 0.6, 0.3, wgap=1.0))) == []
    found = text_overlaps(two_panels(Margins(0.1, 0.2, 0.6, 0.3, wgap=1.0)))
    assert len(found) == 1 and "axes 0" in found[0] and "leaves the figure" in found[0]
    found = text_overlaps(two_panels(Margins(0.9, 0.2, 0.6, 0.3, wgap=0.1)))
    assert found == ["axes 1 ('torque (N m)') enters axes 0"]
