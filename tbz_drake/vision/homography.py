"""Projective and Euclidean homographies of the teach-by-zooming paper, eqs. (17)-(28).

Conventions
-----------
* ``G`` maps the *from* image to the *to* image: ``p_to ~ G p_from``. In the controller, *from*
  is the desired image and *to* the current one, so ``p_i ~ G p*_i`` (eq. 18).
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
from tbz_drake.vision import _homography_kernel
from tbz_drake.vision.camera import check_intrinsics

#: Relative singular-value gap under which a DLT system counts as rank deficient.
RANK_TOL = 1e-10
#: Triangle area (in Hartley-normalised units, mean radius sqrt 2) under which 3 points are
#: collinear.
COLLINEAR_TOL = 1e-9
#: ``|det G|`` under this times ``|G|^3`` (in the normalised frames): a singular homography,
#: which maps a plane onto a line; no two views of a plane are related that way.
SINGULAR_DET_TOL = 1e-9
#: Distance (in Hartley-normalised units) under which two points are duplicates.
DUPLICATE_TOL = 1e-9


class Decomposition(NamedTuple):
    """One solution of ``H = R + x_h n^T`` (eq. 21)."""

    R: np.ndarray
    """(3, 3) rotation of the from frame in the to frame."""
    x_h: np.ndarray
    """(3,) translation over plane distance, in the to frame [1]."""
    n: np.ndarray
    """(3,) unit plane normal in the from frame."""


def _hartley_transform(p):
    """Similarity ``T`` that moves the points' centroid to 0 and their mean radius to sqrt(2);
    ``p`` is ``(N, 3)`` homogeneous with no point at infinity."""
    xy = p[:, :2] / p[:, 2:3]
    centroid = xy.mean(axis=0)
    radius = np.sqrt(((xy - centroid) ** 2).sum(axis=1)).mean()
    s = np.sqrt(2.0) / radius if radius > 0.0 else 1.0
    return np.array([[s, 0.0, -s * centroid[0]], [0.0, s, -s * centroid[1]], [0.0, 0.0, 1.0]])


def _check_configuration(p, name):
    """Reject duplicates, and 3 collinear points out of 4; ``p`` is Hartley-normalised."""
    unit = p / np.linalg.norm(p, axis=1, keepdims=True)
    n = len(p)
    # Points equal up to scale have a vanishing cross product. Compare each point with the
    # ones after it in the order of one coordinate, only while that coordinate is within the
    # tolerance (a sweep; all pairs would cost O(N^2)). Sign-normalise first: p ~ -p.
    signed = unit * np.where(unit[:, 2:3] < 0.0, -1.0, 1.0)
    order = np.argsort(signed[:, 0], kind="stable")
    sorted_ = signed[order]
    for offset in range(1, n):
        close = np.abs(sorted_[offset:, 0] - sorted_[:-offset, 0]) < DUPLICATE_TOL
        if not close.any():
            break
        gaps = np.linalg.norm(np.cross(sorted_[offset:], sorted_[:-offset]), axis=1)
        hit = np.flatnonzero(close & (gaps < DUPLICATE_TOL))
        if hit.size:
            a, b = sorted((int(order[hit[0]]), int(order[hit[0] + offset])))
            raise ValueError(f"{name} has duplicate points (rows {a} and {b})")
    if n == 4:
        for skip in range(4):
            rows = [k for k in range(4) if k != skip]
            if abs(np.linalg.det(unit[rows])) < COLLINEAR_TOL:
                raise ValueError(f"{name} has 3 collinear points (rows {rows})")


def _dlt_rows(a, b, all_rows=False):
    """The DLT equations ``b x (G a) = 0``: two per correspondence, ``(2N, 9)``, which need
    ``b_z != 0``; or all three, ``(3N, 9)``, which also hold for ``b`` at infinity."""
    zeros = np.zeros_like(a)
    rows = [np.hstack([zeros, -b[:, 2:3] * a, b[:, 1:2] * a]),
            np.hstack([b[:, 2:3] * a, zeros, -b[:, 0:1] * a])]
    if all_rows:
        rows.append(np.hstack([-b[:, 1:2] * a, b[:, 0:1] * a, zeros]))
    return np.vstack(rows)


def _refine_reprojection(G, a, b, iterations=30):
    """Levenberg-Marquardt on the to-image reprojection error of finite points ``a -> b``."""
    h = G.ravel() / np.linalg.norm(G)
    target = b[:, :2] / b[:, 2:3]

    def residual(h):
        q = a @ h.reshape(3, 3).T
        return (q[:, :2] / q[:, 2:3] - target).ravel(), q

    r, q = residual(h)
    cost = r @ r
    mu = 1e-3
    for _ in range(iterations):
        w = q[:, 2:3]
        proj = q[:, :2] / w
        J = np.zeros((2 * len(a), 9))
        J[0::2, 0:3] = a / w
        J[1::2, 3:6] = a / w
        J[0::2, 6:9] = -proj[:, 0:1] * a / w
        J[1::2, 6:9] = -proj[:, 1:2] * a / w
        JtJ = J.T @ J
        g = J.T @ r
        improved = False
        while mu < 1e12:
            step = np.linalg.lstsq(JtJ + mu * np.diag(np.diag(JtJ)), -g, rcond=None)[0]
            h_new = h + step
            h_new /= np.linalg.norm(h_new)
            r_new, q_new = residual(h_new)
            cost_new = r_new @ r_new
            if cost_new < cost:
                improved = cost - cost_new > 1e-15 * cost
                h, r, q, cost = h_new, r_new, q_new, cost_new
                mu = max(mu / 10.0, 1e-12)
                break
            mu *= 10.0
        if not improved:
            break
    return h.reshape(3, 3)


CONDITIONINGS = ("hartley", "unit_rows")


def estimate_homography(p_from, p_to, refine=True, conditioning="hartley"):
    """Projective homography ``G`` with ``p_to ~ G p_from`` (eq. 18), by Hartley-normalised DLT.

    Parameters
    ----------
    p_from, p_to : (N, 2) or (N, 3) array_like
        Corresponding pixels (or homogeneous image points, e.g. vanishing points), N >= 4.
    refine : bool
        With N > 4 points, polish the least-squares DLT solution by minimising the
        reprojection error in the to image (Levenberg-Marquardt), as OpenCV's method 0 does.
        Only with ``"hartley"`` conditioning.
    conditioning : {"hartley", "unit_rows"}
        ``"hartley"`` (points with no point at infinity): translate and scale each image so the
        centroid is 0 and the mean radius sqrt(2). ``"unit_rows"``: scale each homogeneous row
        to unit length only, for rays or vanishing points that may lie at infinity.

    Returns
    -------
    G : (3, 3) ndarray
        Scaled to unit Frobenius norm with ``G[2, 2] >= 0``.

    Raises
    ------
    ValueError
        Fewer than 4 points, mismatched shapes, non-finite values, duplicate points, 3 of 4
        points collinear, a rank-deficient system (no unique solution), or a singular best
        fit (one image's points on a line).
    """
    a = homogeneous_points(p_from, "p_from", min_count=4)
    b = homogeneous_points(p_to, "p_to", min_count=4)
    if a.shape != b.shape:
        raise ValueError(f"p_from and p_to must have the same shape, got {a.shape} and {b.shape}")
    if conditioning not in CONDITIONINGS:
        raise ValueError(f"conditioning must be one of {CONDITIONINGS}, got {conditioning!r}")
    hartley = conditioning == "hartley"
    if hartley:
        for name, p in (("p_from", a), ("p_to", b)):
            if np.any(p[:, 2] == 0.0):
                raise ValueError(f"{name} has a point at infinity; use conditioning='unit_rows'")
        T_a, T_b = _hartley_transform(a), _hartley_transform(b)
    else:
        T_a = T_b = np.eye(3)
    a_n = a @ T_a.T
    b_n = b @ T_b.T
    a_n /= np.linalg.norm(a_n, axis=1, keepdims=True)
    b_n /= np.linalg.norm(b_n, axis=1, keepdims=True)
    _check_configuration(a_n, "p_from")
    _check_configuration(b_n, "p_to")
    M = _dlt_rows(a_n, b_n, all_rows=not hartley)
    # Only the 9x9 right factor is needed; the full left factor is (2N)^2 and costly for large N.
    _, s, Vt = np.linalg.svd(M, full_matrices=M.shape[0] < 9)
    if s[7] < RANK_TOL * s[0]:
        raise ValueError("the DLT system is rank deficient: the points do not fix a homography")
    G_n = Vt[8].reshape(3, 3)
    if refine and hartley and len(a) > 4:
        G_n = _refine_reprojection(G_n, a_n, b_n)
    if abs(np.linalg.det(G_n)) < SINGULAR_DET_TOL * np.linalg.norm(G_n) ** 3:
        raise ValueError("the points do not fix a homography: the best fit maps one image "
                         "onto a line (singular)")
    G = np.linalg.solve(T_b, G_n @ T_a)
    G /= np.linalg.norm(G)
    return -G if G[2, 2] < 0 else G


#: Relative Cholesky-pivot gap under which :func:`fast_homography` leaves the decision to
#: :func:`estimate_homography` (its normal matrix cannot resolve ``RANK_TOL``).
FAST_RANK_TOL = 1e-6


#: :func:`fast_homography` leaves a homography with ``|det G_n| < SINGULAR_TOL |G_n|^3`` (in the
#: normalised frames; it maps the plane nearly onto a line) to the general path.
SINGULAR_TOL = 1e-6


def _well_posed(N):
    """Whether a symmetric normal matrix is clearly positive definite: its Cholesky factor
    exists and its pivots spread by less than ``1 / FAST_RANK_TOL``."""
    try:
        pivots = np.diagonal(np.linalg.cholesky(N))
    except np.linalg.LinAlgError:
        return False
    return bool(pivots.min() > FAST_RANK_TOL * pivots.max())


def fast_homography(p_from, p_to, iterations=10, compiled_kernel=True):
    """:func:`estimate_homography` for N >= 5 finite pixels in general position, at a fraction
    of its cost; None where it would take a decision this function leaves to it.

    The same estimate: a normalised DLT, then Gauss-Newton on the reprojection error in the to
    image, which is what OpenCV's method 0 minimises too. The cost is in the number of numpy
    calls, not in the arithmetic, so it differs from :func:`estimate_homography` where that
    spends calls: the DLT's 9x9 normal matrix from one product, solved with ``G[2, 2] = 1`` in
    the normalised frames, instead of the SVD of the ``2N x 9`` system; 8 parameters and one
    ``solve`` a step instead of 9 and ``lstsq`` with damping; a stop once the step's predicted
    decrease is below a relative 1e-9 of the cost (a step that raises the cost is refused, and
    ends it too).

    Unlike :func:`estimate_homography` it does not refuse duplicate points: with
    N > 4 the others still fix the homography, and a configuration they do not fix is caught by
    the pivots.

    With numba installed (the ``fast`` extra) and ``compiled_kernel`` true, the same steps run
    compiled (:mod:`tbz_drake.vision._homography_kernel`), 5-20x faster; the numpy code below
    is the reference it is tested against.

    ``p_from``, ``p_to`` are ``(N, 2)`` float arrays, already checked finite. Returns ``G`` with
    ``p_to ~ G p_from``, scaled to unit Frobenius norm with ``G[2, 2] >= 0``, or None for: fewer
    than 5 points; a DLT whose Cholesky pivots spread by more than ``1 / FAST_RANK_TOL`` (near
    rank deficient); ``|G[2, 2]|`` small in the normalised frames; a point that ends behind
    the plane (``w <= 0``); or a nearly singular ``G`` (``SINGULAR_TOL``).
    """
    n = len(p_from)
    if n < 5:
        return None
    compiled = _homography_kernel.kernel() if compiled_kernel else None
    if compiled is not None:
        G, ok = compiled(np.ascontiguousarray(p_from, dtype=float),
                         np.ascontiguousarray(p_to, dtype=float), iterations, FAST_RANK_TOL,
                         SINGULAR_TOL)
        return G if ok else None
    # Similarity frames of both images at once, (2, N, 2): centroid at 0, RMS radius sqrt(2).
    # (The RMS radius, not the mean radius of Hartley's frames: any similarity conditions the
    # DLT, and the reprojection error in a similarity frame has the same minimiser.)
    P = np.concatenate([p_from, p_to]).reshape(2, n, 2)
    centroid = P.sum(axis=1) * (1.0 / n)
    D = P - centroid[:, None, :]
    spread = (D * D).reshape(2, -1).sum(axis=1)
    if not spread.min() > 0.0:
        return None
    scale = np.sqrt((2.0 * n) / spread)
    X = D * scale[:, None, None]
    a, b = X
    ones = np.ones((n, 1))
    a3 = np.concatenate([a, ones], axis=1)
    target = b.T.ravel()  # [x..., y...]
    (sa, sb), ((ux, uy), (vx, vy)) = scale.tolist(), centroid.tolist()
    # The DLT's normal matrix M^T M, for rows [0, -a, by a] and [a, 0, -bx a], from its
    # 3x3 blocks S = sum a a^T, Sx = sum bx a a^T, Sy, Sq = sum (bx^2 + by^2) a a^T: one
    # product.
    weights = np.concatenate([ones, b, (b * b).sum(axis=1, keepdims=True)], axis=1)
    K = a3.T @ (weights[:, :, None] * a3[:, None, :]).reshape(n, 12)
    # With G_n[2, 2] = 1 the DLT is the 8x8 system N8 h = rhs, N8 = (M^T M)[:8, :8].
    N8 = np.zeros((8, 8))
    N8[0:3, 0:3] = N8[3:6, 3:6] = K[:, 0:3]
    N8[0:3, 6:8] = -K[:, 3:5]
    N8[3:6, 6:8] = -K[:, 6:8]
    N8[6:8, 6:8] = K[:2, 9:11]
    N8[6:8, 0:6] = N8[0:6, 6:8].T
    rhs = np.concatenate([K[:, 5], K[:, 8], -K[:2, 11]])
    if not _well_posed(N8):
        return None
    h = np.ones(9)
    h[:8] = np.linalg.solve(N8, rhs)
    if np.abs(h).max() > 10.0:  # G_n[2, 2] small against the rest
        return None
    q = a3 @ h.reshape(3, 3).T
    qw = q[:, 2:3]
    if qw.min() <= 0.0:
        return None
    proj = (q[:, :2] / qw).T.ravel()
    r = proj - target
    cost = r @ r
    J = np.zeros((2 * n, 8))
    for _ in range(iterations):
        ai = a3 / qw
        J[:n, 0:3] = ai
        J[n:, 3:6] = ai
        J[:n, 6:8] = ai[:, :2]
        J[n:, 6:8] = ai[:, :2]
        J[:, 6:8] *= -proj[:, None]
        g = J.T @ r
        step = np.linalg.solve(J.T @ J, g)  # the Gauss-Newton step is -step
        h_new = h.copy()
        h_new[:8] -= step
        if g @ step <= 1e-9 * cost:  # the Gauss-Newton model's decrease, halved
            h = h_new
            break
        q = a3 @ h_new.reshape(3, 3).T
        qw_new = q[:, 2:3]
        proj_new = (q[:, :2] / qw_new).T.ravel()
        r_new = proj_new - target
        cost_new = r_new @ r_new
        if not cost_new < cost:
            break
        h, r, qw, proj, cost = h_new, r_new, qw_new, proj_new, cost_new
    if (a3 @ h[6:9]).min() <= 0.0:
        return None
    # Back to pixels: G = T_b^-1 G_n T_a with T = [[s, 0, -s c], [0, s, -s c], [0, 0, 1]].
    h0, h1, h2, h3, h4, h5, h6, h7, h8 = h.tolist()
    # A (nearly) singular G maps the plane onto a line: no camera sees a plane that way, and
    # the general path gives its reason.
    det = h0 * (h4 * h8 - h5 * h7) - h1 * (h3 * h8 - h5 * h6) + h2 * (h3 * h7 - h4 * h6)
    size = h0 * h0 + h1 * h1 + h2 * h2 + h3 * h3 + h4 * h4 + h5 * h5 + h6 * h6 + h7 * h7 + h8 * h8
    if abs(det) < SINGULAR_TOL * size ** 1.5:
        return None
    # G_n T_a: columns scaled by sa, the third column shifted by -sa (c . first two columns).
    r0 = (h0 * sa, h1 * sa, h2 - sa * (h0 * ux + h1 * uy))
    r1 = (h3 * sa, h4 * sa, h5 - sa * (h3 * ux + h4 * uy))
    r2 = (h6 * sa, h7 * sa, h8 - sa * (h6 * ux + h7 * uy))
    # T_b^-1 (G_n T_a): rows 0, 1 divided by sb plus the centroid times row 2.
    k = 1.0 / sb
    G = np.array([[k * r0[j] + vx * r2[j] for j in range(3)],
                  [k * r1[j] + vy * r2[j] for j in range(3)], r2])
    G *= (1.0 if r2[2] >= 0.0 else -1.0) / np.sqrt((G * G).sum())
    return G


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
