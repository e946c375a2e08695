"""Error signals, Jacobians and control laws, eqs. (31)-(61), against ground truth."""

import numpy as np
import pytest
from synthetic import perturbed_intrinsics, random_intrinsics, random_rotation

from tbz_drake.control import (
    L_v,
    L_vw,
    L_w,
    angle_axis,
    beta0,
    camera_twist_from_end_effector_twist,
    rotation_error,
    rotation_law,
    translation_error,
    translation_law,
)
from tbz_drake.geometry import pose, rotation_from_axis_angle, rotation_from_vector


def unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-8, 1e-4, 0.3, 1.5, 3.0, np.pi - 1e-6,
                                   np.pi - 1e-10])
def test_rotation_error_of_true_rotations(theta):
    rng = np.random.default_rng(int(theta * 1e3) % 1000)
    for _ in range(5):
        u = unit(rng.normal(size=3))
        e = rotation_error(rotation_from_axis_angle(u, theta))
        np.testing.assert_allclose(e, u * theta, atol=1e-9 * max(theta, 1e-3))


def test_rotation_error_at_pi_has_the_right_axis_up_to_sign():
    u = unit([0.3, -0.5, 0.8])
    e = rotation_error(rotation_from_axis_angle(u, np.pi))
    assert np.linalg.norm(e) == pytest.approx(np.pi)
    assert abs(abs(unit(e) @ u) - 1.0) < 1e-12


@pytest.mark.parametrize("theta", [1e-6, 0.01, 0.5, 2.0, 3.1, np.pi - 1e-5])
def test_rotation_error_of_similar_matrices_is_eq_39(theta):
    """For R_hat = A_tilde R A_tilde^-1: theta_hat = theta, u_hat parallel to +A_tilde u."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        A = random_intrinsics(rng)
        A_tilde = np.linalg.solve(perturbed_intrinsics(A, rng, focal=0.3, centre=40.0), A)
        u = unit(rng.normal(size=3))
        R_hat = A_tilde @ rotation_from_axis_angle(u, theta) @ np.linalg.inv(A_tilde)
        u_hat, theta_hat = angle_axis(R_hat)
        assert theta_hat == pytest.approx(theta, rel=1e-7, abs=1e-12)
        expected = unit(A_tilde @ u)
        np.testing.assert_allclose(u_hat, expected, atol=1e-6)
        np.testing.assert_allclose(rotation_error(R_hat), theta * expected, atol=1e-6 * theta)


def test_rotation_error_rejects_bad_input():
    with pytest.raises(ValueError, match=r"R_hat must have shape \(3, 3\)"):
        rotation_error(np.eye(2))
    with pytest.raises(ValueError, match="R_hat contains a non-finite value"):
        rotation_error(np.full((3, 3), np.nan))


def central_difference(f, h=1e-6):
    return (f(h) - f(-h)) / (2 * h)


@pytest.mark.parametrize("seed", range(6))
def test_L_w_matches_finite_differences(seed):
    """d(u theta)/dt = -L_w w_C for R_CD with the camera turning at w_C (eq. 35)."""
    rng = np.random.default_rng(seed)
    R_CD = random_rotation(rng, 2.8)
    w_C = rng.normal(size=3)
    # The camera frame rotates by w_C dt about its own axes: R_CD(t) = R(w_C t)^T R_CD.
    deriv = central_difference(lambda h: rotation_error(rotation_from_vector(w_C * h).T @ R_CD))
    np.testing.assert_allclose(deriv, -L_w(rotation_error(R_CD)) @ w_C, atol=1e-6)
    np.testing.assert_allclose(L_w(np.zeros(3)), np.eye(3))


@pytest.mark.parametrize("seed", range(6))
def test_L_v_and_L_vw_match_finite_differences(seed):
    """d[x, y, ln Z]/dt = L_v v_C + L_vw w_C for a static point and a moving camera (eq. 54)."""
    rng = np.random.default_rng(seed)
    p_C = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.3, 1.5)])
    v_C, w_C = rng.normal(size=3), rng.normal(size=3)

    def m_e(h):
        # Camera displaced by (w_C h, v_C h) in its own frame: X_C0C1 = (R(w h), v h).
        R = rotation_from_vector(w_C * h)
        q = R.T @ (p_C - v_C * h)
        return np.array([q[0] / q[2], q[1] / q[2], np.log(q[2])])

    m1 = p_C[:2] / p_C[2]
    np.testing.assert_allclose(central_difference(lambda h: m_e(h)) - L_vw(m1) @ w_C,
                               L_v(m1, p_C[2]) @ v_C, atol=1e-6)
    for w_only in (True, False):
        v = np.zeros(3) if w_only else v_C
        w = w_C if w_only else np.zeros(3)

        def m_e_part(h, v=v, w=w):
            R = rotation_from_vector(w * h)
            q = R.T @ (p_C - v * h)
            return np.array([q[0] / q[2], q[1] / q[2], np.log(q[2])])

        np.testing.assert_allclose(central_difference(m_e_part),
                                   L_v(m1, p_C[2]) @ v + L_vw(m1) @ w, atol=1e-6)


def test_camera_twist_matches_finite_differences_of_poses():
    """Eq. (31): the camera's twist in C from the end-effector's twist in E."""
    rng = np.random.default_rng(3)
    X_EC = pose(random_rotation(rng), rng.normal(size=3) * 0.1)
    X_WE = pose(random_rotation(rng), rng.normal(size=3))
    w_E, v_E = rng.normal(size=3), rng.normal(size=3)

    def X_WC(h):
        X_step = pose(rotation_from_vector(w_E * h), v_E * h)  # first order in h
        return X_WE @ X_step @ X_EC

    w_C, v_C = camera_twist_from_end_effector_twist(w_E, v_E, X_EC)
    R_WC = X_WC(0.0)[:3, :3]
    v_fd = R_WC.T @ central_difference(lambda h: X_WC(h)[:3, 3])
    dR = central_difference(lambda h: X_WC(h)[:3, :3])
    W = R_WC.T @ dR
    np.testing.assert_allclose(v_fd, v_C, atol=1e-6)
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w_C, atol=1e-6)


def test_translation_error_and_laws():
    m1 = np.array([0.1, -0.05, 1.0])
    m1d = np.array([0.02, 0.03, 1.0])
    e_v = translation_error(m1, m1d, 0.8)
    np.testing.assert_allclose(e_v, [0.08, -0.08, -np.log(0.8)])
    np.testing.assert_allclose(translation_error(m1, m1, 1.0), 0.0)
    R_EC = random_rotation(np.random.default_rng(1))
    Z1 = 0.6
    v_E = translation_law(e_v, m1, Z1, R_EC, 1.0, 0.5, 0.5)
    gain = 1.0 + Z1**2 / (1 + 0.1**2 + 0.05**2) + 0.5 * Z1**2 + 0.5 * Z1**2 * (e_v @ e_v)
    np.testing.assert_allclose(v_E, -gain * R_EC @ L_v(m1, Z1).T @ e_v)
    # With exact extrinsics, the law makes d(e_v)/dt = L_v R_CE v_E a descent direction.
    assert e_v @ (L_v(m1, Z1) @ (R_EC.T @ v_E)) < 0
    e_w = np.array([0.1, -0.2, 0.05])
    np.testing.assert_allclose(rotation_law(e_w, R_EC, 2.0), 2.0 * R_EC @ e_w)
    with pytest.raises(ValueError, match="alpha_1 must be positive"):
        translation_error(m1, m1d, 0.0)
    with pytest.raises(ValueError, match="lambda_w must be positive"):
        rotation_law(e_w, R_EC, 0.0)
    with pytest.raises(ValueError, match="Z1_hat must be positive"):
        translation_law(e_v, m1, -1.0, R_EC, 1.0, 0.5, 0.5)


def test_beta0():
    rng = np.random.default_rng(2)
    A = random_intrinsics(rng)
    R_EC = random_rotation(rng)
    assert beta0(A, A, R_EC, R_EC) == pytest.approx(1.0)
    # A 90 deg extrinsic error about z makes sym(R_tilde_r) singular in x and y.
    R_hat = R_EC @ rotation_from_axis_angle([0, 0, 1], np.pi / 2)
    assert beta0(A, A, R_EC, R_hat) == pytest.approx(0.0, abs=1e-12)
    A_hat = np.diag([1.2, 0.9, 1.0]) @ A
    A_hat[:, 2] = A[:, 2]
    P = R_EC.T @ R_EC @ np.linalg.solve(A_hat, A)
    assert beta0(A, A_hat, R_EC, R_EC) == pytest.approx(np.linalg.eigvalsh((P + P.T) / 2)[0])
