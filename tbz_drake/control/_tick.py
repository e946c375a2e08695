"""Scalar kernel of one planar controller tick with exactly 4 points.

numpy spends 5-9 us in each small ``linalg`` call, which would dominate a tick; this module does
the same math on Python floats in closed form. Each function mirrors a numpy function of the
math layer and is tested against it (``tests/test_tick_kernel.py``):

* :func:`four_point_homography` is the unique homography through 4 correspondences, which is
  what the DLT of :func:`tbz_drake.vision.homography.estimate_homography` returns for N = 4;
* :func:`normalize` is :func:`tbz_drake.vision.homography.normalize_homography`, with the middle
  singular value from the trigonometric eigenvalues of the symmetric ``H^T H``;
* :func:`normal_constrained_rotation` is its namesake in the homography module, with the SO(3)
  projection done in closed form: the columns ``[H v1, H v2, H v1 x H v2]`` are block diagonal
  in the frame of ``H v1, H v2`` and their normal, so the polar factor is a 2D rotation. It
  also returns the scale of ``normalize_in_plane``;
* :func:`rotation_log` is :func:`tbz_drake.control.rotation.rotation_error` for a true rotation.

Each returns ``None`` where its closed form is not trustworthy (near-degenerate points, a
rotation near pi); the caller then takes the general numpy path, which also gives the precise
error message.
"""

import math

#: A triple of the 4 points whose determinant is under this fraction of their mean squared
#: radius sends the tick to the general path (which decides, with its own tolerance).
NEAR_COLLINEAR = 1e-6


def _basis(x):
    """Columns ``lambda_k x_k`` (k = 1..3) of the projective basis through 4 points
    (``x_4 = sum lambda_k x_k``), or None for a near-degenerate set. Points have ``w = 1``."""
    (x1, y1, _), (x2, y2, _), (x3, y3, _), (x4, y4, _) = x
    # det[x_i x_j x_k] for w = 1 is twice the signed triangle area.
    d = (x2 - x1) * (y3 - y1) - (x3 - x1) * (y2 - y1)
    d1 = (x2 - x4) * (y3 - y4) - (x3 - x4) * (y2 - y4)
    d2 = (x4 - x1) * (y3 - y1) - (x3 - x1) * (y4 - y1)
    d3 = (x2 - x1) * (y4 - y1) - (x4 - x1) * (y2 - y1)
    cx = 0.25 * (x1 + x2 + x3 + x4)
    cy = 0.25 * (y1 + y2 + y3 + y4)
    r2 = 0.25 * ((x1 - cx) ** 2 + (x2 - cx) ** 2 + (x3 - cx) ** 2 + (x4 - cx) ** 2
                 + (y1 - cy) ** 2 + (y2 - cy) ** 2 + (y3 - cy) ** 2 + (y4 - cy) ** 2)
    tol = NEAR_COLLINEAR * r2
    if abs(d) <= tol or abs(d1) <= tol or abs(d2) <= tol or abs(d3) <= tol:
        return None
    l1, l2, l3 = d1 / d, d2 / d, d3 / d
    return [[l1 * x1, l2 * x2, l3 * x3], [l1 * y1, l2 * y2, l3 * y3], [l1, l2, l3]]


def _adjugate(M):
    (a, b, c), (d, e, f), (g, h, i) = M
    return [[e * i - f * h, c * h - b * i, b * f - c * e],
            [f * g - d * i, a * i - c * g, c * d - a * f],
            [d * h - e * g, b * g - a * h, a * e - b * d]]


def matmul(A, B):
    """3x3 times 3x3, nested lists."""
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return [[a0 * b00 + a1 * b10 + a2 * b20, a0 * b01 + a1 * b11 + a2 * b21,
             a0 * b02 + a1 * b12 + a2 * b22] for a0, a1, a2 in A]


def four_point_homography(x_from, x_to):
    """``H`` (up to scale) with ``x_to ~ H x_from`` for 4 homogeneous points each, or None."""
    B_from = _basis(x_from)
    B_to = _basis(x_to)
    if B_from is None or B_to is None:
        return None
    return matmul(B_to, _adjugate(B_from))


def normalize(H):
    """``H`` over its middle singular value, with positive determinant; None if rank deficient.

    The squared singular values are the eigenvalues of the symmetric ``S = H^T H``, here by the
    trigonometric formula for symmetric 3x3 matrices.
    """
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H
    s00 = h00 * h00 + h10 * h10 + h20 * h20
    s11 = h01 * h01 + h11 * h11 + h21 * h21
    s22 = h02 * h02 + h12 * h12 + h22 * h22
    s01 = h00 * h01 + h10 * h11 + h20 * h21
    s02 = h00 * h02 + h10 * h12 + h20 * h22
    s12 = h01 * h02 + h11 * h12 + h21 * h22
    q = (s00 + s11 + s22) / 3.0
    p1 = s01 * s01 + s02 * s02 + s12 * s12
    a, b, c = s00 - q, s11 - q, s22 - q
    p2 = a * a + b * b + c * c + 2.0 * p1
    if p2 <= 1e-30 * q * q:
        middle = q
    else:
        p = math.sqrt(p2 / 6.0)
        det_b = (a * (b * c - s12 * s12) - s01 * (s01 * c - s12 * s02)
                 + s02 * (s01 * s12 - b * s02)) / (p * p * p)
        phi = math.acos(max(-1.0, min(1.0, 0.5 * det_b))) / 3.0
        middle = q + 2.0 * p * math.cos(phi + 4.0 * math.pi / 3.0)
    if middle <= 0.0:
        return None
    scale = 1.0 / math.sqrt(middle)
    det = (h00 * (h11 * h22 - h12 * h21) - h01 * (h10 * h22 - h12 * h20)
           + h02 * (h10 * h21 - h11 * h20))
    if det < 0.0:
        scale = -scale
    return [[h00 * scale, h01 * scale, h02 * scale], [h10 * scale, h11 * scale, h12 * scale],
            [h20 * scale, h21 * scale, h22 * scale]]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _unit(a):
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    return [a[0] / n, a[1] / n, a[2] / n]


def plane_basis(n):
    """Unit ``v1, v2`` with ``(v1, v2, n)`` right-handed orthonormal, as the numpy version
    chooses them."""
    k = min(range(3), key=lambda i: abs(n[i]))
    helper = [0.0, 0.0, 0.0]
    helper[k] = 1.0
    v1 = _unit(_cross(n, helper))
    return v1, _cross(n, v1)


def normal_constrained_rotation(H, n, basis):
    """Closed-form twin of the homography module's ``normal_constrained_rotation``; returns
    ``(R, s)`` where ``s`` is the in-plane scale of ``normalize_in_plane`` (``H / s``).

    With ``a = H v1``, ``b = H v2``, ``c = a x b`` and the orthonormal frame ``e1 = a/|a|``,
    ``e3 = c/|c|``, ``e2 = e3 x e1``, the matrix ``[a b c]`` is ``[e1 e2 e3] K`` with
    ``K = [[|a|, b.e1, 0], [0, b.e2, 0], [0, 0, |c|]]``. Its orthogonal polar factor is the
    rotation by ``atan2(-b.e1, |a| + b.e2)`` in the ``e1, e2`` plane, and ``e3`` stays.
    """
    (v10, v11, v12), (v20, v21, v22) = basis
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = H
    a0 = h00 * v10 + h01 * v11 + h02 * v12
    a1 = h10 * v10 + h11 * v11 + h12 * v12
    a2 = h20 * v10 + h21 * v11 + h22 * v12
    b0 = h00 * v20 + h01 * v21 + h02 * v22
    b1 = h10 * v20 + h11 * v21 + h12 * v22
    b2 = h20 * v20 + h21 * v21 + h22 * v22
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    norm_a2 = a0 * a0 + a1 * a1 + a2 * a2
    norm_a = math.sqrt(norm_a2)
    norm_c = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    scale = math.sqrt(0.5 * (norm_a2 + b0 * b0 + b1 * b1 + b2 * b2))
    e10, e11, e12 = a0 / norm_a, a1 / norm_a, a2 / norm_a
    e30, e31, e32 = c0 / norm_c, c1 / norm_c, c2 / norm_c
    e20, e21, e22 = e31 * e12 - e32 * e11, e32 * e10 - e30 * e12, e30 * e11 - e31 * e10
    theta = math.atan2(-(b0 * e10 + b1 * e11 + b2 * e12), norm_a + b0 * e20 + b1 * e21 + b2 * e22)
    cs, sn = math.cos(theta), math.sin(theta)
    r1 = (cs * e10 + sn * e20, cs * e11 + sn * e21, cs * e12 + sn * e22)
    r2 = (cs * e20 - sn * e10, cs * e21 - sn * e11, cs * e22 - sn * e12)
    r3 = (e30, e31, e32)
    n0, n1, n2 = n
    R = [[r1[i] * v10 + r2[i] * v20 + r3[i] * n0, r1[i] * v11 + r2[i] * v21 + r3[i] * n1,
          r1[i] * v12 + r2[i] * v22 + r3[i] * n2] for i in range(3)]
    return R, scale


def rotation_log(R):
    """``u theta`` of a rotation matrix, or None near theta = pi where the skew part vanishes."""
    vx = 0.5 * (R[2][1] - R[1][2])
    vy = 0.5 * (R[0][2] - R[2][0])
    vz = 0.5 * (R[1][0] - R[0][1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (R[0][0] + R[1][1] + R[2][2] - 1.0)
    if s < 1e-3 and c < 0.0:
        return None
    if s == 0.0:
        return [0.0, 0.0, 0.0]
    k = math.atan2(s, c) / s
    return [vx * k, vy * k, vz * k]


def rotation_command(R, R_EC, lambda_w):
    """``(e_w, w_E)`` of eqs. (39) and (42) on floats: ``e_w = u theta`` of the rotation
    estimate ``R`` and ``w_E = lambda_w R_EC e_w``; None near theta = pi (:func:`rotation_log`),
    where the caller takes the general angle-axis."""
    e_w = rotation_log(R)
    if e_w is None:
        return None
    return e_w, rotate(R_EC, e_w, lambda_w)


def rotate(R, v, scale=1.0):
    """``scale R v`` for a 3x3 ``R`` (rows) and a 3-vector ``v``, as a list."""
    v0, v1, v2 = v
    return [scale * (r0 * v0 + r1 * v1 + r2 * v2) for r0, r1, r2 in R]


def translation_command(m1, m1d, alpha_1, Z1_star, R_EC, k_n0, k_n1, k_n2):
    """``(e_v, v_E)`` of eqs. (53) and (59)-(61) on floats: point 1's normalised coordinates
    ``m1`` and ``m1d`` (current, desired), its depth ratio ``alpha_1 > 0`` (eq. 57) and the
    desired depth ``Z1_star`` [m], so that ``Z1_hat = Z1_star / alpha_1`` (eq. 59)."""
    x, y = m1[0], m1[1]
    e0, e1, e2 = x - m1d[0], y - m1d[1], -math.log(alpha_1)
    Z = Z1_star / alpha_1
    Z2 = Z * Z
    gain = (k_n0 + Z2 / (1.0 + x * x + y * y) + k_n1 * Z2
            + k_n2 * Z2 * (e0 * e0 + e1 * e1 + e2 * e2))
    # L_v^T e_v with L_v of eq. (55) at Z1_hat.
    l0, l1, l2 = -e0 / Z, -e1 / Z, (x * e0 + y * e1 - e2) / Z
    return [e0, e1, e2], rotate(R_EC, (l0, l1, l2), -gain)
