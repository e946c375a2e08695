"""The homography estimator and decomposition against OpenCV, used only as a test oracle."""

import cv2
import numpy as np
import pytest
from synthetic import plane_scene

from tbz_drake.vision.decomposition import decompose_homography
from tbz_drake.vision.homography import estimate_homography


def reprojection_rms(G, p_from, p_to):
    q = np.column_stack([p_from, np.ones(len(p_from))]) @ G.T
    return float(np.sqrt(np.mean(np.sum((q[:, :2] / q[:, 2:3] - p_to) ** 2, axis=1))))


@pytest.mark.parametrize("n_points", [4, 8, 30])
@pytest.mark.parametrize("seed", range(8))
def test_reprojection_no_worse_than_find_homography(seed, n_points):
    rng = np.random.default_rng(seed)
    scene = plane_scene(rng, n_points=n_points)
    p_D = scene.p_D + rng.normal(scale=0.5, size=scene.p_D.shape)
    p_C = scene.p_C + rng.normal(scale=0.5, size=scene.p_C.shape)
    G_cv, _ = cv2.findHomography(p_D, p_C, 0)
    G = estimate_homography(p_D, p_C)
    ours, theirs = reprojection_rms(G, p_D, p_C), reprojection_rms(G_cv, p_D, p_C)
    assert ours <= theirs + 1e-9


@pytest.mark.parametrize("seed", range(12))
def test_solution_sets_agree_with_decompose_homography_mat(seed):
    scene = plane_scene(np.random.default_rng(50 + seed))
    G = estimate_homography(scene.p_D, scene.p_C)
    count, rotations, translations, normals = cv2.decomposeHomographyMat(G, scene.A)
    ours = decompose_homography(np.linalg.solve(scene.A, G @ scene.A))
    theirs = [(np.asarray(R), np.asarray(t).ravel(), np.asarray(n).ravel())
              for R, t, n in zip(rotations, translations, normals, strict=False)]
    assert count == len(ours) == 4

    def match(a, b):
        return (np.allclose(a[0], b[0], atol=1e-6) and np.allclose(a[1], b[1], atol=1e-6)
                and np.allclose(a[2], b[2], atol=1e-6))

    for sol in ours:
        assert sum(match(tuple(sol), t) for t in theirs) == 1
    for t in theirs:
        assert sum(match(tuple(sol), t) for sol in ours) == 1
