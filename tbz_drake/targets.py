"""The target plate: which model the scene loads and where its features are.

``target: !Discs {}`` (the default), ``!Grid {}`` or ``!Points {markers_T: [...]}``. A rendered
camera sees the model's own discs, so it needs ``!Discs`` or ``!Grid``; ideal cameras project
any coplanar layout (``!Points``, on the discs' plate).
"""

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tbz_drake.vision.grid import GridMarkerDetector
from tbz_drake.vision.markers import MarkerDetector, plane_layout

#: Marker centres of models/target.sdf in the plate frame T (top surface z = 0) [m].
DISC_MARKERS_T = ((-0.05, -0.05, 0.0), (0.05, -0.05, 0.0), (0.05, 0.05, 0.0),
                  (-0.05, 0.05, 0.0))

#: Marker centres of models/target_grid.sdf: a 4x4 grid, 4 cm apart, x fastest [m].
GRID_MARKERS_T = tuple((x, y, 0.0) for y in (-0.06, -0.02, 0.02, 0.06)
                       for x in (-0.06, -0.02, 0.02, 0.06))


@dataclass
class Discs:
    """models/target.sdf: a white plate with 4 coloured discs (red, green, blue, yellow)."""

    model: ClassVar[str] = "target.sdf"

    @property
    def markers_T(self):
        """The features' centres in the plate frame T [m] (N, 3 lists)."""
        return [list(m) for m in DISC_MARKERS_T]

    def detector(self):
        """The detector of the model's features in a rendered image."""
        return MarkerDetector(layout=plane_layout(self.markers_T))

    def check(self, scenario, name="target"):
        """Nothing to check: the model fixes everything."""


@dataclass
class Grid:
    """models/target_grid.sdf: 16 discs on a 4x4 grid, 4 coloured anchors at the corners and
    12 magenta discs."""

    model: ClassVar[str] = "target_grid.sdf"

    @property
    def markers_T(self):
        """The features' centres in the plate frame T [m] (N, 3 lists)."""
        return [list(m) for m in GRID_MARKERS_T]

    def detector(self):
        """The anchors first, then the rest where their homography puts them."""
        return GridMarkerDetector(plane_layout(self.markers_T))

    def check(self, scenario, name="target"):
        """Nothing to check: the model fixes everything."""


@dataclass
class Points:
    """Any coplanar layout of features on the discs' plate, for ideal cameras (which project
    the points; a renderer would draw the 4 discs instead)."""

    model: ClassVar[str] = "target.sdf"
    markers_T: list[list[float]] = field(default_factory=lambda: [list(m) for m in DISC_MARKERS_T])
    """The features' centres in the plate frame T [m]: at least 4 coplanar points, no 3 of 4
    on a line."""

    def detector(self):
        """None: a rendered camera cannot see these points."""
        return None

    def check(self, scenario, name="target"):
        """Raise ``ValueError`` naming the field unless the points fix a homography."""
        if len(self.markers_T) < 4 or any(len(m) != 3 for m in self.markers_T):
            raise ValueError(f"{name}.markers_T: needs at least 4 points of 3 coordinates")
        check_marker_plane(np.asarray(self.markers_T, dtype=float), f"{name}.markers_T")


#: The ``target`` choice.
TargetChoice = Discs | Grid | Points


def check_marker_plane(p, name="markers_T"):
    """Raise ``ValueError`` naming ``name`` unless the (N, 3) points are finite, coplanar, not
    collinear and, for 4 points, have no 3 on a line."""
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: contains a non-finite value")
    d = p - p.mean(axis=0)
    _, sigma, Vt = np.linalg.svd(d)
    size = max(sigma[0], 1e-12)
    if sigma[0] < 1e-6:
        raise ValueError(f"{name}: the markers coincide")
    if sigma[1] < 1e-3 * size:
        raise ValueError(f"{name}: the markers are collinear; the homography needs 4 "
                         "points in general position on a plane")
    off = np.abs(d @ Vt[2])
    if off.max() > 1e-6 + 1e-4 * size:
        raise ValueError(f"{name}: the markers are not coplanar (marker {off.argmax() + 1} "
                         f"is {off.max():.3g} m off their plane); the homography needs a plane")
    if len(p) == 4:
        for triple in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
            a, b, c = p[list(triple)]
            area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
            if area < 1e-3 * size ** 2:
                raise ValueError(f"{name}: markers {triple[0] + 1}, {triple[1] + 1} and "
                                 f"{triple[2] + 1} are collinear; the homography needs 4 "
                                 "points with no 3 on a line")
