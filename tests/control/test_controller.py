"""TbzController: construction, one tick, and the kinematic closed loop with no Drake."""

import numpy as np
import pytest

from tbz_drake.control import (
    FirstNormal,
    PlanarRotation,
    ReestimatedNormal,
    TbzController,
    VanishingPointRotation,
    predicted_rotation_rate,
)
from tbz_drake.control.kinematic import simulate_kinematic
from tbz_drake.geometry import inverse, look_at, pose, pose_error, rotation_from_vector
from tbz_drake.vision.camera import intrinsic_matrix, project_directions, project_points

A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
A_HAT = intrinsic_matrix(868.0 * 1.1, 878.0 * 0.92, 330.0, 260.0, 1.57)
X_EC = pose(rotation_from_vector([0.0, 0.0, 0.05]), [0.05, 0.0, 0.1])
R_EC_HAT = rotation_from_vector([0.04, -0.03, 0.02]) @ X_EC[:3, :3]
P_WM = np.array([[-0.05, -0.05, 0.0], [0.06, -0.05, 0.0], [0.05, 0.05, 0.0], [-0.05, 0.06, 0.0]])
X_WD = look_at([0.02, 0.01, 0.5], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
X_WC0 = X_WD @ pose(rotation_from_vector([0.1, -0.15, 0.2]), [0.05, -0.04, -0.08])
DIRECTIONS = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0]])


def controller(**kwargs):
    kwargs.setdefault("A_hat", A_HAT)
    return TbzController(R_EC_hat=R_EC_HAT, Z1_star_hat=0.4, **kwargs)


def teach_by_showing(ctrl, duration, **kwargs):
    p_star, _ = project_points(P_WM, X_WD, A)
    return simulate_kinematic(ctrl, p_WM=P_WM, A=A, X_EC=X_EC, X_WE0=X_WC0 @ inverse(X_EC),
                              p_star=p_star, duration=duration, X_WD=X_WD, **kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(gains={"lambda": 1.0}), "unknown gain 'lambda'"),
    (dict(gains={"k_n0": -1.0}), r"gains\['k_n0'\] must be positive"),
    (dict(rotation="vanishing_points"), "rotation: must be a PlanarRotation or a "
                                        "VanishingPointRotation, got 'vanishing_points'"),
    (dict(rotation=PlanarRotation(normal="first")), r"rotation.normal: must be "
                                                    r"!PriorNormal \{\}, !FirstNormal"),
    (dict(n_prior=(0.0, 0.0, 0.0)), "n_prior must be non-zero"),
    (dict(rotation=PlanarRotation(normal=ReestimatedNormal(threshold=0.0))),
     "rotation.normal.threshold: must be a positive finite number, got 0.0"),
    (dict(A_hat=np.ones((3, 3))), "A_hat must be upper triangular"),
])
def test_constructor_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        controller(**kwargs)
    with pytest.raises(ValueError, match="R_EC_hat is not a rotation matrix"):
        TbzController(A_hat=A_HAT, R_EC_hat=2 * np.eye(3), Z1_star_hat=0.4)
    with pytest.raises(ValueError, match="Z1_star_hat must be positive"):
        TbzController(A_hat=A_HAT, R_EC_hat=np.eye(3), Z1_star_hat=0.0)


def test_step_at_the_goal_is_zero_and_reports_ok():
    p_star, _ = project_points(P_WM, X_WD, A)
    w_E, v_E, diag = controller().step(p_star, p_star)
    assert diag.status == "ok"
    np.testing.assert_allclose(w_E, 0.0, atol=1e-12)
    np.testing.assert_allclose(v_E, 0.0, atol=1e-12)
    assert diag.alpha_1 == pytest.approx(1.0)
    np.testing.assert_allclose(diag.R_hat_d, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(diag.n, [0.0, 0.0, 1.0])


def test_step_uses_point_1_and_the_laws():
    p_star, _ = project_points(P_WM, X_WD, A)
    p, _ = project_points(P_WM, X_WC0, A)
    ctrl = controller(gains={"lambda_w": 2.0})
    w_E, _v_E, diag = ctrl.step(p, p_star)
    np.testing.assert_allclose(w_E, 2.0 * R_EC_HAT @ diag.e_w)
    m1 = np.linalg.solve(A_HAT, [*p[0], 1.0])
    m1d = np.linalg.solve(A_HAT, [*p_star[0], 1.0])
    np.testing.assert_allclose(diag.e_v[:2], (m1 - m1d)[:2])
    assert diag.e_v[2] == pytest.approx(-np.log(diag.alpha_1))


def test_step_rejects_bad_pixels_and_flags_degenerate_ones():
    ctrl = controller()
    good = project_points(P_WM, X_WD, A)[0]
    with pytest.raises(ValueError, match="p and p_star must have the same shape"):
        ctrl.step(good[:3], good)
    with pytest.raises(ValueError, match="p contains a non-finite value"):
        ctrl.step(np.full((4, 2), np.nan), good)
    with pytest.raises(ValueError, match="the vanishing-point rotation needs q and q_star"):
        controller(rotation=VanishingPointRotation()).step(good, good)
    collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]])
    w_E, v_E, diag = ctrl.step(collinear, good)
    assert diag.status == "degenerate" and "collinear" in diag.message
    assert not w_E.any() and not v_E.any()


@pytest.fixture(scope="module")
def tbs_run():
    return teach_by_showing(controller(), duration=20.0)


def test_teach_by_showing_converges_despite_calibration_error(tbs_run):
    distance, angle = pose_error(tbs_run.X_WC[-1], X_WD)
    assert distance < 1e-4
    assert np.degrees(angle) < 0.01
    assert all(s == "ok" for s in tbs_run.status)


def test_errors_decay_at_least_at_the_rate_of_property_1(tbs_run):
    """|e(t)| <= |e(0)| exp(-lambda_w mu beta0 t), eq. (45), with the smallest mu (eq. 40)."""
    rate = predicted_rotation_rate(A, A_HAT, X_EC[:3, :3], R_EC_HAT, 1.0)
    assert rate > 0.5
    envelope = np.exp(-rate * tbs_run.t)
    e_w = np.linalg.norm(tbs_run.e_w_true, axis=1)
    e_v = np.linalg.norm(tbs_run.e_v, axis=1)
    assert np.all(e_w <= e_w[0] * envelope * (1 + 1e-9))
    assert np.all(e_v <= e_v[0] * envelope * (1 + 1e-9))
    slope_w = np.polyfit(tbs_run.t, np.log(e_w), 1)[0]
    assert slope_w < -rate


def test_rotation_error_does_not_chatter_near_convergence(tbs_run):
    """Once small, |e_w_hat| keeps falling tick after tick at a steady log rate."""
    e = np.linalg.norm(tbs_run.e_w, axis=1)
    tail = e[(e < 1e-3) & (e > 1e-9)]
    assert len(tail) > 500
    ratios = tail[1:] / tail[:-1]
    assert np.all(ratios < 1.0)
    assert np.std(np.log(ratios)) < 0.1 * abs(np.mean(np.log(ratios)))


def test_vanishing_point_mode_converges_in_teach_by_showing():
    q_star = project_directions(DIRECTIONS, X_WD, A)
    run = teach_by_showing(controller(rotation=VanishingPointRotation()), duration=20.0,
                           directions_W=DIRECTIONS, q_star=q_star)
    distance, angle = pose_error(run.X_WC[-1], X_WD)
    assert distance < 1e-4 and np.degrees(angle) < 0.01


@pytest.mark.parametrize("policy", [FirstNormal(), ReestimatedNormal()])
def test_other_normal_policies_converge(policy):
    run = teach_by_showing(controller(rotation=PlanarRotation(normal=policy)), duration=20.0)
    distance, angle = pose_error(run.X_WC[-1], X_WD)
    assert distance < 1e-4 and np.degrees(angle) < 0.01
