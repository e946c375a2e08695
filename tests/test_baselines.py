"""IBVS and PBVS baselines: the math against finite differences and synthetic truth, and closed
loops in the diagram on the same pixels and calibration as TBZ."""

import numpy as np
import pytest
from synthetic import plane_scene, random_intrinsics

from tbz_drake.control.baselines import (
    BaselineController,
    ibvs_twist,
    pbvs_twist,
    point_interaction_matrix,
)
from tbz_drake.geometry import pose_error
from tbz_drake.app.run import run
from tbz_drake.scenario import load_scenario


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


@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
def test_ibvs_twist_decreases_the_feature_error(interaction):
    rng = np.random.default_rng(1)
    P = np.c_[rng.uniform(-0.2, 0.2, (4, 2)), rng.uniform(0.6, 1.0, 4)]
    P_d = P + np.array([0.02, -0.01, 0.05])
    m, m_d = project(P), project(P_d)
    v, w = ibvs_twist(m, m_d, P[:, 2], P_d[:, 2], 1.0, interaction)
    rate = point_interaction_matrix(m, P[:, 2]) @ np.r_[v, w]
    e = (m - m_d).ravel()
    assert rate @ e < 0.0  # d|e|^2/dt < 0
    with pytest.raises(ValueError, match="interaction must be one of"):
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


def test_baseline_controllers_are_zero_at_the_goal_and_refuse_bad_arguments():
    rng = np.random.default_rng(3)
    scene = plane_scene(rng, A=random_intrinsics(rng))
    for kind in ("ibvs", "pbvs"):
        ctrl = BaselineController(kind, A_hat=scene.A, R_EC_hat=np.eye(3), Z1_star_hat=1.0)
        w_E, v_E, tick = ctrl.step(scene.p_D, scene.p_D)
        assert tick.status == "ok"
        np.testing.assert_allclose(w_E, 0.0, atol=1e-9)
        np.testing.assert_allclose(v_E, 0.0, atol=1e-9)
        collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]])
        w_E, v_E, tick = ctrl.step(collinear, scene.p_D)
        assert tick.status == "degenerate" and not w_E.any() and not v_E.any()
    with pytest.raises(ValueError, match="kind must be 'ibvs' or 'pbvs'"):
        BaselineController("tbz", A_hat=scene.A, R_EC_hat=np.eye(3), Z1_star_hat=1.0)


@pytest.mark.parametrize("controller", ["ibvs", "pbvs"])
def test_baselines_servo_the_arm_to_the_teach_pose(controller):
    s = load_scenario(text=f"{{mode: tbs, controller: {controller}, duration: 15}}")
    results = run(scenario=s)
    assert results["final"]["converged"], results["final"]["reason"]
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_teach"]))
    assert distance < 1e-3 and np.degrees(angle) < 0.1


def test_the_scenario_refuses_unknown_controllers():
    with pytest.raises(ValueError, match="controller: must be 'tbz', 'ibvs' or 'pbvs'"):
        load_scenario(text="{controller: lqr}")
    with pytest.raises(ValueError, match="ibvs_interaction: must be"):
        load_scenario(text="{ibvs_interaction: both}")


def test_a_large_rotation_about_the_optical_axis_defeats_ibvs_but_not_tbz():
    from tbz_drake.builder import MODELS

    path = MODELS.parent / "diagrams" / "optical_axis_rotation.yaml"
    tbz = run(scenario=load_scenario(path))
    assert tbz["final"]["converged"]
    ibvs = run(scenario=load_scenario(path, text="{controller: ibvs, duration: 4}"))
    assert not ibvs["final"]["converged"]
    assert ibvs["final"]["status"] == "features_lost"
