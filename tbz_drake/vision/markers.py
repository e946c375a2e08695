"""Coloured disc markers: sub-pixel centres from a colour image, in pure numpy.

Each marker is a disc of one saturated colour (``models/target.sdf``: red, green, blue, yellow
on a white plate). For a pixel ``x`` (RGB) and a marker colour with "on" channels ``S`` (for
yellow, red and green), the marker's coverage of the pixel is

    ``alpha = (min_{c in S} x_c - max_{c not in S} x_c) / max_c x_c``, clipped to [0, 1],

which is 1 inside the disc, 0 on the white plate or anything dark, and the covered fraction on an
anti-aliased edge pixel whatever the shading. A pixel is a *core* pixel of a marker when its
alpha exceeds ``core_threshold``; the coverage weights within a few pixels of the core give the
marker's area, centroid and second moments.

A disc's image is an ellipse, but the ellipse's centre is *not* the image of the disc's centre
under perspective (0.1-0.5 px for our markers at 0.3-0.6 m and 20-40 deg). The image of the
centre is the pole of the plane's vanishing line with respect to the ellipse (pole and polar
are projective invariants, and the centre of a circle is the pole of the line at infinity).
With ``layout``, the markers' coordinates in their plane, :func:`extract_markers` finds the
vanishing line from the plane-to-image homography of the centroids and moves each centroid to
that pole (two passes).

A marker is reported invalid, never guessed, when it has too few core pixels, touches the image
border, or is not an ellipse (a part-occluded disc, or two blobs of one colour): some pixel lies
on the wrong side of the filled ellipse with the blob's own moments by more than
``max_shape_gap`` (0.8 px; whole rendered discs stay under 0.6 px, the skew warp's blended
edges included), or the fraction of the coverage that differs from that ellipse exceeds
``max_shape_residual``. A cut across 5% of a disc's width is caught (tests/test_markers.py);
a smaller one moves the centre by under 0.5 px.
"""

from typing import NamedTuple

import numpy as np

from tbz_drake._checks import finite_array

#: Marker colours of models/target.sdf, in marker order (RGB on-channels).
TARGET_COLORS = ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0))

#: Why a marker was reported invalid (``MarkerDetections.reason``).
REASONS = ("ok", "missing", "at_border", "not_an_ellipse")


class MarkerDetections(NamedTuple):
    """Result of :func:`extract_markers` for N markers."""

    pixels: np.ndarray
    """(N, 2) centres ``[u, v]`` in the convention of eq. (5); NaN where invalid."""
    valid: np.ndarray
    """(N,) bool."""
    reason: tuple
    """One entry of :data:`REASONS` per marker."""
    area: np.ndarray
    """(N,) coverage area [px^2] (0 where missing)."""
    shape_residual: np.ndarray
    """(N,) fraction of coverage that differs from the marker's moment ellipse."""
    shape_gap: np.ndarray
    """(N,) largest distance [px] from the moment ellipse's boundary of a pixel on its wrong
    side: under 0.6 px for a whole rendered disc, more where it is cut or occluded."""
    ellipse_centres: np.ndarray
    """(N, 2) centroids before the perspective correction (NaN where invalid)."""


def _check_colors(colors):
    colors = np.asarray(colors, dtype=int)
    if colors.ndim != 2 or colors.shape[1] != 3 or not np.isin(colors, (0, 1)).all():
        raise ValueError("colors must be (N, 3) on-channel flags of 0 or 1")
    sums = colors.sum(axis=1)
    if np.any((sums == 0) | (sums == 3)):
        raise ValueError("a marker colour needs at least one on and one off channel")
    if len({tuple(c) for c in colors}) != len(colors):
        raise ValueError("marker colours must be distinct")
    return colors


#: Pixels whose brightest channel is below this are never a marker (dark colour ratios are noise).
MIN_BRIGHTNESS = 48


def coverage(rgb, color):
    """Coverage ``alpha`` (float32, same shape as ``rgb[..., 0]``) of a marker of ``color``;
    0 for pixels darker than :data:`MIN_BRIGHTNESS`."""
    rgb = rgb.astype(np.float32)
    on = np.asarray(color, dtype=bool)
    low = rgb[..., on].min(axis=-1)
    high = rgb[..., ~on].max(axis=-1)
    top = rgb.max(axis=-1)
    alpha = np.where(top >= MIN_BRIGHTNESS, (low - high) / np.maximum(top, 1.0), 0.0)
    return np.clip(alpha, 0.0, 1.0).astype(np.float32)


_LUT_CACHE = {}


def _label_table(colors, core_threshold):
    """Marker label (1..N, 0 = none) of every 5-bit-per-channel colour."""
    key = (colors.tobytes(), float(core_threshold))
    if key not in _LUT_CACHE:
        levels = (np.arange(32, dtype=np.float32) * 8.0 + 4.0)
        # Index r | g << 5 | b << 10 of the colour's top 5 bits per channel (see _labels).
        b, g, r = np.meshgrid(levels, levels, levels, indexing="ij")
        rgb = np.stack([r, g, b], axis=-1).reshape(-1, 3)
        alphas = np.stack([coverage(rgb, c) for c in colors], axis=-1)
        label = np.where(alphas.max(axis=1) > core_threshold, alphas.argmax(axis=1) + 1, 0)
        _LUT_CACHE[key] = label.astype(np.uint8)
    return _LUT_CACHE[key]


def _labels(image, table):
    """Marker label of every pixel of an (H, W, 3 or 4) uint8 image, through ``table``."""
    if image.shape[2] == 4:
        # One little-endian uint32 per RGBA pixel: three shifts and masks pick the 5-bit keys.
        v = np.ascontiguousarray(image).view(np.uint32)[..., 0]
        if not np.little_endian:  # pragma: no cover
            v = v.byteswap()
        key = ((v >> 3) & 0x1F) | ((v >> 6) & 0x3E0) | ((v >> 9) & 0x7C00)
    else:
        q = (image >> 3).astype(np.uint32)
        key = q[..., 0] | (q[..., 1] << 5) | (q[..., 2] << 10)
    return np.take(table, key)


def _moments(points, weights):
    total = weights.sum()
    mean = weights @ points / total
    d = points - mean
    cov = (d * weights[:, None]).T @ d / total
    return total, mean, cov


def _shape_misfit(points, weights, mean, cov):
    """How far ``weights`` are from the filled ellipse of ``mean, cov``.

    Returns ``(residual, gap)``: the fraction of the coverage that differs from the ellipse,
    and the largest distance [px] from the ellipse's boundary of a pixel on the wrong side of
    it (covered outside, or uncovered inside). A clean disc's gap is under ~0.8 px (its edge
    pixels); a straight cut, a hole or a second blob leaves pixels far from the boundary.
    """
    try:
        S_inv = np.linalg.inv(4.0 * cov)
    except np.linalg.LinAlgError:
        return np.inf, np.inf
    d = points - mean
    rho2 = np.einsum("ij,jk,ik->i", d, S_inv, d)
    rho = np.sqrt(np.maximum(rho2, 1e-12))
    # Distance to the ellipse boundary along the ray, in pixels: (rho - 1) * |d| / rho.
    signed = (rho - 1.0) * np.linalg.norm(d, axis=1) / rho
    ellipse = np.clip(0.5 - signed, 0.0, 1.0)
    residual = float(np.abs(weights - ellipse).sum() / weights.sum())
    wrong = (weights > 0.5) != (signed < 0.0)
    gap = float(np.abs(signed[wrong]).max()) if wrong.any() else 0.0
    return residual, gap


def _homography(src, dst):
    """Plane-to-image homography from >= 4 correspondences (Hartley-normalised DLT)."""
    def normalizer(p):
        c = p.mean(axis=0)
        s = np.sqrt(2.0) / max(np.linalg.norm(p - c, axis=1).mean(), 1e-12)
        return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])
    Ts, Td = normalizer(src), normalizer(dst)
    hs = np.c_[src, np.ones(len(src))] @ Ts.T
    hd = np.c_[dst, np.ones(len(dst))] @ Td.T
    rows = []
    for (x, y, w), (u, v, t) in zip(hs, hd, strict=False):
        rows.append([0, 0, 0, -t * x, -t * y, -t * w, v * x, v * y, v * w])
        rows.append([t * x, t * y, t * w, 0, 0, 0, -u * x, -u * y, -u * w])
    H = np.linalg.svd(np.asarray(rows))[2][-1].reshape(3, 3)
    return np.linalg.inv(Td) @ H @ Ts


def _poles(means, covs, line):
    """Poles of ``line`` (homogeneous) w.r.t. the ellipses ``(x-mu)^T (4 cov)^-1 (x-mu) = 1``.

    The conic's inverse is, up to scale, ``[[mu mu^T - S, mu], [mu^T, 1]]`` with ``S = 4 cov``,
    so the pole is ``[mu (mu . l) - S l + mu l_w, mu . l + l_w]`` with ``l = line[:2]``.
    """
    n_l, l_w = line[:2], line[2]
    along = means @ n_l + l_w
    xy = means * along[:, None] - 4.0 * covs @ n_l
    return xy / along[:, None]


def plane_layout(markers_T):
    """2-D coordinates of coplanar markers in their own plane (for :func:`extract_markers`).

    ``markers_T`` (N, 3), N >= 4, not all collinear. Coordinates are along two orthonormal
    in-plane axes; raises ``ValueError`` if the points are not coplanar (1e-6 relative).
    """
    p = finite_array(markers_T, "markers_T", shape=(None, 3))
    if len(p) < 4:
        raise ValueError(f"markers_T needs at least 4 points, got {len(p)}")
    d = p - p.mean(axis=0)
    _, s, Vt = np.linalg.svd(d)
    scale = max(s[0], 1e-12)
    if s[1] < 1e-6 * scale:
        raise ValueError("markers_T are collinear")
    if s[2] > 1e-6 * scale:
        raise ValueError("markers_T are not coplanar; the perspective correction needs a plane")
    return d @ Vt[:2].T


def extract_markers(image, colors=TARGET_COLORS, *, layout=None, core_threshold=0.6,
                    min_core_pixels=12, max_shape_residual=0.12, max_shape_gap=0.8, border=1,
                    margin=2,
                    search_step=2):
    """Marker centres in a colour image.

    Parameters
    ----------
    image : (H, W, 3 or 4) uint8
        RGB or RGBA; the alpha channel is ignored.
    colors : (N, 3)
        Each marker's on-channels, e.g. ``(1, 1, 0)`` for yellow (:data:`TARGET_COLORS`).
    layout : (N, 2), optional
        The markers' coordinates in their plane (:func:`plane_layout`). With it, and at least
        4 valid markers, each centre is corrected from the ellipse centre to the image of the
        disc centre (module docstring).
    core_threshold : float
        Coverage above which a pixel is a core pixel of a marker.
    min_core_pixels : int
        Fewer core pixels than this: ``"missing"``.
    max_shape_residual, max_shape_gap : float
        Above either: ``"not_an_ellipse"`` (part-occluded or split); see ``shape_residual``
        and ``shape_gap`` of :class:`MarkerDetections`.
    border : int
        Core pixels this close to the image edge: ``"at_border"``.
    margin : int
        Pixels around the core's bounding box that contribute edge coverage.
    search_step : int
        The core pixels are searched on every ``search_step``-th row and column (4x less work
        at 2); coverage and moments always use every pixel.

    Returns
    -------
    MarkerDetections
    """
    colors = _check_colors(colors)
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, 3 or 4) uint8, got {image.shape} {image.dtype}")
    n = len(colors)
    if layout is not None:
        layout = finite_array(layout, "layout", shape=(n, 2))
    height, width = image.shape[:2]
    step = int(search_step)
    if step < 1:
        raise ValueError(f"search_step must be a positive integer, got {search_step}")
    table = _label_table(colors, core_threshold)
    coarse = image if step == 1 else np.ascontiguousarray(image[::step, ::step])
    labels = _labels(coarse, table)
    coarse_width = labels.shape[1]
    flat = np.flatnonzero(labels)
    flat_labels = labels.ravel()[flat]

    pixels = np.full((n, 2), np.nan)
    valid = np.zeros(n, dtype=bool)
    reason = ["missing"] * n
    area = np.zeros(n)
    residual = np.full(n, np.nan)
    gap = np.full(n, np.nan)
    covs = np.zeros((n, 2, 2))
    for k in range(n):
        core = flat[flat_labels == k + 1]
        if len(core) * step * step < min_core_pixels:
            continue
        rows, cols = np.divmod(core, coarse_width)
        # Full-resolution bounds of the core (a coarse sample stands for a step x step block).
        r0, c0 = rows.min() * step, cols.min() * step
        r1, c1 = rows.max() * step + step - 1, cols.max() * step + step - 1
        if r0 < border or c0 < border or r1 >= height - border or c1 >= width - border:
            reason[k] = "at_border"
            continue
        grow = margin + step - 1
        r0, c0 = max(r0 - grow, 0), max(c0 - grow, 0)
        r1, c1 = min(r1 + grow + 1, height), min(c1 + grow + 1, width)
        alpha = coverage(image[r0:r1, c0:c1, :3], colors[k]).ravel().astype(float)
        ii, jj = np.divmod(np.arange(alpha.size), c1 - c0)
        points = np.c_[jj + c0 + 0.5, ii + r0 + 0.5]  # pixel centres (module docstring of skew)
        total, mean, cov = _moments(points, alpha)
        area[k] = total
        # Over the whole window: coverage outside the ellipse and holes inside it both count.
        residual[k], gap[k] = _shape_misfit(points, alpha, mean, cov)
        if not (residual[k] <= max_shape_residual and gap[k] <= max_shape_gap):
            reason[k] = "not_an_ellipse"
            continue
        pixels[k], covs[k], valid[k], reason[k] = mean, cov, True, "ok"
    centres = pixels.copy()
    if layout is not None and valid.sum() >= 4:
        ok = np.flatnonzero(valid)
        for _ in range(2):
            H = _homography(layout[ok], pixels[ok])
            line = np.linalg.inv(H).T @ np.array([0.0, 0.0, 1.0])
            pixels[ok] = _poles(centres[ok], covs[ok], line)
    return MarkerDetections(pixels, valid, tuple(reason), area, residual, gap, centres)


class MarkerDetector:
    """:func:`extract_markers` with its arguments fixed and checked once, at construction
    (so a bad argument fails when a system is built, not mid-run)."""

    def __init__(self, colors=TARGET_COLORS, layout=None, **options):
        self.colors = _check_colors(colors)
        self.layout = None if layout is None else np.asarray(layout, dtype=float)
        self.options = options
        self(np.zeros((4, 4, 4), np.uint8))  # raises ValueError for bad arguments

    #: It needs no memory of earlier frames.
    remembers = False

    def __len__(self):
        return len(self.colors)

    def __call__(self, image):
        """The :class:`MarkerDetections` of an (H, W, 3 or 4) uint8 image."""
        return extract_markers(image, self.colors, layout=self.layout, **self.options)
