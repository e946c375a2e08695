"""Projective homographies from point correspondences, eq. (18): ``p_to ~ G p_from``, by
Hartley-normalised DLT with a reprojection polish (:func:`estimate_homography`), and the fast
N-point path of the tick (:func:`fast_homography`). Their decomposition into rotation, scaled
translation and normal is :mod:`tbz_drake.vision.decomposition`.

Convention: ``G`` maps the *from* image to the *to* image. In the controller, *from* is the
desired image and *to* the current one, so ``p_i ~ G p*_i`` (eq. 18).
"""

import numpy as np

from tbz_drake._checks import homogeneous_points
from tbz_drake.vision import _homography_kernel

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
    decrease is below a relative 1e-9 of the cost (a step that raises the cost, or puts a point
    behind the plane, is refused, and ends it too).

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
        if not (qw_new.min() > 0.0 and cost_new < cost):  # a point behind the plane ends it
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
