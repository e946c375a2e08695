"""Euclidean homographies and their decomposition, eqs. (19)-(28): ``H_hat = A_hat^-1 G A_hat``,
its normalisations, the solutions of ``H = R + x_h n^T``, the choice among them, the rotation
with a held normal, the rotation from vanishing points, and the depth ratios.

Conventions
-----------
* A Euclidean homography ``H = R + x_h n^T`` (eq. 21) maps normalised coordinates of the from
  frame to the to frame, ``m_to = alpha H m_from``; ``R`` is the rotation of the from frame in
  the to frame (``R_CD`` for current C and desired D), ``n`` the unit plane normal in the from
  frame and ``x_h`` the translation divided by the plane distance, so ``n^T m_from > 0`` for
  points in front of the from camera.
* "Normalised" ``H`` has middle singular value 1 and positive determinant.
"""

from typing import NamedTuple

import numpy as np

from tbz_drake._checks import finite_array, homogeneous_points
from tbz_drake.vision.camera import check_intrinsics
from tbz_drake.vision.homography import estimate_homography


class Decomposition(NamedTuple):
    """One solution of ``H = R + x_h n^T`` (eq. 21)."""

    R: np.ndarray
    """(3, 3) rotation of the from frame in the to frame."""
    x_h: np.ndarray
    """(3,) translation over plane distance, in the to frame [1]."""
    n: np.ndarray
    """(3,) unit plane normal in the from frame."""


def euclidean_homography(G, A_hat):
    """Estimated Euclidean homography ``H_hat = A_hat^-1 G A_hat`` of eqs. (22)-(23).

    With ``G = A H_d A^-1`` this equals ``A_tilde H_d A_tilde^-1``, ``A_tilde = A_hat^-1 A``.
    ``A_hat`` is used on both sides by design (eqs. 11, 13). The result keeps ``G``'s scale.
    """
    G = finite_array(G, "G", shape=(3, 3))
    A_hat = check_intrinsics(A_hat, "A_hat")
    return np.linalg.solve(A_hat, G @ A_hat)


def normalize_homography(H):
    """Scale ``H`` so that its middle singular value is 1 and its determinant positive.

    A physical ``H = R + x_h n^T`` has ``det H = d / d* > 0`` (the camera stays on one side of
    the plane), which fixes the sign.
    """
    H = finite_array(H, "H", shape=(3, 3))
    s = np.linalg.svd(H, compute_uv=False)
    if s[1] <= 0.0:
        raise ValueError("H is rank deficient (middle singular value 0)")
    H = H / s[1]
    return -H if np.linalg.det(H) < 0 else H


def plane_basis(n):
    """Unit ``v1, v2`` with ``(v1, v2, n)`` a right-handed orthonormal frame, for a unit ``n``."""
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    v1 = np.cross(n, helper)
    v1 /= np.linalg.norm(v1)
    return v1, np.cross(n, v1)


def normalize_in_plane(H, n):
    """Scale ``H`` so that it keeps the length of in-plane directions on average:
    ``(|H v1|^2 + |H v2|^2) / 2 = 1`` for the plane basis ``v1, v2`` of the unit normal ``n``.

    For ``H = R + x_h n^T`` (eq. 21) ``H v = R v`` when ``n^T v = 0``, so this is the scale of
    eq. (21) exactly, like the middle singular value. Unlike the middle singular value it is
    smooth: at the teach-by-zooming equilibrium two singular values of ``H_hat`` meet, and
    normalising by the middle one there made ``alpha_1`` (eq. 57) kink and ``e_v`` stall on a
    plateau for tens of seconds. ``H`` should already have a positive determinant.
    """
    H = finite_array(H, "H", shape=(3, 3))
    v1, v2 = plane_basis(finite_array(n, "n", shape=(3,)) / np.linalg.norm(n))
    scale = np.sqrt(0.5 * (np.sum((H @ v1) ** 2) + np.sum((H @ v2) ** 2)))
    if scale == 0.0:
        raise ValueError("H maps the plane's directions to zero")
    return H / scale


def decompose_homography(H, tol=1e-9):
    """Every ``(R, x_h, n)`` with ``H = R + x_h n^T``, R in SO(3) and ``|n| = 1`` (eq. 21).

    The SVD method of Faugeras as given by Ma, Soatto, Kosecka and Sastry, *An Invitation to 3-D
    Vision*, section 5.3. ``H`` is normalised first (:func:`normalize_homography`). The generic
    case has four solutions, in two pairs ``(R, x_h, n)`` and ``(R, -x_h, -n)``; the points'
    visibility (``n^T m_from > 0``), applied by :func:`select_decomposition`, keeps two.

    When ``H`` is a rotation (``x_h = 0``) the normal is unobservable: one solution is returned
    with ``x_h = 0`` and ``n = [0, 0, 1]`` as a placeholder that callers should not trust.

    Returns
    -------
    list of Decomposition
    """
    H = normalize_homography(H)
    _, s2, Vt = np.linalg.svd(H.T @ H)
    V = Vt.T
    if np.linalg.det(V) < 0:
        V[:, 2] = -V[:, 2]
    s1, s3 = s2[0], s2[2]
    if s1 - s3 < tol:
        U, _, Wt = np.linalg.svd(H)
        R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Wt)]) @ Wt
        return [Decomposition(R, np.zeros(3), np.array([0.0, 0.0, 1.0]))]
    v1, v2, v3 = V[:, 0], V[:, 1], V[:, 2]
    a = np.sqrt(max(1.0 - s3, 0.0))
    b = np.sqrt(max(s1 - 1.0, 0.0))
    c = np.sqrt(s1 - s3)
    solutions = []
    for sign in (1.0, -1.0):
        u = (a * v1 + sign * b * v3) / c
        U = np.column_stack([v2, u, np.cross(v2, u)])
        Hv2, Hu = H @ v2, H @ u
        W = np.column_stack([Hv2, Hu, np.cross(Hv2, Hu)])
        R = W @ U.T
        n = np.cross(v2, u)
        x_h = (H - R) @ n
        solutions.append(Decomposition(R, x_h, n))
        solutions.append(Decomposition(R, -x_h, -n))
    # When s1 or s3 equals 1 the two pairs coincide.
    unique = []
    for sol in solutions:
        if not any(np.allclose(sol.R, u.R, atol=1e-9) and np.allclose(sol.n, u.n, atol=1e-9)
                   for u in unique):
            unique.append(sol)
    return unique


def select_decomposition(solutions, m_from=None, n_held=(0.0, 0.0, 1.0)):
    """Choose the physical decomposition: visible points, then the normal nearest ``n_held``.

    Parameters
    ----------
    solutions : list of Decomposition
        From :func:`decompose_homography`.
    m_from : (N, 3) array_like, optional
        Normalised coordinates of the plane's points in the from frame. A solution is kept only
        if every point lies in front of the plane's camera side, ``n^T m_from > 0``.
    n_held : (3,) array_like
        The plane normal held from earlier ticks, or the prior ``[0, 0, 1]`` (target roughly
        facing the from camera, see docs/design.md section 4.2).

    Raises
    ------
    ValueError
        If no solution keeps the points visible.
    """
    n_held = finite_array(n_held, "n_held", shape=(3,))
    candidates = list(solutions)
    if m_from is not None:
        m_from = finite_array(m_from, "m_from", shape=(None, 3))
        candidates = [s for s in candidates if np.all(m_from @ s.n > 0.0)]
        if not candidates:
            raise ValueError("no decomposition keeps every point in front of the camera")
    return max(candidates, key=lambda s: float(s.n @ n_held))


def normal_constrained_rotation(H, n):
    """Rotation estimate from ``H`` given the plane normal ``n`` (docs/design.md section 2.3).

    For in-plane directions ``v`` (``n^T v = 0``) eq. (21) gives ``H v = R v``. With ``v1, v2``
    orthonormal and orthogonal to ``n``, ``M = [H v1, H v2, H v1 x H v2] [v1, v2, n]^T`` is
    projected onto SO(3) by an SVD. Unlike the analytic decomposition this stays well
    conditioned as ``H -> I``, so the rotation error does not chatter near convergence.

    ``H`` should be normalised (:func:`normalize_homography`); ``n`` is a unit normal in the from
    frame.
    """
    H = finite_array(H, "H", shape=(3, 3))
    n = finite_array(n, "n", shape=(3,))
    norm = np.linalg.norm(n)
    if norm < 1e-12:
        raise ValueError("n must be a non-zero normal")
    n = n / norm
    v1, v2 = plane_basis(n)
    Hv1, Hv2 = H @ v1, H @ v2
    M = np.column_stack([Hv1, Hv2, np.cross(Hv1, Hv2)]) @ np.vstack([v1, v2, n])
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def rotation_from_vanishing_points(q_from, q_to, A_hat):
    """``R_hat_d = A_hat^-1 G_inf A_hat / det(.)^(1/3)`` from vanishing points (section 3).

    ``q_from``, ``q_to`` are ``(N, 2)`` or homogeneous ``(N, 3)`` vanishing points of N >= 4
    directions, no 3 coplanar (their vanishing points would be collinear). The result is similar
    to the true rotation, ``A_tilde R_d A_tilde^-1`` (eq. 25), **only when one camera took both
    images** (teach by showing): under zoom the vanishing points scale with the focal length and
    the result is not similar to a rotation (docs/design.md section 2.4).
    """
    A_hat = check_intrinsics(A_hat, "A_hat")
    # On the rays A_hat^-1 q the DLT is well conditioned and returns A_hat^-1 G_inf A_hat.
    rays_from = np.linalg.solve(A_hat, homogeneous_points(q_from, "q_from", 4).T).T
    rays_to = np.linalg.solve(A_hat, homogeneous_points(q_to, "q_to", 4).T).T
    R_hat = estimate_homography(rays_from, rays_to, refine=False, conditioning="unit_rows")
    return R_hat / np.cbrt(np.linalg.det(R_hat))


def normalize_by_rotation(H_hat, R_hat):
    """Scale ``H_hat`` by the repeated eigenvalue of ``H_hat R_hat^-1`` (vanishing-point mode).

    ``H R^-1 = I + x_h (R n)^T`` has eigenvalues 1, 1 and ``1 + n^T R^T x_h``, and similarity by
    ``A_tilde`` keeps them, so the repeated one is the scale of ``H_hat``.
    """
    H_hat = finite_array(H_hat, "H_hat", shape=(3, 3))
    R_hat = finite_array(R_hat, "R_hat", shape=(3, 3))
    ev = np.linalg.eigvals(np.linalg.solve(R_hat.T, H_hat.T).T)
    gaps = [abs(ev[i] - ev[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    i, j = ((0, 1), (0, 2), (1, 2))[int(np.argmin(gaps))]
    scale = float(np.real(ev[i] + ev[j]) / 2.0)
    if scale == 0.0:
        raise ValueError("H_hat R_hat^-1 has a zero repeated eigenvalue")
    return H_hat / scale


def depth_ratios(H_n, m_from):
    """Depth ratios ``alpha_i = Z_from_i / Z_to_i`` from ``m_to = alpha_i H_n m_from`` (eq. 22).

    ``m_from`` is ``(N, 3)`` with third coordinate 1 and the ``m_to`` have third coordinate 1,
    so ``alpha_i = 1 / (H_n m_from_i)_z``. In the controller ``alpha_1 = Z1* / Z1`` (eq. 57).
    """
    H_n = finite_array(H_n, "H_n", shape=(3, 3))
    m_from = finite_array(m_from, "m_from", shape=(None, 3))
    w = m_from @ H_n[2]
    if np.any(w <= 0.0):
        raise ValueError("a point maps behind the camera (non-positive depth ratio)")
    return 1.0 / w
