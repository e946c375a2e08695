"""Euclidean homographies and their decomposition against synthetic ground truth, eqs.
(19)-(28)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import perturbed_intrinsics, plane_scene, random_rotation, same_up_to_scale
from synthetic import solutions_contain as contains

from tbz_drake.geometry import rotation_angle
from tbz_drake.vision.camera import pixels_to_normalized, project_directions
from tbz_drake.vision.decomposition import (
    decompose_homography,
    depth_ratios,
    euclidean_homography,
    normal_constrained_rotation,
    normalize_by_rotation,
    normalize_homography,
    normalize_in_plane,
    rotation_from_vanishing_points,
    select_decomposition,
)
from tbz_drake.vision.homography import estimate_homography


@pytest.mark.parametrize("seed", range(20))
def test_decomposition_contains_truth_and_selector_picks_it(seed):
    rng = np.random.default_rng(100 + seed)
    scene = plane_scene(rng)
    H = euclidean_homography(estimate_homography(scene.p_D, scene.p_C), scene.A)
    solutions = decompose_homography(H)
    assert len(solutions) == 4
    assert contains(solutions, scene.R, scene.x_h, scene.n, 1e-6)
    for s in solutions:
        np.testing.assert_allclose(s.R.T @ s.R, np.eye(3), atol=1e-9)
        assert np.linalg.det(s.R) == pytest.approx(1.0)
        np.testing.assert_allclose(s.R + np.outer(s.x_h, s.n), normalize_homography(H),
                                   atol=1e-9)
    m_D = pixels_to_normalized(scene.p_D, scene.A)
    held = scene.n + rng.normal(scale=0.02, size=3)
    chosen = select_decomposition(solutions, m_D, held / np.linalg.norm(held))
    np.testing.assert_allclose(chosen.R, scene.R, atol=1e-6)
    np.testing.assert_allclose(chosen.n, scene.n, atol=1e-6)
    np.testing.assert_allclose(chosen.x_h, scene.x_h, atol=1e-6)


def test_visibility_removes_the_mirrored_pair():
    scene = plane_scene(np.random.default_rng(7))
    solutions = decompose_homography(scene.H)
    m_D = pixels_to_normalized(scene.p_D, scene.A)
    visible = [s for s in solutions if np.all(m_D @ s.n > 0)]
    assert 1 <= len(visible) <= 2
    assert contains(visible, scene.R, scene.x_h, scene.n, 1e-6)
    with pytest.raises(ValueError, match="no decomposition keeps every point in front"):
        select_decomposition([s._replace(n=-s.n) for s in visible], m_D)


def test_pure_rotation_has_one_solution_with_zero_translation():
    R = random_rotation(np.random.default_rng(3), 0.5)
    solutions = decompose_homography(2.5 * R)
    assert len(solutions) == 1
    np.testing.assert_allclose(solutions[0].R, R, atol=1e-9)
    np.testing.assert_allclose(solutions[0].x_h, 0.0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_points=st.integers(4, 9),
       scale=st.floats(0.01, 100.0))
def test_property_estimate_and_decompose(seed, n_points, scale):
    scene = plane_scene(np.random.default_rng(seed), n_points=n_points)
    G = estimate_homography(scene.p_D, scene.p_C)
    assert same_up_to_scale(G, scene.G) < 1e-8
    solutions = decompose_homography(scale * euclidean_homography(G, scene.A))
    assert contains(solutions, scene.R, scene.x_h, scene.n, 1e-5)


def test_euclidean_homography_is_eq_23():
    rng = np.random.default_rng(11)
    scene = plane_scene(rng)
    A_hat = perturbed_intrinsics(scene.A, rng)
    A_tilde = np.linalg.solve(A_hat, scene.A)
    H_hat = euclidean_homography(scene.G, A_hat)
    np.testing.assert_allclose(H_hat, A_tilde @ scene.H @ np.linalg.inv(A_tilde), atol=1e-9)


def test_depth_ratios_are_depth_over_depth():
    scene = plane_scene(np.random.default_rng(5), n_points=6)
    m_D = pixels_to_normalized(scene.p_D, scene.A)
    H_n = normalize_homography(euclidean_homography(estimate_homography(scene.p_D, scene.p_C),
                                                    scene.A))
    np.testing.assert_allclose(depth_ratios(H_n, m_D), scene.Z_D / scene.Z_C, rtol=1e-9)


def test_normalize_in_plane_recovers_the_euclidean_scale():
    for seed in range(10):
        scene = plane_scene(np.random.default_rng(300 + seed))
        for scale in (0.01, 1.0, 70.0):
            np.testing.assert_allclose(normalize_in_plane(scale * scene.H, scene.n), scene.H,
                                       atol=1e-12)
    with pytest.raises(ValueError, match="H maps the plane's directions to zero"):
        normalize_in_plane(np.outer([1.0, 0, 0], [0, 0, 1.0]), [0.0, 0.0, 1.0])


def test_normal_constrained_rotation_is_exact_with_the_true_normal():
    for seed in range(10):
        scene = plane_scene(np.random.default_rng(200 + seed))
        np.testing.assert_allclose(normal_constrained_rotation(scene.H, scene.n), scene.R,
                                   atol=1e-9)


def test_normal_constrained_rotation_error_is_linear_in_noise_near_identity():
    """Near convergence (H -> I) the normal-constrained estimate keeps an error proportional to
    the pixel noise and no larger than the analytic decomposition's selected branch."""
    rng = np.random.default_rng(0)
    scene = plane_scene(rng, motion=1e-4, max_rotation=1e-4)
    m_D = pixels_to_normalized(scene.p_D, scene.A)
    medians = []
    for noise in (1e-3, 1e-2):
        analytic, constrained = [], []
        for _ in range(100):
            p_C = scene.p_C + rng.normal(scale=noise, size=scene.p_C.shape)
            H = normalize_homography(euclidean_homography(
                estimate_homography(scene.p_D, p_C), scene.A))
            chosen = select_decomposition(decompose_homography(H), m_D, scene.n)
            analytic.append(rotation_angle(chosen.R.T @ scene.R))
            constrained.append(rotation_angle(normal_constrained_rotation(H, scene.n).T
                                              @ scene.R))
        medians.append(np.median(constrained))
        assert np.median(constrained) <= 1.2 * np.median(analytic)
    assert 5.0 < medians[1] / medians[0] < 20.0


def test_rotation_from_vanishing_points_is_similar_to_the_true_rotation():
    rng = np.random.default_rng(21)
    scene = plane_scene(rng)
    A_hat = perturbed_intrinsics(scene.A, rng)
    directions = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0]])
    q_D = project_directions(directions, scene.X_WD, scene.A)
    q_C = project_directions(directions, scene.X_WC, scene.A)
    R_hat = rotation_from_vanishing_points(q_D, q_C, A_hat)
    A_tilde = np.linalg.solve(A_hat, scene.A)
    np.testing.assert_allclose(R_hat, A_tilde @ scene.R @ np.linalg.inv(A_tilde), atol=1e-8)
    H_hat = euclidean_homography(scene.G, A_hat)
    H_n = normalize_by_rotation(H_hat, R_hat)
    np.testing.assert_allclose(H_n, A_tilde @ scene.H @ np.linalg.inv(A_tilde), atol=1e-8)


def test_vanishing_points_of_coplanar_directions_are_rejected():
    A = plane_scene(np.random.default_rng(1)).A
    directions = np.array([[1.0, 0, 0], [0, 1.0, 0], [1.0, 1.0, 0], [0, 0, 1.0]])
    q = project_directions(directions, np.eye(4), A)
    with pytest.raises(ValueError, match="3 collinear points"):
        rotation_from_vanishing_points(q, q, A)
