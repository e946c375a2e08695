"""Rendering a skewed camera with a skew-free renderer (docs/design.md section 9.3).

Drake's ``CameraInfo`` has no skew term, but the paper's cameras do (eq. 9, phi = 1.53 rad). A
skewed camera's image is the skew-free image under the affine pixel map ``A A_u^-1``, where
``A_u`` is ``A`` with its skew entry ``A[0, 1]`` set to zero. The map leaves ``v`` unchanged and
shifts ``u`` by ``A[0, 1] / A[1, 1] * (v - v0)``, so resampling it is a sub-pixel horizontal
shift of each row: bilinear interpolation with a zero vertical fraction.

Anti-aliasing: the renderer's edges are nearly binary, which puts ~0.04 px of pixelisation noise
on a disc's centroid. Rendering ``f`` times finer and averaging ``f x f`` blocks
(:func:`box_downsample`) gives each edge pixel its covered fraction: 0.013 px at ``f = 2``
(measured in tests/test_rendered.py), for ``f^2`` times the render cost.

Pixel convention: as in the rest of the project, a pixel ``[u, v]`` is ``A m`` (eq. 5). The
renderer's pixel ``(row i, column j)`` covers ``[j, j+1) x [i, i+1)`` in those coordinates, so
its centre is ``(j + 0.5, i + 0.5)`` (docs/design.md section 9.3, "half-pixel offset").
"""

from typing import NamedTuple

import numpy as np

from tbz_drake.vision.camera import check_intrinsics


class RenderGeometry(NamedTuple):
    """The skew-free camera to render so that :func:`apply_skew` can fill a skewed image.

    ``fx, fy, cx, cy`` and ``width x height`` describe the rendered (skew-free, wider) image;
    ``pad`` is how many columns it has to the left of the skewed image's column 0.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    pad: int


def skew_free(A):
    """``A_u``: the intrinsic matrix ``A`` without its skew entry."""
    A_u = check_intrinsics(A, "A").copy()
    A_u[0, 1] = 0.0
    return A_u


def row_shift(A):
    """``k`` such that the skew-free ``u_u = u + k (v - v0)`` for a skewed pixel ``[u, v]``.

    From eq. (9), ``k = -A[0, 1] / A[1, 1] = (l1 / l2) cos(phi)``.
    """
    A = check_intrinsics(A, "A")
    return float(-A[0, 1] / A[1, 1])


def is_skewed(A):
    """Whether ``A``'s skew moves any pixel of a 10^4 px image by more than 1e-6 px."""
    return abs(row_shift(A)) * 1e4 > 1e-6


def render_geometry(A, width, height):
    """The skew-free camera whose image covers every pixel of the skewed ``width x height``
    image of ``A`` (one spare column on each side for interpolation). Without skew it is the
    camera itself (``pad = 0``)."""
    A = check_intrinsics(A, "A")
    width, height = int(width), int(height)
    if width < 1 or height < 1:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    if not is_skewed(A):
        return RenderGeometry(fx=float(A[0, 0]), fy=float(A[1, 1]), cx=float(A[0, 2]),
                              cy=float(A[1, 2]), width=width, height=height, pad=0)
    k = row_shift(A)
    shifts = k * (np.array([0.0, float(height)]) - A[1, 2])
    pad = int(np.ceil(max(0.0, -shifts.min()))) + 1
    extra = int(np.ceil(max(0.0, shifts.max()))) + 2
    return RenderGeometry(fx=float(A[0, 0]), fy=float(A[1, 1]), cx=float(A[0, 2]) + pad,
                          cy=float(A[1, 2]), width=width + pad + extra, height=height, pad=pad)


def apply_skew(image_u, A, width, pad):
    """The skewed image of ``A`` from the skew-free image ``image_u`` of :func:`render_geometry`.

    ``image_u`` is ``(height, width_u, C)`` uint8 (any channel count). Each output row ``i`` is
    row ``i`` of ``image_u`` shifted by ``pad + k (i + 0.5 - v0)`` columns (see
    :func:`row_shift`), linearly interpolated in fixed point (1/256 px). Returns
    ``(height, width, C)`` uint8.
    """
    image_u = np.asarray(image_u)
    if image_u.ndim != 3 or image_u.dtype != np.uint8:
        raise ValueError(f"image must be (H, W, C) uint8, got {image_u.shape} {image_u.dtype}")
    A = check_intrinsics(A, "A")
    height, width_u = image_u.shape[:2]
    width = int(width)
    if not is_skewed(A):
        return np.array(image_u[:, pad:pad + width])
    shift = pad + row_shift(A) * (np.arange(height) + 0.5 - A[1, 2])
    start = np.floor(shift).astype(int)
    if start.min() < 0 or start.max() + width + 1 > width_u:
        raise ValueError("the skew-free image is too narrow for this skew; "
                         "use render_geometry() to size it")
    weight = np.round((shift - start) * 256.0).astype(np.uint16)
    out = np.empty((height, width, image_u.shape[2]), dtype=np.uint8)
    # Rows with the same integer shift form contiguous bands (the shift is monotonic in i).
    edges = np.flatnonzero(np.diff(start)) + 1
    for band in np.split(np.arange(height), edges):
        i0, i1 = band[0], band[-1] + 1
        s = start[i0]
        w = weight[i0:i1, None, None]
        left = image_u[i0:i1, s:s + width].astype(np.uint16)
        right = image_u[i0:i1, s + 1:s + 1 + width].astype(np.uint16)
        out[i0:i1] = ((left * (256 - w) + right * w + 128) >> 8).astype(np.uint8)
    return out


def supersampled(geometry, factor):
    """``(width, height, fx, fy, cx, cy)`` of ``geometry`` rendered ``factor`` times finer.

    A fine pixel ``(i, j)`` covers ``[j/f, (j+1)/f) x [i/f, (i+1)/f)`` of the coarse image, so
    the fine intrinsics are ``diag(f, f, 1)`` times the coarse ones, with no half-pixel term.
    """
    f = int(factor)
    if f < 1:
        raise ValueError(f"supersample must be a positive integer, got {factor}")
    g = geometry
    return g.width * f, g.height * f, g.fx * f, g.fy * f, g.cx * f, g.cy * f


def box_downsample(image, factor):
    """Average ``factor x factor`` blocks of an (H f, W f, C) uint8 image (rounded)."""
    f = int(factor)
    if f == 1:
        return image
    height, width = image.shape[0] // f, image.shape[1] // f
    if image.shape[0] != height * f or image.shape[1] != width * f:
        raise ValueError(f"image {image.shape[:2]} is not a multiple of supersample {f}")
    # Strided adds (much faster than a reshape-and-sum over the block axes).
    rows = image[0::f].astype(np.uint16)
    for r in range(1, f):
        rows += image[r::f]
    total = rows[:, 0::f].copy()
    for c in range(1, f):
        total += rows[:, c::f]
    total += (f * f) // 2
    total //= f * f
    return total.astype(np.uint8)
