"""Synthetic ground truth for the math tests: random cameras, planes and poses."""

from dataclasses import dataclass

import numpy as np

from tbz_drake.geometry import look_at, pose, rotation_from_vector
from tbz_drake.vision.camera import intrinsic_matrix, project_points


def random_intrinsics(rng, skew=True):
    l1 = rng.uniform(500.0, 1600.0)
    return intrinsic_matrix(l1, l1 * rng.uniform(0.9, 1.1), rng.uniform(280.0, 360.0),
                            rng.uniform(200.0, 280.0),
                            rng.uniform(1.45, 1.69) if skew else np.pi / 2)


def perturbed_intrinsics(A, rng, focal=0.15, centre=20.0, skew=0.05):
    """A best guess ``A_hat`` off the truth by up to the given relative / absolute errors."""
    from tbz_drake.vision.camera import intrinsic_parameters

    l1, l2, u0, v0, phi = intrinsic_parameters(A)
    return intrinsic_matrix(l1 * (1 + rng.uniform(-focal, focal)),
                            l2 * (1 + rng.uniform(-focal, focal)),
                            u0 + rng.uniform(-centre, centre), v0 + rng.uniform(-centre, centre),
                            phi + rng.uniform(-skew, skew))


def random_rotation(rng, max_angle=np.pi):
    axis = rng.normal(size=3)
    return rotation_from_vector(axis / np.linalg.norm(axis) * rng.uniform(0.0, max_angle))


@dataclass
class PlaneScene:
    """Two cameras (from = D, to = C) viewing N points on a plane."""

    A: np.ndarray
    X_WD: np.ndarray
    X_WC: np.ndarray
    p_WM: np.ndarray
    p_D: np.ndarray
    """(N, 2) pixels in the from camera."""
    p_C: np.ndarray
    """(N, 2) pixels in the to camera."""
    R: np.ndarray
    """R_CD."""
    x_h: np.ndarray
    """p_CD (in C) over the plane distance from D."""
    n: np.ndarray
    """Unit plane normal in D, pointing away from D (n^T m > 0)."""
    d: float
    Z_D: np.ndarray
    Z_C: np.ndarray

    @property
    def H(self):
        return self.R + np.outer(self.x_h, self.n)

    @property
    def G(self):
        return self.A @ self.H @ np.linalg.inv(self.A)


def plane_scene(rng, n_points=4, A=None, max_tilt=0.7, motion=0.25, max_rotation=0.5):
    """A random plane through the origin, seen from D at ~0.6 m and from a nearby C."""
    A = random_intrinsics(rng) if A is None else A
    normal_W = rotation_from_vector(rng.normal(size=3) * max_tilt / 2) @ [0.0, 0.0, 1.0]
    t1 = np.cross(normal_W, [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(normal_W, t1)
    while True:
        uv = rng.uniform(-0.08, 0.08, size=(n_points, 2))
        pts = uv[:, :1] * t1 + uv[:, 1:] * t2
        if n_points != 4 or _general_position(uv):
            break
    centre = normal_W * rng.uniform(0.4, 0.8) + rng.uniform(-0.05, 0.05, size=3)
    X_WD = look_at(centre, rng.uniform(-0.02, 0.02, size=3), up_W=(0.0, 1.0, 0.0))
    X_DC = pose(random_rotation(rng, max_rotation), rng.uniform(-motion, motion, size=3) * 0.4)
    X_WC = X_WD @ X_DC
    p_D, Z_D = project_points(pts, X_WD, A)
    p_C, Z_C = project_points(pts, X_WC, A)
    X_CD = np.linalg.inv(X_WC) @ X_WD
    n_D = X_WD[:3, :3].T @ -normal_W
    d = float(n_D @ (X_WD[:3, :3].T @ (pts[0] - X_WD[:3, 3])))
    if d < 0:
        n_D, d = -n_D, -d
    return PlaneScene(A, X_WD, X_WC, pts, p_D, p_C, X_CD[:3, :3], X_CD[:3, 3] / d, n_D, d,
                      Z_D, Z_C)


def _general_position(uv):
    for skip in range(4):
        q = np.delete(uv, skip, axis=0)
        e1, e2 = q[1] - q[0], q[2] - q[0]
        area = abs(e1[0] * e2[1] - e1[1] * e2[0])
        if area < 1e-3:
            return False
    return True


PLATE_RGB = (242, 242, 242)


def disc_image(A, X_WC, centres_W, normal_W, radius, colors, width=640, height=480,
               supersample=8, background=PLATE_RGB):
    """An anti-aliased RGBA image of flat discs (``colors`` on-channel flags) on a plain
    background, by supersampling each pixel ``supersample^2`` times and intersecting the rays
    with the discs' plane. Independent of the renderer and of the extractor."""
    image = np.empty((height, width, 4), dtype=np.float64)
    image[..., :3] = background
    image[..., 3] = 255
    X_CW = np.linalg.inv(X_WC)
    A_inv = np.linalg.inv(A)
    n_C = X_CW[:3, :3] @ np.asarray(normal_W, dtype=float)
    offsets = (np.arange(supersample) + 0.5) / supersample
    for centre_W, color in zip(centres_W, colors, strict=False):
        c_C = X_CW[:3, :3] @ centre_W + X_CW[:3, 3]
        # Bounding box from the projected rim.
        t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        u_axis = np.cross(normal_W, [1.0, 0.0, 0.0])
        if np.linalg.norm(u_axis) < 1e-6:
            u_axis = np.cross(normal_W, [0.0, 1.0, 0.0])
        u_axis /= np.linalg.norm(u_axis)
        v_axis = np.cross(normal_W, u_axis)
        rim = centre_W + radius * (np.outer(np.cos(t), u_axis) + np.outer(np.sin(t), v_axis))
        uv = project_points(rim, X_WC, A)[0]
        j0, i0 = np.floor(uv.min(axis=0)).astype(int) - 2
        j1, i1 = np.ceil(uv.max(axis=0)).astype(int) + 2
        j0, i0, j1, i1 = max(j0, 0), max(i0, 0), min(j1, width), min(i1, height)
        if j0 >= j1 or i0 >= i1:
            continue
        jj, ii = np.meshgrid(np.arange(j0, j1), np.arange(i0, i1))
        su = (jj[..., None, None] + offsets[None, None, :, None]).reshape(*jj.shape, -1)
        sv = (ii[..., None, None] + offsets[None, None, None, :]).reshape(*ii.shape, -1)
        rays = np.stack([su, sv, np.ones_like(su)], axis=-1) @ A_inv.T
        depth = (n_C @ c_C) / (rays @ n_C)
        points = rays * depth[..., None]
        inside = np.linalg.norm(points - c_C, axis=-1) <= radius
        alpha = inside.mean(axis=-1)[..., None]
        patch = image[i0:i1, j0:j1, :3]
        image[i0:i1, j0:j1, :3] = alpha * 255.0 * np.asarray(color) + (1 - alpha) * patch
    return np.round(image).astype(np.uint8)


#: The 16-disc target (models/target_grid.sdf) seen square-on from 0.45 m, for the grid tests.
GRID_A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
GRID_X_WC = look_at([0.63, 0.04, 0.45], [0.6, 0.0, 0.0], up_W=(1.0, 0.0, 0.0))


def _grid():
    from tbz_drake.targets import GRID_MARKERS_T
    from tbz_drake.vision.grid import GRID_ANCHORS, GRID_FILL_COLOR

    colors = [GRID_FILL_COLOR] * 16
    for row, color in GRID_ANCHORS:
        colors[row] = color
    return np.asarray(GRID_MARKERS_T) + np.array([0.6, 0.0, 0.0]), colors


GRID_MARKERS_W, GRID_COLORS = _grid()


def grid_image(hidden=()):
    """The 16-disc target's RGBA image with the markers ``hidden`` (0-based rows) left out."""
    from tbz_drake.vision.grid import GRID_DISC_RADIUS

    keep = [k for k in range(16) if k not in hidden]
    return disc_image(GRID_A, GRID_X_WC, GRID_MARKERS_W[keep], [0.0, 0.0, 1.0],
                      GRID_DISC_RADIUS, [GRID_COLORS[k] for k in keep])


def same_up_to_scale(G, G_true):
    """The distance between two homographies up to their scale and sign."""
    G = G / np.linalg.norm(G)
    G_true = G_true / np.linalg.norm(G_true)
    return min(np.linalg.norm(G - G_true), np.linalg.norm(G + G_true))


def solutions_contain(solutions, R, x_h, n, tol):
    """Whether one of the decompositions ``solutions`` is ``(R, x_h, n)`` within ``tol``."""
    return any(np.allclose(s.R, R, atol=tol) and np.allclose(s.x_h, x_h, atol=tol)
               and np.allclose(s.n, n, atol=tol) for s in solutions)
