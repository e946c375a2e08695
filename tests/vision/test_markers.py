"""The colour-disc feature extractor on synthetic anti-aliased images (no renderer)."""

import numpy as np
import pytest
from synthetic import PLATE_RGB, disc_image

from tbz_drake.geometry import look_at
from tbz_drake.targets import DISC_MARKERS_T as DEFAULT_MARKERS_T
from tbz_drake.vision.camera import intrinsic_matrix, project_points
from tbz_drake.vision.markers import (
    MIN_BRIGHTNESS,
    TARGET_COLORS,
    coverage,
    extract_markers,
    plane_layout,
)

A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
MARKERS_W = np.asarray(DEFAULT_MARKERS_T) + np.array([0.6, 0.0, 0.0])
LAYOUT = plane_layout(DEFAULT_MARKERS_T)
RADIUS = 0.012


def view(tilt_deg, distance, azimuth_deg=30.0, aim=(0.6, 0.0, 0.0)):
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    eye = np.asarray(aim) + distance * np.array([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a),
                                                 np.cos(t)])
    return look_at(eye, aim, up_W=(1.0, 0.0, 0.0))


def image_at(X_WC, **kwargs):
    return disc_image(A, X_WC, MARKERS_W, [0.0, 0.0, 1.0], RADIUS, TARGET_COLORS, **kwargs)


def test_coverage_is_the_mixed_fraction_whatever_the_shading():
    for color in TARGET_COLORS:
        pure = np.asarray(color) * 255.0
        for shade in (1.0, 0.6):
            for alpha in (0.0, 0.3, 0.7, 1.0):
                rgb = shade * (alpha * pure + (1 - alpha) * np.asarray(PLATE_RGB)) * (255 / 242)
                got = coverage(np.asarray(rgb)[None], color)[0]
                assert abs(got - alpha) < 0.06, (color, shade, alpha, got)
    # Dark pixels never count, whatever their colour ratios (renderer noise on black).
    dark = np.array([[MIN_BRIGHTNESS - 1, 0, 0]])
    assert coverage(dark, (1, 0, 0))[0] == 0.0


@pytest.mark.parametrize("tilt, distance", [(0.0, 0.35), (20.0, 0.5), (40.0, 0.4),
                                            (40.0, 0.8)])
def test_centres_match_the_projected_disc_centres_after_the_perspective_correction(
        tilt, distance):
    X_WC = view(tilt, distance)
    truth = project_points(MARKERS_W, X_WC, A)[0]
    det = extract_markers(image_at(X_WC), layout=LAYOUT)
    assert det.valid.all() and det.reason == ("ok",) * 4
    assert np.abs(det.pixels - truth).max() < 0.03
    # The ellipse centres alone are off by the perspective shift, which grows with the tilt.
    raw = np.linalg.norm(det.ellipse_centres - truth, axis=1).max()
    if tilt >= 20.0 and distance <= 0.5:
        assert raw > 0.1
    without = extract_markers(image_at(X_WC))
    np.testing.assert_allclose(without.pixels, det.ellipse_centres)


def test_a_missing_marker_is_reported_and_never_guessed():
    X_WC = view(10.0, 0.5)
    image = image_at(X_WC)
    truth = project_points(MARKERS_W, X_WC, A)[0]
    # Paint marker 3 (blue) over with the plate's colour.
    u, v = truth[2]
    image[int(v) - 30:int(v) + 30, int(u) - 30:int(u) + 30, :3] = PLATE_RGB
    det = extract_markers(image, layout=LAYOUT)
    assert det.reason == ("ok", "ok", "missing", "ok")
    assert np.isnan(det.pixels[2]).all() and not det.valid[2]
    # With 3 markers the perspective correction (which needs 4) is skipped, not faked.
    np.testing.assert_allclose(det.pixels[[0, 1, 3]], det.ellipse_centres[[0, 1, 3]])


@pytest.mark.parametrize("fraction", [0.5, 0.3, 0.1, 0.05])
def test_a_part_occluded_marker_is_not_an_ellipse(fraction):
    X_WC = view(0.0, 0.5)
    image = image_at(X_WC)
    u, v = project_points(MARKERS_W, X_WC, A)[0][0]
    r_px = RADIUS * 868.0 / 0.5
    # A grey occluder covering the given fraction of the disc's width, from its left side.
    cut = round(u - r_px + 2 * r_px * fraction)
    image[int(v - 40):int(v + 40), int(u - 40):cut, :3] = 128
    det = extract_markers(image, layout=LAYOUT)
    assert det.reason[0] == "not_an_ellipse" and not det.valid[0]
    assert det.reason[1:] == ("ok",) * 3
    assert det.shape_gap[0] > 0.8 and (det.shape_gap[1:] < 0.1).all()


def test_two_blobs_of_one_colour_are_refused():
    X_WC = view(0.0, 0.5)
    image = image_at(X_WC)
    image[10:30, 10:30, :3] = (255, 0, 0)  # a red patch elsewhere
    assert extract_markers(image).reason[0] == "not_an_ellipse"


def test_a_marker_cut_by_the_image_border_is_invalid():
    X_WC = view(0.0, 0.5, aim=(0.6 + 0.13, 0.13, 0.0))
    det = extract_markers(image_at(X_WC), layout=LAYOUT)
    assert "at_border" in det.reason
    for k, reason in enumerate(det.reason):
        assert (reason == "ok") == det.valid[k]
        assert np.isnan(det.pixels[k]).all() == (reason != "ok")


def test_rgb_and_rgba_inputs_agree_and_search_step_changes_nothing_but_speed():
    image = image_at(view(25.0, 0.45))
    rgba = extract_markers(image, layout=LAYOUT)
    rgb = extract_markers(image[..., :3].copy(), layout=LAYOUT)
    fine = extract_markers(image, layout=LAYOUT, search_step=1)
    np.testing.assert_allclose(rgb.pixels, rgba.pixels)
    np.testing.assert_allclose(fine.pixels, rgba.pixels)


@pytest.mark.parametrize("call, match", [
    (lambda: extract_markers(np.zeros((4, 4), np.uint8)), r"image must be \(H, W, 3 or 4\)"),
    (lambda: extract_markers(np.zeros((4, 4, 4))), r"uint8"),
    (lambda: extract_markers(np.zeros((4, 4, 4), np.uint8), [(1, 1, 1)]), "at least one on"),
    (lambda: extract_markers(np.zeros((4, 4, 4), np.uint8), [(1, 0, 0), (1, 0, 0)]),
     "must be distinct"),
    (lambda: extract_markers(np.zeros((4, 4, 4), np.uint8), [(2, 0, 0)]), "flags of 0 or 1"),
    (lambda: extract_markers(np.zeros((4, 4, 4), np.uint8), layout=np.zeros((3, 2))),
     r"layout must have shape \(4, 2\)"),
    (lambda: extract_markers(np.zeros((4, 4, 4), np.uint8), search_step=0), "search_step"),
    (lambda: plane_layout([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]), "collinear"),
    (lambda: plane_layout([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), "not coplanar"),
    (lambda: plane_layout([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), "at least 4 points"),
])
def test_bad_arguments_get_one_line_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_plane_layout_keeps_the_distances_between_markers():
    tilted = np.asarray(DEFAULT_MARKERS_T) @ look_at([0, 0, 0], [1, 2, 3])[:3, :3].T
    layout = plane_layout(tilted)
    d = lambda p: np.linalg.norm(p[:, None] - p[None], axis=-1)  # noqa: E731 (a one-line reader, named)
    np.testing.assert_allclose(d(layout), d(np.asarray(DEFAULT_MARKERS_T)), atol=1e-12)
