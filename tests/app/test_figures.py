"""The figures fit their titles: drawn at their saved size, no title runs past the picture's
left or right edge (they used to be cut off at both sides)."""

import matplotlib
import numpy as np
from conftest import scenario_of
from PIL import Image

from tbz_drake.app.figures import fit_titles, write_figures

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def _title_columns(path, rows):
    """The first and last pixel columns with ink in the top ``rows`` of a PNG."""
    image = np.asarray(Image.open(path).convert("L"))
    ink = np.flatnonzero((image[:rows] < 128).any(axis=0))
    return int(ink.min()), int(ink.max()), image.shape[1]


def test_every_figure_of_a_run_fits_its_titles(default_run, tmp_path):
    written = write_figures(default_run, scenario_of(), tmp_path)
    pngs = sorted(p for p in map(str, written) if p.endswith(".png"))
    assert len(pngs) >= 7
    for path in pngs:
        first, last, width = _title_columns(path, 60)
        assert first >= 2 and last <= width - 3, (path, first, last, width)


def test_a_title_too_wide_is_wrapped_and_one_that_fits_is_not(tmp_path):
    fig, ax = plt.subplots(figsize=(4, 3))
    fig.suptitle("a title far too long to be drawn on one line across a figure four inches "
                 "wide, which would be cut off at both of its sides")
    ax.set_title("short")
    assert fit_titles(fig)
    assert "\n" in fig.get_suptitle() and ax.get_title() == "short"
    renderer = fig.canvas.get_renderer()
    box = fig._suptitle.get_window_extent(renderer)
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width
    assert not fit_titles(fig)  # now it fits
    plt.close(fig)
