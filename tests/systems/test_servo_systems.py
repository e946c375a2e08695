"""The loop's servo systems alone (a context, ``FixValue`` on the inputs, an update, the
outputs against the numpy math): the baseline servo, the precision stage, the adaptive depth,
and the estimator's held normal, which lives in its state."""

import numpy as np
from synthetic import plane_scene, random_intrinsics

from tbz_drake.control.baselines import IbvsLaw, LawController
from tbz_drake.control.depth import (
    DepthParams,
    camera_twist_from_poses,
    caution_factor,
    depth_measurement,
    depth_update,
    initial_estimate,
)
from tbz_drake.control.estimator import FirstNormal, PlanarRotation
from tbz_drake.control.refine import PrecisionStage, RefineParams
from tbz_drake.geometry import pose, rotation_from_vector
from tbz_drake.signals import NO, STATUS, YES
from tbz_drake.systems import (
    BaselineServoController,
    DepthEstimator,
    HomographyEstimator,
    PrecisionStageSystem,
)
from tbz_drake.vision.markers import plane_layout

LAYOUT_T = [[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0], [-0.05, 0.05, 0.0]]


def update(dut, context):
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))


def fix(dut, context, **values):
    for name, value in values.items():
        dut.GetInputPort(name).FixValue(context, np.atleast_1d(np.asarray(value, dtype=float)))


def output(dut, context, name):
    return dut.GetOutputPort(name).Eval(context)


def test_the_baseline_servo_runs_its_law_once_a_frame_and_reports_status():
    rng = np.random.default_rng(0)
    scene = plane_scene(rng, A=random_intrinsics(rng))
    law = LawController(IbvsLaw(Z1_star_hat=0.7), A_hat=scene.A, R_EC_hat=np.eye(3),
                        Z1_star_hat=0.7)
    dut = BaselineServoController(controller=law, num_markers=4)
    context = dut.CreateDefaultContext()
    fix(dut, context, pixels=scene.p_C.ravel(), valid=np.full(4, YES),
        p_star=scene.p_D.ravel(), recorded=NO)
    update(dut, context)
    assert output(dut, context, "status")[0] == STATUS["waiting_for_desired_image"]
    assert not output(dut, context, "w_E").any()
    fix(dut, context, recorded=YES)
    update(dut, context)
    w_E, v_E, tick = law.step(scene.p_C, scene.p_D)
    assert output(dut, context, "status")[0] == STATUS["ok"]
    np.testing.assert_array_equal(output(dut, context, "w_E"), w_E)
    np.testing.assert_array_equal(output(dut, context, "v_E"), v_E)
    np.testing.assert_array_equal(output(dut, context, "e_w"), tick.e_w)
    assert output(dut, context, "features_in_use")[0] == 4
    fix(dut, context, valid=[YES, NO, YES, YES])  # 4 features: one hidden stops the tick
    update(dut, context)
    assert output(dut, context, "status")[0] == STATUS["features_lost"]
    assert not output(dut, context, "v_E").any()


def stage_system():
    A_hat = random_intrinsics(np.random.default_rng(1))
    layout = plane_layout(LAYOUT_T)
    params = RefineParams(switch_px=10.0, release_px=20.0)
    args = dict(A_hat=A_hat, R_EC_hat=np.eye(3), p_EC_hat=[0.06, 0.0, 0.02], layout=layout,
                Z1_star_hat=0.6, params=params)
    return PrecisionStageSystem(num_markers=4, **args), PrecisionStage(**args)


def fix_stage(dut, context, p, p_star, status=STATUS["ok"]):
    fix(dut, context, pixels=p.ravel(), valid=np.full(4, YES), p_star=p_star.ravel(),
        w_tbz=[0.1, 0.2, 0.3], v_tbz=[0.01, 0.02, 0.03], alpha_1=1.0, tbz_status=status)


def test_the_precision_stage_system_switches_with_hysteresis_held_in_its_state():
    dut, stage = stage_system()
    rng = np.random.default_rng(2)
    scene = plane_scene(rng, A=stage.A_hat)
    p = scene.p_C
    context = dut.CreateDefaultContext()
    fix_stage(dut, context, p, p + 30.0 / np.sqrt(2.0))  # far: the paper's twist
    update(dut, context)
    assert output(dut, context, "stage")[0] == 0.0
    np.testing.assert_array_equal(output(dut, context, "w_E"), [0.1, 0.2, 0.3])
    p_star = p + 5.0 / np.sqrt(2.0)
    fix_stage(dut, context, p, p_star)  # near: the image law
    update(dut, context)
    w_E, v_E, tick = stage.step(p, p_star, [0.1, 0.2, 0.3], [0.01, 0.02, 0.03], 1.0,
                                stage="tbz")
    assert tick.stage == "image" and output(dut, context, "stage")[0] == 1.0
    np.testing.assert_array_equal(output(dut, context, "w_E"), w_E)
    np.testing.assert_array_equal(output(dut, context, "v_E"), v_E)
    fix_stage(dut, context, p, p + 15.0 / np.sqrt(2.0))  # inside the band: it stays
    update(dut, context)
    assert output(dut, context, "stage")[0] == 1.0
    # A fresh context starts in the paper's stage: the switch is state, not an attribute.
    fresh = dut.CreateDefaultContext()
    fix_stage(dut, fresh, p, p + 15.0 / np.sqrt(2.0))
    update(dut, fresh)
    assert output(dut, fresh, "stage")[0] == 0.0
    np.testing.assert_array_equal(output(dut, fresh, "w_E"), [0.1, 0.2, 0.3])
    # A frame the laws did not estimate gives no twist and keeps the stage.
    fix_stage(dut, context, p, p_star, status=STATUS["features_lost"])
    update(dut, context)
    assert output(dut, context, "status")[0] == STATUS["features_lost"]
    assert not output(dut, context, "w_E").any() and output(dut, context, "stage")[0] == 1.0


def test_the_depth_estimator_applies_one_update_per_pair_of_ok_frames():
    params = DepthParams()
    X_EC_hat = pose(np.eye(3), [0.06, 0.0, 0.02])
    dut = DepthEstimator(R_EC_hat=np.eye(3), p_EC_hat=[0.06, 0.0, 0.02], Z1_star_hat=1.2,
                         params=params, rate_hz=30.0)
    context = dut.CreateDefaultContext()
    prior = initial_estimate(1.2, params)
    assert output(dut, context, "z1_star_hat")[0] == prior.z1_star_hat
    assert output(dut, context, "caution")[0] == caution_factor(prior, params)
    X_0 = pose(np.eye(3), [0.5, 0.0, 0.4])
    X_1 = X_0 @ pose(rotation_from_vector([0.0, 0.01, 0.0]), [0.004, 0.0, 0.003])
    m0, m1 = np.array([0.05, -0.02, 1.0]), np.array([0.047, -0.021, 1.0])
    fix(dut, context, m1_hat=m0, alpha_1=1.0, status=STATUS["ok"], X_WE=X_0.ravel())
    update(dut, context)  # the first frame only remembers
    assert output(dut, context, "z1_star_hat")[0] == prior.z1_star_hat
    fix(dut, context, m1_hat=m1, alpha_1=0.99, X_WE=X_1.ravel())
    update(dut, context)
    w_C, v_C = camera_twist_from_poses(X_0, X_1, X_EC_hat, 1.0 / 30.0)
    y, phi = depth_measurement(np.r_[m0[:2], 0.0], np.r_[m1[:2], -np.log(0.99)], m0, m1, 1.0,
                               0.99, w_C, v_C, 1.0 / 30.0)
    expected = depth_update(prior, y, phi, params)
    np.testing.assert_allclose(output(dut, context, "z1_star_hat")[0], expected.z1_star_hat,
                               rtol=1e-12)
    # A frame that is not ok leaves the estimate.
    fix(dut, context, status=STATUS["degenerate"])
    before = output(dut, context, "z1_star_hat")[0]
    update(dut, context)
    assert output(dut, context, "z1_star_hat")[0] == before


def test_the_estimators_held_normal_is_state_so_a_fresh_context_starts_again():
    rng = np.random.default_rng(5)
    scene = plane_scene(rng, A=random_intrinsics(rng), max_tilt=0.5)
    dut = HomographyEstimator(num_markers=4, A_hat=scene.A,
                              rotation=PlanarRotation(normal=FirstNormal()))
    context = dut.CreateDefaultContext()
    fix(dut, context, pixels=scene.p_C.ravel(), valid=np.full(4, YES),
        p_star=scene.p_D.ravel(), recorded=YES)
    update(dut, context)
    held = output(dut, context, "normal").copy()
    np.testing.assert_allclose(held, scene.n, atol=1e-6)  # the first frame's decomposition
    # Later frames keep it, whatever they would decompose to.
    other = plane_scene(np.random.default_rng(6), A=scene.A, max_tilt=0.5)
    fix(dut, context, pixels=other.p_C.ravel(), p_star=other.p_D.ravel())
    update(dut, context)
    np.testing.assert_array_equal(output(dut, context, "normal"), held)
    fresh = dut.CreateDefaultContext()
    fix(dut, fresh, pixels=other.p_C.ravel(), valid=np.full(4, YES),
        p_star=other.p_D.ravel(), recorded=YES)
    update(dut, fresh)
    np.testing.assert_allclose(output(dut, fresh, "normal"), other.n, atol=1e-6)
