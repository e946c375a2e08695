"""Pinhole camera with skew: the paper's intrinsic model, eq. (9), and projection, eqs. (2), (5).

Frames follow Drake's camera convention: the camera frame C has +z along the optical axis, +x
to the right of the image and +y down. Pixels ``p = [u, v]`` are in the convention of eq. (5):
``p = A m`` with ``m = [X/Z, Y/Z, 1]``.
"""

import numpy as np

from tbz_drake._checks import finite_array, finite_scalar, homogeneous_points, pose_matrix


def intrinsic_matrix(l1, l2, u0, v0, phi):
    """The intrinsic calibration matrix of eq. (9).

    Parameters
    ----------
    l1, l2 : float
        Products of the focal length and the pixel scale factors [px], both > 0.
    u0, v0 : float
        Principal point [px].
    phi : float
        Angle between the image axes [rad], in (0, pi); pi/2 means no skew.

    Returns
    -------
    A : (3, 3) ndarray
        ``[[l1, -l1 cot(phi), u0], [0, l2 / sin(phi), v0], [0, 0, 1]]``.
    """
    l1 = finite_scalar(l1, "l1")
    l2 = finite_scalar(l2, "l2")
    u0 = finite_scalar(u0, "u0")
    v0 = finite_scalar(v0, "v0")
    phi = finite_scalar(phi, "phi")
    if l1 <= 0.0 or l2 <= 0.0:
        raise ValueError(f"focal terms must be positive, got l1={l1:g}, l2={l2:g}")
    if not 0.0 < phi < np.pi:
        raise ValueError(f"phi must lie in (0, pi), got {phi:g}")
    with np.errstate(over="ignore", divide="ignore"):
        skew, scale = -l1 / np.tan(phi), l2 / np.sin(phi)
    if not (np.isfinite(skew) and np.isfinite(scale)):
        raise ValueError(f"phi = {phi:g} is too close to 0 or pi: the skew -l1 cot(phi) is not "
                         "finite")
    return np.array([
        [l1, skew, u0],
        [0.0, scale, v0],
        [0.0, 0.0, 1.0],
    ])


def intrinsic_parameters(A):
    """Invert eq. (9): return ``(l1, l2, u0, v0, phi)`` of an intrinsic matrix ``A``."""
    A = check_intrinsics(A, "A")
    l1 = A[0, 0]
    phi = float(np.arctan2(l1, -A[0, 1])) if A[0, 1] != 0.0 else np.pi / 2
    l2 = A[1, 1] * np.sin(phi)
    return float(l1), float(l2), float(A[0, 2]), float(A[1, 2]), phi


def check_intrinsics(A, name="A"):
    """Check that ``A`` has the upper-triangular form of eq. (9) with positive focal terms."""
    A = finite_array(A, name, shape=(3, 3))
    if A[1, 0] != 0.0 or A[2, 0] != 0.0 or A[2, 1] != 0.0 or A[2, 2] != 1.0:
        raise ValueError(f"{name} must be upper triangular with A[2, 2] = 1 (eq. 9)")
    if A[0, 0] <= 0.0 or A[1, 1] <= 0.0:
        raise ValueError(f"{name} must have positive focal terms on its diagonal")
    return A


def project_points(p_WP, X_WC, A):
    """Project world points into a camera, eqs. (2) and (5).

    Parameters
    ----------
    p_WP : (N, 3) array_like
        Points P in the world frame W [m].
    X_WC : (4, 4) array_like
        Pose of the camera frame C in W (homogeneous transform).
    A : (3, 3) array_like
        Intrinsics of eq. (9).

    Returns
    -------
    pixels : (N, 2) ndarray
        ``[u, v]`` of each point [px].
    depths : (N,) ndarray
        ``Z`` of each point in C [m].

    Raises
    ------
    ValueError
        If a point is at or behind the camera (``Z <= 0``), naming the first such point.
    """
    p_WP = finite_array(p_WP, "p_WP", shape=(None, 3))
    X_WC = pose_matrix(X_WC, "X_WC")
    A = check_intrinsics(A)
    p_CP = (p_WP - X_WC[:3, 3]) @ X_WC[:3, :3]
    depths = p_CP[:, 2]
    behind = np.flatnonzero(depths <= 0.0)
    if behind.size:
        i = int(behind[0])
        raise ValueError(
            f"point {i} is at or behind the camera (depth {depths[i]:.6g} m)")
    m = p_CP / depths[:, None]
    pixels = m @ A.T
    return pixels[:, :2], depths


def projection_rows(A, X_WC, X_WB):
    """``P = A [R_CB | p_CB]`` (3 nested lists of 4), the projection :func:`pinhole_rows`
    takes, of points on a body B at ``X_WB`` into a camera C at ``X_WC`` with intrinsics
    ``A``: ``R_CB = R_WC^T R_WB``, ``p_CB = R_WC^T (p_WB - p_WC)``. The poses are ``[R | p]``
    arrays (3, 4) or homogeneous (4, 4); for world points ``X_WB`` is the identity."""
    X_WC = np.asarray(X_WC, dtype=float)[:3]
    X_CB = X_WC[:, :3].T.dot(np.asarray(X_WB, dtype=float)[:3])
    X_CB[:, 3] -= X_WC[:, 3].dot(X_WC[:, :3])
    return np.asarray(A, dtype=float).dot(X_CB).tolist()


def pinhole_rows(P, points_B):
    """Eqs. (2) and (5) for a few points, in scalar arithmetic: ``(pixels, depths)``, the
    ``2N`` pixel coordinates ``u, v`` and the ``N`` depths ``Z`` [m] of the points ``points_B``
    (rows ``x, y, z`` in a frame B) through the projection ``P = A [R_CB | p_CB]`` (3 rows of 4,
    nested sequences, :func:`projection_rows`). A point at or behind the camera
    (``Z <= 1e-9``) keeps its numerators, unscaled. A frame's few markers cost less this way
    than through numpy's calls."""
    (a, b, c, d), (e, f, g, h), (i, j, k, t) = P
    pixels, depths = [], []
    for x, y, z in points_B:
        depth = i * x + j * y + k * z + t
        u, v = a * x + b * y + c * z + d, e * x + f * y + g * z + h
        if depth > 1e-9:
            u, v = u / depth, v / depth
        pixels += (u, v)
        depths.append(depth)
    return pixels, depths


def pixels_to_normalized(pixels, A):
    """Normalised coordinates ``m = A^-1 p`` of eqs. (11) and (13), as an ``(N, 3)`` array.

    ``pixels`` is ``(N, 2)`` or homogeneous ``(N, 3)``; the result has third coordinate 1 for
    finite points.
    """
    p = homogeneous_points(pixels, "pixels")
    A = check_intrinsics(A)
    return np.linalg.solve(A, p.T).T


def normalized_to_pixels(m, A):
    """Pixels ``p = A m`` of eq. (5) for ``(N, 3)`` normalised coordinates; returns ``(N, 2)``."""
    m = finite_array(m, "m", shape=(None, 3))
    A = check_intrinsics(A)
    p = m @ A.T
    return p[:, :2] / p[:, 2:3]


def project_directions(d_W, X_WC, A):
    """Vanishing points of world directions: homogeneous ``q = A R_CW d`` (section 3), one row
    per direction, each scaled to unit length (a direction parallel to the image plane has its
    vanishing point at infinity, ``q_z = 0``). Returns ``(M, 3)``."""
    d_W = finite_array(d_W, "d_W", shape=(None, 3))
    X_WC = pose_matrix(X_WC, "X_WC")
    q = d_W @ X_WC[:3, :3] @ check_intrinsics(A).T
    norms = np.linalg.norm(q, axis=1, keepdims=True)
    if np.any(norms == 0.0):
        raise ValueError("d_W has a zero direction")
    return q / norms
