"""The compiled kernel of :func:`tbz_drake.vision.homography.fast_homography` (numba).

The same algorithm, step for step, in explicit loops over the points, compiled once and cached
on disk: a tick's cost is then its arithmetic, not numpy's cost per call. numba is optional
(``pip install tbz-drake[fast]``); without it :func:`kernel` returns None and the numpy path
runs. ``tests/test_fast_homography.py`` holds the two to each other.
"""

import math

import numpy as np

_KERNEL = []


def kernel():
    """The compiled function ``(p_from, p_to, iterations, rank_tol, singular_tol) -> (G, ok)``,
    or None without numba. Compiled at the first call in a process (or loaded from numba's
    cache)."""
    if not _KERNEL:
        try:
            import numba
        except ImportError:
            _KERNEL.append(None)
        else:
            jit = numba.njit(cache=True, nogil=True)
            # The helpers are compiled first and replace their Python versions, so that the
            # compiled _gn_homography calls compiled code.
            module = globals()
            for name in ("_cholesky_solve", "_residual"):
                module[name] = jit(module[name])
            _KERNEL.append(jit(_gn_homography))
    return _KERNEL[0]


def _cholesky_solve(N, rhs, rank_tol):
    """``(x, ok)``: ``N x = rhs`` by Cholesky, ``ok`` False if ``N`` is not clearly positive
    definite (a pivot under ``rank_tol`` times the largest)."""
    n = N.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = N[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return rhs * 0.0, False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = N[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    low, high = L[0, 0], L[0, 0]
    for j in range(n):
        low, high = min(low, L[j, j]), max(high, L[j, j])
    if not low > rank_tol * high:
        return rhs * 0.0, False
    y = np.zeros(n)
    for i in range(n):
        s = rhs[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x, True


def _residual(a, b, h):
    """``(cost, ok)``: the squared reprojection error of ``h`` (``h[8] = 1``), ``ok`` False if
    a point maps behind the plane."""
    cost = 0.0
    for i in range(a.shape[0]):
        x, y = a[i, 0], a[i, 1]
        w = h[6] * x + h[7] * y + 1.0
        if not w > 0.0:
            return 0.0, False
        rx = (h[0] * x + h[1] * y + h[2]) / w - b[i, 0]
        ry = (h[3] * x + h[4] * y + h[5]) / w - b[i, 1]
        cost += rx * rx + ry * ry
    return cost, True


def _gn_homography(p_from, p_to, iterations, rank_tol, singular_tol):
    n = p_from.shape[0]
    G = np.zeros((3, 3))
    # Similarity frames: centroid 0, RMS radius sqrt(2).
    ca = np.zeros(2)
    cb = np.zeros(2)
    for i in range(n):
        ca += p_from[i]
        cb += p_to[i]
    ca /= n
    cb /= n
    spread_a, spread_b = 0.0, 0.0
    for i in range(n):
        for j in range(2):
            spread_a += (p_from[i, j] - ca[j]) ** 2
            spread_b += (p_to[i, j] - cb[j]) ** 2
    if not (spread_a > 0.0 and spread_b > 0.0):
        return G, False
    sa = math.sqrt(2.0 * n / spread_a)
    sb = math.sqrt(2.0 * n / spread_b)
    a = np.empty((n, 2))
    b = np.empty((n, 2))
    for i in range(n):
        for j in range(2):
            a[i, j] = (p_from[i, j] - ca[j]) * sa
            b[i, j] = (p_to[i, j] - cb[j]) * sb
    # The DLT with h[8] = 1: rows [x, y, 1, 0, 0, 0, -u x, -u y] = u and
    # [0, 0, 0, x, y, 1, -v x, -v y] = v, in normal equations.
    N = np.zeros((8, 8))
    rhs = np.zeros(8)
    r1 = np.zeros(8)
    r2 = np.zeros(8)
    for i in range(n):
        x, y, u, v = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
        r1[0], r1[1], r1[2], r1[6], r1[7] = x, y, 1.0, -u * x, -u * y
        r2[3], r2[4], r2[5], r2[6], r2[7] = x, y, 1.0, -v * x, -v * y
        for j in range(8):
            rhs[j] += r1[j] * u + r2[j] * v
            for k in range(j + 1):
                N[j, k] += r1[j] * r1[k] + r2[j] * r2[k]
        r1[:] = 0.0
        r2[:] = 0.0
    for j in range(8):
        for k in range(j + 1, 8):
            N[j, k] = N[k, j]
    sol, ok = _cholesky_solve(N, rhs, rank_tol)
    if not ok:
        return G, False
    h = np.ones(9)
    for j in range(8):
        h[j] = sol[j]
        if abs(h[j]) > 10.0:
            return G, False
    cost, ok = _residual(a, b, h)
    if not ok:
        return G, False
    JtJ = np.zeros((8, 8))
    g = np.zeros(8)
    jx = np.zeros(8)
    jy = np.zeros(8)
    for _ in range(iterations):
        JtJ[:, :] = 0.0
        g[:] = 0.0
        for i in range(n):
            x, y = a[i, 0], a[i, 1]
            w = h[6] * x + h[7] * y + 1.0
            px = (h[0] * x + h[1] * y + h[2]) / w
            py = (h[3] * x + h[4] * y + h[5]) / w
            rx, ry = px - b[i, 0], py - b[i, 1]
            jx[0], jx[1], jx[2], jx[6], jx[7] = x / w, y / w, 1.0 / w, -px * x / w, -px * y / w
            jy[3], jy[4], jy[5], jy[6], jy[7] = x / w, y / w, 1.0 / w, -py * x / w, -py * y / w
            for j in range(8):
                g[j] += jx[j] * rx + jy[j] * ry
                for k in range(j + 1):
                    JtJ[j, k] += jx[j] * jx[k] + jy[j] * jy[k]
            jx[:] = 0.0
            jy[:] = 0.0
        for j in range(8):
            for k in range(j + 1, 8):
                JtJ[j, k] = JtJ[k, j]
        step, ok = _cholesky_solve(JtJ, g, 0.0)
        if not ok:
            break
        h_new = h.copy()
        predicted = 0.0
        for j in range(8):
            h_new[j] -= step[j]
            predicted += g[j] * step[j]
        if predicted <= 1e-9 * cost:
            h = h_new
            break
        cost_new, ok = _residual(a, b, h_new)
        if not (ok and cost_new < cost):
            break
        h, cost = h_new, cost_new
    for i in range(n):
        if not h[6] * a[i, 0] + h[7] * a[i, 1] + h[8] > 0.0:
            return G, False
    det = (h[0] * (h[4] * h[8] - h[5] * h[7]) - h[1] * (h[3] * h[8] - h[5] * h[6])
           + h[2] * (h[3] * h[7] - h[4] * h[6]))
    size = 0.0
    for j in range(9):
        size += h[j] * h[j]
    if abs(det) < singular_tol * size ** 1.5:
        return G, False
    # Back to pixels: G = T_b^-1 G_n T_a.
    for r in range(3):
        row = (h[3 * r] * sa, h[3 * r + 1] * sa,
               h[3 * r + 2] - sa * (h[3 * r] * ca[0] + h[3 * r + 1] * ca[1]))
        for c in range(3):
            G[r, c] = row[c]
    for c in range(3):
        G[0, c] = G[0, c] / sb + cb[0] * G[2, c]
        G[1, c] = G[1, c] / sb + cb[1] * G[2, c]
    norm = 0.0
    for r in range(3):
        for c in range(3):
            norm += G[r, c] * G[r, c]
    norm = math.sqrt(norm) * (1.0 if G[2, 2] >= 0.0 else -1.0)
    for r in range(3):
        for c in range(3):
            G[r, c] /= norm
    return G, True
