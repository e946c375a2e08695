"""Skew as a pixel map, supersampling and the pixel convention (pure numpy)."""

import numpy as np
import pytest

from tbz_drake.vision.camera import intrinsic_matrix
from tbz_drake.vision.skew import (
    apply_skew,
    box_downsample,
    is_skewed,
    render_geometry,
    row_shift,
    skew_free,
    supersampled,
)


@pytest.mark.parametrize("phi", [1.53, 1.45, 1.69])
def test_apply_skew_samples_the_skew_free_image_where_a_a_u_inverse_says(phi):
    # A horizontal ramp whose value is its column index tells where each output pixel sampled.
    A = intrinsic_matrix(300.0, 320.0, 100.0, 60.0, phi)
    width, height = 200, 120
    g = render_geometry(A, width, height)
    assert g.width < 256
    ramp = np.broadcast_to(np.arange(g.width, dtype=np.uint8)[None, :, None],
                           (height, g.width, 4)).copy()
    out = apply_skew(ramp, A, width, g.pad).astype(float)[..., 0]
    # Independently: output pixel centre p (skewed camera) -> m = A^-1 p -> A_u m in the
    # rendered camera (principal point moved right by pad) -> minus 0.5 for the index.
    jj, ii = np.meshgrid(np.arange(width), np.arange(height))
    p = np.stack([jj + 0.5, ii + 0.5, np.ones_like(jj, dtype=float)], axis=-1)
    A_render = skew_free(A)
    A_render[0, 2] += g.pad
    expected = (p @ np.linalg.inv(A).T @ A_render.T)[..., 0] - 0.5
    np.testing.assert_allclose(out, expected, atol=0.51)  # uint8 rounding of a linear blend
    assert abs(np.mean(out - expected)) < 0.02


def test_render_geometry_covers_the_skewed_image_and_keeps_focal_terms():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    g = render_geometry(A, 640, 480)
    assert (g.fx, g.fy, g.cy) == (A[0, 0], A[1, 1], A[1, 2])
    k = row_shift(A)
    np.testing.assert_allclose(k, 868.0 / 878.0 * np.cos(1.53))
    # Every output row's source span [shift, shift + 640] lies inside the render.
    shifts = g.pad + k * (np.arange(480) + 0.5 - 245.0)
    assert shifts.min() >= 0 and shifts.max() + 641 <= g.width
    assert g.cx == 345.0 + g.pad


def test_without_skew_the_render_is_the_camera_and_apply_skew_is_the_identity():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, np.pi / 2)
    assert not is_skewed(A)
    g = render_geometry(A, 64, 48)
    assert (g.width, g.height, g.pad, g.cx) == (64, 48, 0, 345.0)
    image = np.random.default_rng(0).integers(0, 256, (48, 64, 4), dtype=np.uint8)
    np.testing.assert_array_equal(apply_skew(image, A, 64, 0), image)


def test_apply_skew_refuses_a_render_that_is_too_narrow_and_non_uint8_images():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.4)
    with pytest.raises(ValueError, match="too narrow for this skew"):
        apply_skew(np.zeros((480, 640, 4), np.uint8), A, 640, 0)
    with pytest.raises(ValueError, match=r"image must be \(H, W, C\) uint8"):
        apply_skew(np.zeros((480, 700, 4)), A, 640, 20)
    with pytest.raises(ValueError, match="image size must be positive"):
        render_geometry(A, 0, 480)


@pytest.mark.parametrize("factor", [2, 3])
def test_box_downsample_is_the_rounded_block_mean(factor):
    image = np.random.default_rng(factor).integers(0, 256, (6 * factor, 9 * factor, 4),
                                                   dtype=np.uint8)
    blocks = image.reshape(6, factor, 9, factor, 4).astype(float).mean(axis=(1, 3))
    out = box_downsample(image, factor)
    assert out.shape == (6, 9, 4) and out.dtype == np.uint8
    assert np.abs(out - blocks).max() <= 0.5 + 1e-9
    assert box_downsample(image, 1) is image
    with pytest.raises(ValueError, match="not a multiple of supersample 2"):
        box_downsample(image[:-1], 2)


def test_supersampled_intrinsics_scale_without_a_half_pixel_term():
    A = intrinsic_matrix(500.0, 510.0, 320.0, 240.0, np.pi / 2)
    g = render_geometry(A, 640, 480)
    width, height, fx, fy, cx, cy = supersampled(g, 3)
    assert (width, height) == (1920, 1440)
    # A point's fine pixel coordinate is 3x its coarse one, so fine pixel block 3j..3j+2
    # covers coarse pixel j exactly.
    m = np.array([0.1, -0.2])
    assert np.isclose(fx * m[0] + cx, 3 * (g.fx * m[0] + g.cx))
    assert np.isclose(fy * m[1] + cy, 3 * (g.fy * m[1] + g.cy))
    with pytest.raises(ValueError, match="supersample must be a positive integer"):
        supersampled(g, 0)
