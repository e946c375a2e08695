"""The 16-disc target's detector on synthetic images: the fills found where the anchors'
homography puts them, and with anchors hidden, from the last frame's markers (a memory passed
in and out, never kept)."""

import numpy as np
from synthetic import GRID_A as A
from synthetic import GRID_MARKERS_W as MARKERS_W
from synthetic import GRID_X_WC as X_WC
from synthetic import grid_image

from tbz_drake.targets import GRID_MARKERS_T
from tbz_drake.vision.camera import project_points
from tbz_drake.vision.grid import (
    GRID_ANCHORS,
    GridMarkerDetector,
)
from tbz_drake.vision.markers import plane_layout


def test_every_disc_is_found_where_it_projects():
    det, memory = GridMarkerDetector(plane_layout(GRID_MARKERS_T)).detect(grid_image())
    truth = project_points(MARKERS_W, X_WC, A)[0]
    assert det.valid.all()
    assert np.abs(det.pixels - truth).max() < 0.05
    assert len(memory[0]) == 16


def test_with_two_anchors_hidden_the_last_frame_places_the_fills():
    detector = GridMarkerDetector(plane_layout(GRID_MARKERS_T))
    _, memory = detector.detect(grid_image())
    hidden = (GRID_ANCHORS[0][0], GRID_ANCHORS[1][0])
    remembered, _ = detector.detect(grid_image(hidden), memory)
    fills = [k for k in range(16) if k not in [r for r, _ in GRID_ANCHORS]]
    assert remembered.valid[fills].all() and not remembered.valid[list(hidden)].any()
    truth = project_points(MARKERS_W, X_WC, A)[0]
    assert np.abs(remembered.pixels[fills] - truth[fills]).max() < 0.05
    # Without the memory two anchors fix no map: the fills are not looked for.
    alone = detector(grid_image(hidden))
    assert not alone.valid[fills].any()
