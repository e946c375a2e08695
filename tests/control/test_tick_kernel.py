"""The scalar 4-point kernel agrees with the numpy math layer it mirrors."""

import numpy as np
import pytest
from synthetic import perturbed_intrinsics, plane_scene, random_rotation

from tbz_drake.control import (
    FirstNormal,
    PlanarRotation,
    PriorNormal,
    ReestimatedNormal,
    TbzController,
    _tick,
    rotation_error,
)
from tbz_drake.vision.decomposition import (
    normal_constrained_rotation,
    normalize_homography,
    normalize_in_plane,
)
from tbz_drake.vision.homography import estimate_homography


def homogeneous(p):
    return np.column_stack([p, np.ones(len(p))]).tolist()


@pytest.mark.parametrize("seed", range(20))
def test_four_point_homography_equals_the_dlt(seed):
    scene = plane_scene(np.random.default_rng(seed))
    H = np.array(_tick.four_point_homography(homogeneous(scene.p_D), homogeneous(scene.p_C)))
    G = estimate_homography(scene.p_D, scene.p_C)
    H /= np.linalg.norm(H) * np.sign(H[2, 2])
    np.testing.assert_allclose(H, G, atol=1e-11)


@pytest.mark.parametrize("seed", range(20))
def test_normalize_and_rotation_equal_numpy(seed):
    rng = np.random.default_rng(seed)
    scale = [1.0, 1e-3, 1e4][seed % 3]
    H = (random_rotation(rng) + np.outer(rng.normal(size=3), rng.normal(size=3))
         * [0.0, 1e-9, 0.3, 1.0][seed % 4]) * scale * (-1) ** seed
    np.testing.assert_allclose(_tick.normalize(H.tolist()), normalize_homography(H), atol=1e-9)
    H_n = normalize_homography(H)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    R, scale = _tick.normal_constrained_rotation(H_n.tolist(), n.tolist(),
                                                 _tick.plane_basis(n.tolist()))
    np.testing.assert_allclose(R, normal_constrained_rotation(H_n, n), atol=1e-9)
    np.testing.assert_allclose(H_n / scale, normalize_in_plane(H_n, n), atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-3, 1.0, 3.0, np.pi - 1e-2])
def test_rotation_log_equals_rotation_error(angle):
    rng = np.random.default_rng(int(angle * 100))
    axis = rng.normal(size=3)
    from tbz_drake.geometry import rotation_from_axis_angle

    R = rotation_from_axis_angle(axis, angle)
    np.testing.assert_allclose(_tick.rotation_log(R.tolist()), rotation_error(R), atol=1e-12)
    assert _tick.rotation_log(rotation_from_axis_angle(axis, np.pi - 1e-5).tolist()) is None


def controllers(rng, A, **kwargs):
    A_hat = perturbed_intrinsics(A, rng)
    R_EC_hat = random_rotation(rng)
    return [TbzController(A_hat=A_hat, R_EC_hat=R_EC_hat, Z1_star_hat=0.5, fast=fast, **kwargs)
            for fast in (True, False)]


@pytest.mark.parametrize("policy", [PriorNormal(), FirstNormal(), ReestimatedNormal()])
@pytest.mark.parametrize("seed", range(8))
def test_controller_kernel_equals_numpy_path(seed, policy):
    rng = np.random.default_rng(seed)
    scene = plane_scene(rng)
    fast, slow = controllers(rng, scene.A, rotation=PlanarRotation(normal=policy))
    held_fast = held_slow = None
    for _ in range(3):  # several ticks, so held normals are exercised
        out_fast = fast.step(scene.p_C, scene.p_D, n_held=held_fast)
        out_slow = slow.step(scene.p_C, scene.p_D, n_held=held_slow)
        held_fast, held_slow = out_fast[2].n, out_slow[2].n
        for a, b in zip(out_fast[:2], out_slow[:2], strict=False):
            np.testing.assert_allclose(a, b, atol=1e-9)
        d_fast, d_slow = out_fast[2], out_slow[2]
        for name in ("e_w", "e_v", "alpha_1", "R_hat_d", "n", "G"):
            np.testing.assert_allclose(getattr(d_fast, name), getattr(d_slow, name), atol=1e-9,
                                       err_msg=name)
        assert d_fast.status == d_slow.status == "ok"


def test_near_degenerate_points_take_the_numpy_path_and_its_message():
    rng = np.random.default_rng(0)
    scene = plane_scene(rng)
    fast, _ = controllers(rng, scene.A)
    p = scene.p_C.copy()
    p[2] = p[0] + 1e-9 * (p[1] - p[0])  # rows 0, 1, 2 collinear
    w_E, v_E, diag = fast.step(p, scene.p_D)
    assert diag.status == "degenerate" and "collinear" in diag.message
    assert not w_E.any() and not v_E.any()
    with pytest.raises(ValueError, match="p contains a non-finite value"):
        fast.step(np.full((4, 2), np.inf), scene.p_D)


@pytest.mark.parametrize("seed", range(4))
def test_estimate_is_the_estimation_half_of_step(seed):
    rng = np.random.default_rng(seed)
    scene = plane_scene(rng)
    for ctrl in controllers(rng, scene.A):
        est = ctrl.estimator.estimate(scene.p_C, scene.p_D)
        _, _, diag = ctrl.step(scene.p_C, scene.p_D)
        assert est.status == diag.status == "ok"
        for name in ("R_hat_d", "alpha_1", "n", "G"):
            np.testing.assert_allclose(getattr(est, name), getattr(diag, name), atol=1e-12)
        np.testing.assert_allclose(est.m1, np.linalg.solve(ctrl.A_hat, [*scene.p_C[0], 1.0]))
        np.testing.assert_allclose(est.m1d, np.linalg.solve(ctrl.A_hat, [*scene.p_D[0], 1.0]))
    collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]])
    est = ctrl.estimator.estimate(collinear, scene.p_D)
    assert est.status == "degenerate" and "collinear" in est.message
