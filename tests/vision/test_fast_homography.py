"""The fast N-point homography (the tick's path above 4 features): the same estimate as the
general path and as OpenCV, and the general path's decisions left to it on degenerate
input."""

import cv2
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from synthetic import plane_scene

from tbz_drake.control import TbzController
from tbz_drake.vision.homography import estimate_homography, fast_homography


def reprojection_rms(G, p_from, p_to):
    q = np.column_stack([p_from, np.ones(len(p_from))]) @ G.T
    return float(np.sqrt(np.mean(np.sum((q[:, :2] / q[:, 2:3] - p_to) ** 2, axis=1))))


def noisy_scene(seed, n_points, sigma=0.5):
    rng = np.random.default_rng(seed)
    scene = plane_scene(rng, n_points=n_points)
    return (scene, scene.p_D + rng.normal(scale=sigma, size=scene.p_D.shape),
            scene.p_C + rng.normal(scale=sigma, size=scene.p_C.shape))


def compiled_available():
    from tbz_drake.vision._homography_kernel import kernel

    return kernel() is not None


#: Both implementations: the compiled kernel (numba, the ``fast`` extra) and the numpy code.
PATHS = [pytest.param(True, id="compiled", marks=pytest.mark.skipif(
    not compiled_available(), reason="numba is not installed")),
    pytest.param(False, id="numpy")]


@pytest.mark.parametrize("compiled", PATHS)
@pytest.mark.parametrize("n_points", [5, 8, 30, 256])
@pytest.mark.parametrize("seed", range(8))
def test_the_same_estimate_as_the_general_path_and_no_worse_than_opencv(seed, n_points,
                                                                          compiled):
    _, p_D, p_C = noisy_scene(seed, n_points)
    G = fast_homography(p_D, p_C, compiled_kernel=compiled)
    assert G is not None
    G_ref = estimate_homography(p_D, p_C)
    G_cv, _ = cv2.findHomography(p_D, p_C, 0)
    assert reprojection_rms(G, p_D, p_C) <= reprojection_rms(G_cv, p_D, p_C) + 1e-9
    assert reprojection_rms(G, p_D, p_C) <= reprojection_rms(G_ref, p_D, p_C) + 1e-9
    np.testing.assert_allclose(G, G_ref, atol=1e-6)
    assert np.linalg.norm(G) == pytest.approx(1.0) and G[2, 2] >= 0.0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n_points=st.integers(5, 40))
def test_exact_correspondences_give_the_true_homography(seed, n_points):
    scene, _, _ = noisy_scene(seed, n_points, sigma=0.0)
    G = fast_homography(scene.p_D, scene.p_C)
    assert reprojection_rms(G, scene.p_D, scene.p_C) < 1e-7


@pytest.mark.skipif(not compiled_available(), reason="numba is not installed")
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n_points=st.integers(5, 80),
       sigma=st.sampled_from([0.0, 0.3, 2.0]))
@example(seed=1700, n_points=5, sigma=2.0)  # a step that put a point behind the plane
def test_the_compiled_kernel_is_the_numpy_code_compiled(seed, n_points, sigma):
    _, p_D, p_C = noisy_scene(seed, n_points, sigma=sigma)
    compiled = fast_homography(p_D, p_C)
    reference = fast_homography(p_D, p_C, compiled_kernel=False)
    assert (compiled is None) == (reference is None)
    if compiled is not None:
        np.testing.assert_allclose(compiled, reference, atol=1e-10)


@pytest.mark.parametrize("compiled", PATHS)
def test_degenerate_and_non_finite_input_is_left_to_the_general_path(compiled):
    _, p_D, p_C = noisy_scene(5, 12)
    line = np.column_stack([np.linspace(100, 400, 12), np.linspace(50, 300, 12)])
    almost = line.copy()
    almost[0] += [30.0, -40.0]  # all but one on a line: still no homography
    for a, b in ((line, p_C), (p_D, line), (almost, p_C), (p_D[:4], p_C[:4])):
        assert fast_homography(a, b, compiled_kernel=compiled) is None
    bad = p_C.copy()
    bad[2, 1] = np.nan
    assert fast_homography(p_D, bad, compiled_kernel=compiled) is None
    with pytest.raises(ValueError, match=r"rank deficient|collinear"):
        estimate_homography(line, p_C)
    with pytest.raises(ValueError, match="singular"):
        estimate_homography(p_D, line)  # all onto a line: the DLT's solution is singular


def test_the_tick_above_four_features_equals_the_general_path_along_a_run():
    scene, p_D, _ = noisy_scene(7, 24)
    A_hat = scene.A * [[1.03, 0, 1], [0, 0.97, 1], [0, 0, 1]]
    fast = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.6)
    slow = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.6, fast=False)
    rng = np.random.default_rng(1)
    for k in range(15):  # frames drifting from the current view towards the desired one
        p = scene.p_C + (k / 15) * (scene.p_D - scene.p_C) + rng.normal(scale=0.3,
                                                                        size=p_D.shape)
        (w_f, v_f, d_f), (w_s, v_s, d_s) = fast.step(p, p_D), slow.step(p, p_D)
        assert d_f.status == d_s.status == "ok"
        # Both stop their iterations by tolerance, so they agree to about 1e-8.
        np.testing.assert_allclose(w_f, w_s, atol=1e-7)
        np.testing.assert_allclose(v_f, v_s, atol=1e-7)
        np.testing.assert_allclose(d_f.e_v, d_s.e_v, atol=1e-8)
    # Degenerate frames go to the general path, which decides as it does without the fast one.
    line = np.column_stack([np.linspace(100, 400, 24), np.linspace(50, 300, 24)])
    for current, desired in ((line, p_D), (p, line)):
        d_f, d_s = fast.step(current, desired)[2], slow.step(current, desired)[2]
        assert (d_f.status, d_f.message) == (d_s.status, d_s.message)
        assert d_s.status == "degenerate", d_s.message
