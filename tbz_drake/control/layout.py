"""The geometry of a planar target's layout in an image (pure numpy), shared by the precision
stage, IBVS with the layout depths and the joint QP (docs/design.md section 10.2).

* :func:`layout_depths`: the features' depths relative to feature 1, from the homography between
  the target's planar layout and the current image. Its third row gives them exactly, whatever
  the intrinsics, because every intrinsic matrix has the third row ``[0, 0, 1]``.
* :func:`ratios_from_homography`: the same ratios from the desired image's and the tick's
  homography, with no second fit.
* :func:`pixel_interaction_matrix`: ``d p / d [v_C; w_C]`` through ``A_hat``.
"""

import math

import numpy as np

from tbz_drake._checks import finite_array
from tbz_drake.control import _tick
from tbz_drake.vision.camera import check_intrinsics
from tbz_drake.vision.homography import estimate_homography


def layout_depths(p, layout):
    """Depths ``Z_i / Z_1`` (N,) of coplanar features from one image (docs/design.md
    section 10.2).

    ``p`` (N, 2) pixels; ``layout`` (N, 2) the features' coordinates in their plane, known up to
    any affine map of the plane (for example metres along two in-plane axes). With
    ``p ~ G [x, y, 1]`` and ``G = s A [r1 r2 t]``, the third row of ``G`` is ``s`` times that of
    ``[r1 r2 t]`` since ``A``'s third row is ``[0, 0, 1]``, so ``G[2] . [x_i, y_i, 1] = s Z_i``:
    no intrinsics enter. Raises ``ValueError`` for a degenerate configuration or a feature that
    would be behind the camera.
    """
    p = finite_array(p, "p", shape=(None, 2))
    layout = finite_array(layout, "layout", shape=(len(p), 2))
    return layout_depths_h(p, np.column_stack([layout, np.ones(len(p))]))


def layout_homography(p, layout_h):
    """``G`` (3, 3) with ``p ~ G layout_h``, for pixels ``p`` (N, 2) and the homogeneous
    layout ``layout_h`` (N, 3), unchecked: the closed form for 4 points (a tenth of the general
    path's cost), else :func:`~tbz_drake.vision.homography.estimate_homography`. Raises
    ``ValueError`` for a degenerate configuration."""
    if len(p) == 4:
        G = _tick.four_point_homography(layout_h.tolist(),
                                        np.column_stack([p, np.ones(4)]).tolist())
        if G is None:
            raise ValueError("layout_depths: three of the four points are collinear "
                             "(degenerate configuration)")
        return np.asarray(G)
    return estimate_homography(layout_h[:, :2], p)


def layout_depths_h(p, layout_h):
    """:func:`layout_depths` for checked input, unchecked; ``layout_h`` (N, 3) homogeneous."""
    G = layout_homography(p, layout_h)
    w = layout_h @ G[2]
    if w[0] == 0.0 or np.any(w / w[0] <= 0.0):
        raise ValueError("layout_depths: the features do not lie in front of the camera")
    return w / w[0]


def ratios_from_homography(ratios_star, p_star, g_row):
    """``Z_i / Z_1`` (N,) of the features in the current image, from the desired image's layout
    depths ``Z*_i / Z*_1`` and the third row ``g_row`` of the tick's homography ``G``
    (``p ~ G p*``, eq. 18), with no second homography fitted: ``G[2] . p*_i`` is
    ``Z_i / Z*_i`` up to one scale, whatever the intrinsics (the third rows of ``A`` and ``A*``
    are ``[0, 0, 1]``), so ``Z_i / Z_1 = (Z*_i / Z*_1) (G[2] . p*_i) / (G[2] . p*_1)``.
    Raises ``ValueError`` for a feature behind the camera."""
    g0, g1, g2 = (float(x) for x in g_row)
    d = [s * g0 + t * g1 + g2 for s, t in np.asarray(p_star, dtype=float).tolist()]
    if not (d[0] > 0.0 or d[0] < 0.0):
        raise ValueError("layout_depths: the features do not lie in front of the camera")
    d0 = d[0]
    d = [x / d0 for x in d]
    if not (min(d) > 0.0 and math.isfinite(sum(d))):
        raise ValueError("layout_depths: the features do not lie in front of the camera")
    return ratios_star * np.array(d)


def pixel_interaction_matrix(p, Z, A_hat):
    """``(2N, 6)`` image Jacobian ``d p / d [v_C; w_C]`` of pixels ``p`` (N, 2) at depths ``Z``
    (N,) [m], through the estimated intrinsics ``A_hat``: ``A_hat``'s upper 2x2 block times the
    normalised-point interaction matrix at ``m_hat = A_hat^-1 p``."""
    A_hat = check_intrinsics(A_hat, "A_hat")
    p = finite_array(p, "p", shape=(None, 2))
    return pixel_jacobian(p, finite_array(Z, "Z", shape=(len(p),)), A_hat, np.linalg.inv(A_hat))


def pixel_jacobian(p, Z, A_hat, A_hat_inv):
    """:func:`pixel_interaction_matrix` for checked input (unchecked), with ``A_hat_inv`` the
    inverse of ``A_hat``: ``m = A_hat^-1 p``, and each point's two rows of
    :func:`~tbz_drake.control.interaction.interaction_blocks` times ``A_hat``'s upper 2x2
    block, in scalar arithmetic (a few points a frame: numpy's calls on arrays of four cost
    more than the arithmetic; the result is the array form's, bit for bit)."""
    (a, b, c), (d, e, f) = A_hat_inv[:2].tolist()
    (g, h), (k, m) = A_hat[:2, :2].tolist()
    out = []
    for (u, v), z in zip(p.tolist(), np.asarray(Z, dtype=float).tolist(), strict=True):
        x, y, rho = u * a + v * b + c, u * d + v * e + f, 1.0 / z
        # The point's rows [-rho, 0, x rho, x y, -(1 + x^2), y] and [0, -rho, y rho, 1 + y^2,
        # -x y, -x], mixed by the 2x2 block [[g, h], [k, m]].
        xr, yr, xy, xx, yy = x * rho, y * rho, x * y, -(1.0 + x * x), 1.0 + y * y
        out += (-rho * g, -rho * h, g * xr + h * yr, g * xy + h * yy, g * xx - h * xy,
                g * y - h * x,
                -rho * k, -rho * m, k * xr + m * yr, k * xy + m * yy, k * xx - m * xy,
                k * y - m * x)
    return np.array(out).reshape(-1, 6)
