"""Homography estimation against synthetic ground truth, eq. (18); the decomposition is
tests/vision/test_decomposition.py."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import plane_scene, same_up_to_scale

from tbz_drake.vision.decomposition import (
    depth_ratios,
    euclidean_homography,
    normal_constrained_rotation,
    normalize_by_rotation,
    normalize_homography,
)
from tbz_drake.vision.homography import estimate_homography


@pytest.mark.parametrize("n_points", [4, 5, 12])
@pytest.mark.parametrize("seed", range(10))
def test_exact_data_recovers_G(seed, n_points):
    scene = plane_scene(np.random.default_rng(seed), n_points=n_points)
    G = estimate_homography(scene.p_D, scene.p_C)
    assert same_up_to_scale(G, scene.G) < 1e-9
    assert np.linalg.norm(G) == pytest.approx(1.0) and G[2, 2] >= 0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_property_G_is_invariant_to_point_order(seed):
    scene = plane_scene(np.random.default_rng(seed), n_points=6)
    order = np.random.default_rng(seed + 1).permutation(6)
    G1 = estimate_homography(scene.p_D, scene.p_C)
    G2 = estimate_homography(scene.p_D[order], scene.p_C[order])
    assert same_up_to_scale(G1, G2) < 1e-9



GOOD = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 80.0], [0.0, 90.0]])


@pytest.mark.parametrize("p_from, p_to, match", [
    (GOOD[:3], GOOD[:3], "p_from needs at least 4 points, got 3"),
    (GOOD, GOOD[:3], "p_to needs at least 4 points"),
    (GOOD, np.vstack([GOOD, GOOD[:1] + 5]), "must have the same shape"),
    (np.zeros((4, 4)), GOOD, r"shape \(N, 2\) or \(N, 3\)"),
    ([[0, 0], [1, 1], [2, 2], [0, 5]], GOOD, r"p_from has 3 collinear points \(rows \[0, 1, 2\]\)"),
    (GOOD, [[0, 0], [1, 0], [5, 7], [1, 0]], r"p_to has duplicate points \(rows 1 and 3\)"),
    (GOOD, [[0, 0], [10, 0], [5, np.nan], [1, 8]], "p_to contains a non-finite value"),
    ([[0, 0], [1, 1], [2, 2], [3, 3], [4, 4]], np.vstack([GOOD, [50, 50]]),
     "rank deficient"),
    ("abc", GOOD, "p_from must be numeric"),
])
def test_estimate_rejects_degenerate_input(p_from, p_to, match):
    with pytest.raises(ValueError, match=match):
        estimate_homography(p_from, p_to)


def test_other_bad_inputs():
    with pytest.raises(ValueError, match=r"G must have shape \(3, 3\)"):
        euclidean_homography(np.eye(4), np.eye(3))
    with pytest.raises(ValueError, match="H is rank deficient"):
        normalize_homography(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="n must be a non-zero normal"):
        normal_constrained_rotation(np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="a point maps behind the camera"):
        depth_ratios(np.diag([1.0, 1.0, -1.0]), np.array([[0.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="conditioning must be one of"):
        estimate_homography(GOOD, GOOD, conditioning="none")
    at_infinity = np.column_stack([GOOD / 100.0, [1.0, 1.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="p_from has a point at infinity"):
        estimate_homography(at_infinity, at_infinity)
    G = estimate_homography(at_infinity, at_infinity, conditioning="unit_rows")
    assert same_up_to_scale(G, np.eye(3)) < 1e-12
    with pytest.raises(ValueError, match="zero repeated eigenvalue"):
        normalize_by_rotation(np.zeros((3, 3)), np.eye(3))
