"""Camera model, eq. (9), and projection, eqs. (2) and (5)."""

import numpy as np
import pytest

from tbz_drake.geometry import look_at, pose
from tbz_drake.vision.camera import (
    intrinsic_matrix,
    intrinsic_parameters,
    normalized_to_pixels,
    pinhole_rows,
    pixels_to_normalized,
    project_directions,
    project_points,
    projection_rows,
)


def test_intrinsic_matrix_is_eq_9():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    expected = [[868.0, -868.0 / np.tan(1.53), 345.0], [0.0, 878.0 / np.sin(1.53), 245.0],
                [0.0, 0.0, 1.0]]
    np.testing.assert_allclose(A, expected, rtol=0, atol=1e-12)
    no_skew = intrinsic_matrix(500.0, 510.0, 320.0, 240.0, np.pi / 2)
    assert abs(no_skew[0, 1]) < 1e-12 and no_skew[1, 1] == pytest.approx(510.0)


def test_intrinsic_parameters_round_trip():
    params = (868.0, 878.0, 345.0, 245.0, 1.53)
    np.testing.assert_allclose(intrinsic_parameters(intrinsic_matrix(*params)), params,
                               rtol=1e-12)


@pytest.mark.parametrize("args, match", [
    ((0.0, 800.0, 320.0, 240.0, 1.5), "focal terms must be positive"),
    ((800.0, -1.0, 320.0, 240.0, 1.5), "focal terms must be positive"),
    ((800.0, 800.0, 320.0, 240.0, 0.0), r"phi must lie in \(0, pi\)"),
    ((800.0, 800.0, 320.0, 240.0, np.pi), r"phi must lie in \(0, pi\)"),
    ((800.0, 800.0, 320.0, 240.0, -0.3), r"phi must lie in \(0, pi\)"),
    ((800.0, 800.0, 320.0, 240.0, 1e-310), "phi = 1e-310 is too close to 0 or pi"),
    ((np.nan, 800.0, 320.0, 240.0, 1.5), "l1 contains a non-finite value"),
    ((800.0, 800.0, np.inf, 240.0, 1.5), "u0 contains a non-finite value"),
])
def test_intrinsic_matrix_rejects_bad_values(args, match):
    with pytest.raises(ValueError, match=match):
        intrinsic_matrix(*args)


def test_projection_matches_pinhole_by_hand():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    X_WC = look_at([0.1, -0.2, 0.6], [0.0, 0.0, 0.0])
    p_W = np.array([[0.0, 0.0, 0.0], [0.05, 0.02, 0.01], [-0.03, 0.04, 0.0]])
    pixels, depths = project_points(p_W, X_WC, A)
    for k, point in enumerate(p_W):
        p_C = X_WC[:3, :3].T @ (point - X_WC[:3, 3])
        m = p_C / p_C[2]
        np.testing.assert_allclose(pixels[k], (A @ m)[:2], atol=1e-10)
        assert depths[k] == pytest.approx(p_C[2], abs=1e-14)
    m = pixels_to_normalized(pixels, A)
    np.testing.assert_allclose(normalized_to_pixels(m, A), pixels, atol=1e-10)
    np.testing.assert_allclose(m[:, 2], 1.0)


def test_projection_names_the_point_behind_the_camera():
    A = intrinsic_matrix(800.0, 800.0, 320.0, 240.0, np.pi / 2)
    p_W = np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 2.0], [0.0, 0.0, -0.5]])
    with pytest.raises(ValueError, match=r"point 2 is at or behind the camera \(depth -0.5 m\)"):
        project_points(p_W, pose(), A)
    with pytest.raises(ValueError, match="point 0 is at or behind the camera"):
        project_points([[0.1, 0.0, 0.0]], pose(), A)


def test_projection_rejects_bad_arguments():
    A = intrinsic_matrix(800.0, 800.0, 320.0, 240.0, np.pi / 2)
    with pytest.raises(ValueError, match=r"p_WP must have shape \(N, 3\)"):
        project_points(np.zeros((3, 2)), pose(), A)
    with pytest.raises(ValueError, match="X_WC rotation block is not a rotation matrix"):
        project_points([[0.0, 0.0, 1.0]], np.diag([2.0, 1.0, 1.0, 1.0]), A)
    with pytest.raises(ValueError, match="p_WP contains a non-finite value"):
        project_points([[0.0, np.nan, 1.0]], pose(), A)
    with pytest.raises(ValueError, match="A must be upper triangular"):
        project_points([[0.0, 0.0, 1.0]], pose(), np.ones((3, 3)))


def test_pose_and_intrinsics_checks():
    A = intrinsic_matrix(800.0, 800.0, 320.0, 240.0, np.pi / 2)
    X = pose()
    X[3, 0] = 1.0
    with pytest.raises(ValueError, match=r"X_WC must have last row \[0, 0, 0, 1\]"):
        project_points([[0.0, 0.0, 1.0]], X, A)
    bad = A.copy()
    bad[0, 0] = -800.0
    with pytest.raises(ValueError, match="A must have positive focal terms"):
        pixels_to_normalized([[1.0, 2.0]], bad)


def test_project_directions_gives_unit_vanishing_points():
    A = intrinsic_matrix(800.0, 800.0, 320.0, 240.0, np.pi / 2)
    q = project_directions([[0.0, 0.0, 2.0], [1.0, 0.0, 0.0]], pose(), A)
    np.testing.assert_allclose(q[0], [320.0, 240.0, 1.0] / np.linalg.norm([320.0, 240.0, 1.0]))
    np.testing.assert_allclose(q[1], [1.0, 0.0, 0.0])  # parallel to the image: at infinity
    with pytest.raises(ValueError, match="d_W has a zero direction"):
        project_directions([[0.0, 0.0, 0.0]], pose(), A)


def test_projection_and_pinhole_rows_are_project_points_in_scalar_arithmetic():
    rng = np.random.default_rng(4)
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    X_WC = look_at([0.6, 0.1, 1.2], [0.6, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    p_W = rng.uniform([0.4, -0.2, -0.1], [0.8, 0.2, 0.1], size=(6, 3))
    X_CW = np.linalg.inv(X_WC)
    P = projection_rows(A, X_WC, np.eye(4))  # world points: B = W
    np.testing.assert_allclose(P, A @ X_CW[:3], rtol=0, atol=1e-9)
    X_WB = pose(X_WC[:3, :3] @ X_WC[:3, :3], [0.1, -0.2, 0.3])  # a body with a pose of its own
    p_B = p_W @ X_WB[:3, :3] - X_WB[:3, 3] @ X_WB[:3, :3]  # the same points in B
    np.testing.assert_allclose(
        pinhole_rows(projection_rows(A, X_WC[:3], X_WB[:3]), p_B.tolist())[0],
        pinhole_rows(P, p_W.tolist())[0], rtol=0, atol=1e-9)
    pixels, depths = pinhole_rows(P, p_W.tolist())
    expected, expected_depths = project_points(p_W, X_WC, A)
    np.testing.assert_allclose(np.reshape(pixels, (-1, 2)), expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(depths, expected_depths, rtol=0, atol=1e-12)
    behind = [[0.6, 0.1, 1.5]]  # above the camera, which looks down: its numerators, unscaled
    pixels, depths = pinhole_rows((A @ X_CW[:3]).tolist(), behind)
    numerators = A @ (X_CW[:3, :3] @ behind[0] + X_CW[:3, 3])
    assert depths[0] < 0.0
    np.testing.assert_allclose(pixels, numerators[:2], rtol=1e-12)
