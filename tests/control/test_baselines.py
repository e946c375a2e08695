"""IBVS, PBVS and HBVS baselines: the math against finite differences and synthetic truth (the
closed loops in the diagram are tests/controllers/test_baseline_controllers.py)."""

import numpy as np
import pytest
from synthetic import plane_scene, random_intrinsics

from tbz_drake.control.baselines import (
    HbvsLaw,
    IbvsLaw,
    LawController,
    PbvsLaw,
    hbvs_errors,
    hbvs_twist,
    ibvs_twist,
    pbvs_twist,
)
from tbz_drake.control.interaction import AtCurrent, AtDesired, AtMean, point_interaction_matrix


def project(P_C):
    return P_C[:, :2] / P_C[:, 2:]


def test_interaction_matrix_matches_finite_differences():
    rng = np.random.default_rng(0)
    P = np.c_[rng.uniform(-0.2, 0.2, (5, 2)), rng.uniform(0.5, 1.5, 5)]
    L = point_interaction_matrix(project(P), P[:, 2])
    twist = rng.normal(size=6) * 0.1
    v, w = twist[:3], twist[3:]
    dt = 1e-7
    # A point fixed in the world, seen from a camera moving with (v, w): dP/dt = -v - w x P.
    P_next = P + dt * (-v - np.cross(w, P))
    numeric = ((project(P_next) - project(P)) / dt).ravel()
    np.testing.assert_allclose(L @ twist, numeric, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("interaction", [AtCurrent(), AtDesired(), AtMean()])
def test_ibvs_twist_decreases_the_feature_error(interaction):
    rng = np.random.default_rng(1)
    P = np.c_[rng.uniform(-0.2, 0.2, (4, 2)), rng.uniform(0.6, 1.0, 4)]
    P_d = P + np.array([0.02, -0.01, 0.05])
    m, m_d = project(P), project(P_d)
    v, w = ibvs_twist(m, m_d, P[:, 2], P_d[:, 2], 1.0, interaction)
    rate = point_interaction_matrix(m, P[:, 2]) @ np.r_[v, w]
    e = (m - m_d).ravel()
    assert rate @ e < 0.0  # d|e|^2/dt < 0
    with pytest.raises(ValueError, match=r"interaction: must be !AtMean \{\}, !AtCurrent "
                                         r"\{\} or !AtDesired \{\}, got 'median'"):
        ibvs_twist(m, m_d, P[:, 2], P_d[:, 2], 1.0, "median")


def test_pbvs_drives_its_translation_estimate_to_zero():
    # A Euclidean homography of a pure translation t with plane n at distance d.
    n, d, t = np.array([0.0, 0.0, 1.0]), 0.8, np.array([0.05, -0.02, 0.1])
    H = np.eye(3) + np.outer(t / d, n)
    m1d = np.array([0.1, 0.05, 1.0])
    v, w, t_hat = pbvs_twist(H, np.eye(3), n, m1d, d / (n @ m1d), 2.0, 1.0)
    np.testing.assert_allclose(t_hat, t, atol=1e-12)
    np.testing.assert_allclose(w, 0.0, atol=1e-12)
    # dt/dt = -v - w x t = -lambda_v t.
    np.testing.assert_allclose(-v - np.cross(w, t_hat), -2.0 * t, atol=1e-12)


def test_baseline_laws_are_zero_at_the_goal_and_refuse_bad_arguments():
    rng = np.random.default_rng(3)
    scene = plane_scene(rng, A=random_intrinsics(rng))
    for law in (IbvsLaw(Z1_star_hat=1.0), PbvsLaw(Z1_star_hat=1.0), HbvsLaw()):
        ctrl = LawController(law, A_hat=scene.A, R_EC_hat=np.eye(3), Z1_star_hat=1.0)
        w_E, v_E, tick = ctrl.step(scene.p_D, scene.p_D)
        assert tick.status == "ok"
        np.testing.assert_allclose(w_E, 0.0, atol=1e-9)
        np.testing.assert_allclose(v_E, 0.0, atol=1e-9)
        collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]])
        w_E, v_E, tick = ctrl.step(collinear, scene.p_D)
        assert tick.status == "degenerate" and not w_E.any() and not v_E.any()
    with pytest.raises(ValueError, match="interaction: must be !AtMean"):
        IbvsLaw(Z1_star_hat=1.0, interaction="median")
    with pytest.raises(ValueError, match="gain must be positive"):
        HbvsLaw(gain=0.0)


def test_a_law_whose_twist_is_undefined_gives_a_degenerate_tick_not_an_error():
    rng = np.random.default_rng(4)
    scene = plane_scene(rng, A=random_intrinsics(rng))

    class Undefined:
        def camera_twist(self, tick):
            raise ValueError("no twist here")

    ctrl = LawController(Undefined(), A_hat=scene.A, R_EC_hat=np.eye(3), Z1_star_hat=1.0)
    w_E, v_E, tick = ctrl.step(scene.p_C, scene.p_D)
    assert tick.status == "degenerate" and tick.message == "no twist here"
    assert not w_E.any() and not v_E.any()
    assert np.linalg.norm(tick.e_w) > 0.0  # the paper's errors of the tick, for comparison


# --- HBVS (Benhimane and Malis 2006) -------------------------------------------------------

def euclidean_homography(R_CD, p_CD, n_D, d):
    """``H = R_CD + p_CD n^T / d``: ``m_C ~ H m_D`` for points on the plane ``n . X_D = d``."""
    return R_CD + np.outer(p_CD, n_D) / d


def test_hbvs_errors_vanish_at_the_identity_at_any_scale_and_under_similarity():
    m1d = np.array([0.1, -0.05, 1.0])
    for scale in (1.0, 2.5, -0.3):
        e_v, e_w = hbvs_errors(scale * np.eye(3), m1d)
        np.testing.assert_allclose(e_v, 0.0, atol=1e-12)
        np.testing.assert_allclose(e_w, 0.0, atol=1e-12)
    # A wrong calibration conjugates H (eq. 25): the goal is still H = I.
    A_tilde = np.array([[1.1, 0.02, 0.03], [0.0, 0.9, -0.02], [0.0, 0.0, 1.0]])
    e_v, e_w = hbvs_errors(A_tilde @ np.eye(3) @ np.linalg.inv(A_tilde), m1d)
    assert np.abs(e_v).max() < 1e-12 and np.abs(e_w).max() < 1e-12
    with pytest.raises(ValueError, match="singular"):
        hbvs_errors(np.zeros((3, 3)), m1d)


def test_hbvs_error_dynamics_match_finite_differences_at_the_goal():
    """At the goal ``de_v/dt = -v / Z*_1 + m*_1 (n . v) / (3 d*) - w x m*_1`` (the middle term
    from the ``det H = 1`` scale) and ``de_w/dt = -2 w - n x v / d*``, for a camera moving with
    ``(v, w)`` in its own frame (docs/design.md section 11)."""
    rng = np.random.default_rng(8)
    n = np.array([0.2, -0.1, 1.0])
    n /= np.linalg.norm(n)
    d = 0.6
    m1d = np.array([0.05, 0.08, 1.0])
    Z1 = d / (n @ m1d)
    for _ in range(5):
        v, w = rng.normal(0, 0.1, 3), rng.normal(0, 0.1, 3)
        h = 1e-7
        # The desired frame seen from the moved camera: R = exp(-[w] h), p = -v h.
        from tbz_drake.geometry import rotation_from_vector

        H = euclidean_homography(rotation_from_vector(-w * h), -v * h, n, d)
        e_v, e_w = hbvs_errors(H, m1d)
        expected = -v / Z1 + m1d * (n @ v) / (3.0 * d) - np.cross(w, m1d)
        np.testing.assert_allclose(e_v / h, expected, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(e_w / h, -2 * w - np.cross(n, v) / d, rtol=1e-5, atol=1e-7)


def test_the_hbvs_law_drives_a_plane_scene_to_its_goal():
    """Its signs: integrating the camera twist from a nearby pose reaches H = I."""
    rng = np.random.default_rng(9)
    scene = plane_scene(rng, motion=0.1, max_rotation=0.2)
    R, p, n, d = scene.R, scene.x_h * scene.d, scene.n, scene.d
    m1d = np.append(np.linalg.solve(scene.A, np.append(scene.p_D[0], 1.0))[:2], 1.0)
    from tbz_drake.geometry import rotation_from_vector

    start = np.linalg.norm(np.concatenate(hbvs_errors(euclidean_homography(R, p, n, d), m1d)))
    dt = 0.01
    for _ in range(3000):
        v, w = hbvs_twist(euclidean_homography(R, p, n, d), m1d, 1.0, 1.0)
        # X_CD under the camera's own twist: dR = -[w] R dt, dp = (-v - w x p) dt.
        p = p + dt * (-v - np.cross(w, p))
        R = rotation_from_vector(-w * dt) @ R
    end = np.linalg.norm(np.concatenate(hbvs_errors(euclidean_homography(R, p, n, d), m1d)))
    assert end < 1e-4 * start
    assert np.linalg.norm(p) < 1e-5 and np.abs(R - np.eye(3)).max() < 1e-5
