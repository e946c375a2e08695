"""The 16-disc target's detector (models/target_grid.sdf): more discs than colours, so a few
coloured anchors are found over the whole image and the rest, all one colour, in windows where
the anchors' homography puts them (docs/cameras.md, the 16-disc target)."""

import numpy as np

from tbz_drake._checks import finite_array
from tbz_drake.vision.markers import (
    MarkerDetections,
    _check_colors,
    _homography,
    _moments,
    _poles,
    _shape_misfit,
    coverage,
    extract_markers,
)

#: The anchors of models/target_grid.sdf: its corner markers (0-based rows of its 16) and their
#: colours; every other disc is :data:`GRID_FILL_COLOR`.
GRID_ANCHORS = ((0, (1, 0, 0)), (3, (0, 1, 0)), (12, (1, 1, 0)), (15, (0, 0, 1)))
GRID_FILL_COLOR = (1, 0, 1)
#: Disc radius of models/target_grid.sdf [m].
GRID_DISC_RADIUS = 0.008


class GridMarkerDetector:
    """Markers of a target with more discs than colours (models/target_grid.sdf): a few
    anchors of distinct colours, found over the whole image by :func:`extract_markers`, and
    discs of one shared colour, each looked for in a window around where the anchors'
    homography (from the layout to the image) puts it.

    ``layout`` (N, 2) is every marker's plane coordinates in metres (:func:`plane_layout`);
    ``anchors`` the ``(row, colour)`` of each anchor; ``disc_radius`` [m] sizes the windows.
    With fewer than 4 anchors in view, the last frame's markers (at least 4 valid) give the
    homography instead, or failing that the affine map through 3 anchors; with none of these,
    the shared-colour discs are ``missing``. Each window is
    1.6 predicted disc radii plus ``margin`` pixels; a disc whose core reaches the window's edge
    is ``not_an_ellipse`` (misplaced, or merged with a neighbour), one outside the image
    ``at_border``. The centres are corrected for perspective as :func:`extract_markers` does.
    Returns :class:`MarkerDetections` for all N, as :class:`MarkerDetector` does.
    """

    def __init__(self, layout, anchors=GRID_ANCHORS, fill_color=GRID_FILL_COLOR,
                 disc_radius=GRID_DISC_RADIUS, *, core_threshold=0.6, min_core_pixels=8,
                 max_shape_residual=0.12, max_shape_gap=0.8, margin=3):
        self.layout = finite_array(layout, "layout", shape=(None, 2))
        rows = [int(r) for r, _ in anchors]
        if len(set(rows)) != len(rows) or min(rows) < 0 or max(rows) >= len(self.layout):
            raise ValueError(f"anchors: rows must be distinct markers of the {len(self.layout)}")
        if len(rows) < 4:
            raise ValueError("anchors: a homography needs at least 4")
        self.anchor_rows = np.array(rows)
        self.anchor_colors = _check_colors([c for _, c in anchors])
        self.fill_color = _check_colors([fill_color])[0]
        if any((c == self.fill_color).all() for c in self.anchor_colors):
            raise ValueError("fill_color: must differ from the anchors' colours")
        self.disc_radius = float(disc_radius)
        self.options = dict(core_threshold=core_threshold, min_core_pixels=min_core_pixels,
                            max_shape_residual=max_shape_residual, max_shape_gap=max_shape_gap)
        self.margin = int(margin)
        self.fill_rows = np.setdiff1d(np.arange(len(self.layout)), self.anchor_rows)

    #: It remembers the last frame's markers (:meth:`detect`), so a system that runs it keeps
    #: that memory in its state.
    remembers = True

    def __len__(self):
        return len(self.layout)

    def _predictor(self, anchors, last):
        ok = np.flatnonzero(anchors.valid)
        if len(ok) >= 4:
            return _homography(self.layout[self.anchor_rows[ok]], anchors.pixels[ok])
        if last is not None and len(last[0]) >= 4:
            return _homography(self.layout[last[0]], last[1])
        if len(ok) == 3:
            # The affine map through 3 anchors: off by the perspective, a few pixels across
            # the plate, which the windows absorb; the fills it finds then fix the homography.
            src = np.c_[self.layout[self.anchor_rows[ok]], np.ones(3)]
            try:
                M = np.linalg.solve(src, anchors.pixels[ok])
            except np.linalg.LinAlgError:
                return None
            return np.vstack([M.T, [0.0, 0.0, 1.0]])
        return None

    def __call__(self, image):
        """The :class:`MarkerDetections` of one (H, W, 3 or 4) uint8 image, for all markers,
        with no memory of an earlier frame."""
        return self.detect(image)[0]

    def detect(self, image, memory=None):
        """``(MarkerDetections, memory)`` of a frame, given the ``memory`` the last frame
        returned (``None`` at first): with fewer than 4 anchors in view, the last frame's
        markers place the windows of the fills. This object keeps no state."""
        image = np.asarray(image)
        q = self.options
        anchors = extract_markers(image, self.anchor_colors,
                                  layout=self.layout[self.anchor_rows],
                                  core_threshold=q["core_threshold"],
                                  min_core_pixels=q["min_core_pixels"],
                                  max_shape_residual=q["max_shape_residual"],
                                  max_shape_gap=q["max_shape_gap"])
        n = len(self.layout)
        pixels = np.full((n, 2), np.nan)
        centres = np.full((n, 2), np.nan)
        valid = np.zeros(n, dtype=bool)
        reason = ["missing"] * n
        area, residual, gap = np.zeros(n), np.full(n, np.nan), np.full(n, np.nan)
        a = self.anchor_rows
        pixels[a], centres[a], valid[a] = anchors.pixels, anchors.ellipse_centres, anchors.valid
        area[a], residual[a], gap[a] = anchors.area, anchors.shape_residual, anchors.shape_gap
        for k, r in zip(a, anchors.reason, strict=False):
            reason[k] = r
        H = self._predictor(anchors, memory)
        if H is not None and (H @ np.r_[self.layout.mean(axis=0), 1.0])[2] < 0.0:
            H = -H  # a DLT's sign is arbitrary: the plate's points are in front, w > 0
        covs = np.zeros((n, 2, 2))
        height, width = image.shape[:2]
        if H is not None:
            for k in self.fill_rows:
                x, y = self.layout[k]
                h = H @ np.array([x, y, 1.0])
                if not h[2] > 0.0:
                    continue
                u, v = h[:2] / h[2]
                J = (H[:2, :2] - np.outer(h[:2] / h[2], H[2, :2])) / h[2]
                radius = np.sqrt(abs(np.linalg.det(J))) * self.disc_radius
                half = int(np.ceil(1.6 * radius)) + self.margin
                r0, c0 = int(np.floor(v)) - half, int(np.floor(u)) - half
                r1, c1 = int(np.floor(v)) + half + 1, int(np.floor(u)) + half + 1
                if r0 < 1 or c0 < 1 or r1 > height - 1 or c1 > width - 1:
                    reason[k] = "at_border"
                    continue
                alpha = coverage(image[r0:r1, c0:c1, :3], self.fill_color)
                core = alpha > q["core_threshold"]
                if core.sum() < q["min_core_pixels"]:
                    continue
                if core[0].any() or core[-1].any() or core[:, 0].any() or core[:, -1].any():
                    reason[k] = "not_an_ellipse"
                    continue
                alpha = alpha.ravel().astype(float)
                ii, jj = np.divmod(np.arange(alpha.size), c1 - c0)
                points = np.c_[jj + c0 + 0.5, ii + r0 + 0.5]
                total, mean, cov = _moments(points, alpha)
                area[k] = total
                residual[k], gap[k] = _shape_misfit(points, alpha, mean, cov)
                if not (residual[k] <= q["max_shape_residual"] and gap[k] <= q["max_shape_gap"]):
                    reason[k] = "not_an_ellipse"
                    continue
                centres[k], covs[k], valid[k], reason[k] = mean, cov, True, "ok"
        fills = self.fill_rows[valid[self.fill_rows]]
        ok = np.flatnonzero(valid)
        if len(fills) and len(ok) >= 4:
            pixels[fills] = centres[fills]
            for _ in range(2):  # the perspective correction of extract_markers, for the fills
                G = _homography(self.layout[ok], pixels[ok])
                line = np.linalg.inv(G).T @ np.array([0.0, 0.0, 1.0])
                pixels[fills] = _poles(centres[fills], covs[fills], line)
        elif len(fills):
            pixels[fills] = centres[fills]
        memory = (ok, pixels[ok].copy()) if len(ok) >= 4 else None
        return MarkerDetections(pixels, valid, tuple(reason), area, residual, gap, centres), memory
