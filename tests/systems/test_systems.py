"""Each LeafSystem in isolation: fix its inputs, evaluate its outputs, compare with the math."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from tbz_drake.control import TbzController, rotation_error, rotation_law, translation_law
from tbz_drake.control.estimator import TbzEstimator, VanishingPointRotation
from tbz_drake.control.joints import damped_least_squares
from tbz_drake.geometry import look_at, pose, rotation_from_vector
from tbz_drake.kinematics import IIWA_FLANGE, iiwa_like
from tbz_drake.scene import VP_DIRECTIONS, body_poses_at
from tbz_drake.signals import NO, STATUS, YES
from tbz_drake.systems import (
    DesiredImageRecorder,
    EndEffectorTwistToJointVelocity,
    HomographyEstimator,
    IdealPointCamera,
    JointVelocityIntegrator,
    RotationController,
    TranslationController,
    ZoomSchedule,
)
from tbz_drake.vision.camera import intrinsic_matrix, project_points
from tbz_drake.vision.faults import Collinear, Hidden

A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
A_STAR = intrinsic_matrix(1596.0, 1597.0, 302.0, 272.0, 1.53)
A_F = intrinsic_matrix(571.0, 571.0, 302.0, 272.0, 1.53)
P_BM = np.array([[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0], [-0.05, 0.05, 0.0]])


def discrete_update(dut, context):
    state = dut.EvalUniquePeriodicDiscreteUpdate(context)
    context.SetDiscreteState(state)


def test_ideal_camera_projects_with_the_zoom_schedule():
    X_WB = RigidTransform([0.6, 0.0, 0.0])
    X_WC = look_at([0.6, 0.0, 1.2], [0.6, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    schedule = ZoomSchedule(A_F, A_STAR, 0.0, 1.0)
    dut = IdealPointCamera(marker_body=1, p_BM=P_BM, schedule=schedule, X_PC=X_WC)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("body_poses").FixValue(context, AbstractValue.Make([RigidTransform(), X_WB]))
    for t, A_t in ((0.0, A_F), (0.5, (A_F + A_STAR) / 2), (2.0, A_STAR)):
        context.SetTime(t)
        discrete_update(dut, context)
        expected, _ = project_points(P_BM + np.array([0.6, 0.0, 0.0]), X_WC, A_t)
        np.testing.assert_allclose(dut.GetOutputPort("pixels").Eval(context), expected.ravel(),
                                   atol=1e-9)
        np.testing.assert_allclose(dut.GetOutputPort("intrinsics").Eval(context), A_t.ravel())
        assert np.all(dut.GetOutputPort("valid").Eval(context) == 1.0)


def test_ideal_camera_holds_its_last_frame_once_the_desired_image_is_recorded():
    X_WC = look_at([0.6, 0.0, 1.2], [0.6, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    dut = IdealPointCamera(marker_body=1, p_BM=P_BM, schedule=ZoomSchedule(A_F, A_STAR, 0.0, 1.0),
                           X_PC=X_WC)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("body_poses").FixValue(context, AbstractValue.Make(
        [RigidTransform(), RigidTransform([0.6, 0.0, 0.0])]))
    dut.GetInputPort("recorded").FixValue(context, [NO])
    context.SetTime(0.5)
    discrete_update(dut, context)
    held = dut.GetOutputPort("pixels").Eval(context).copy()
    dut.GetInputPort("recorded").FixValue(context, [YES])
    context.SetTime(2.0)  # zoomed further, but the image is held: the camera stops
    discrete_update(dut, context)
    np.testing.assert_array_equal(dut.GetOutputPort("pixels").Eval(context), held)
    np.testing.assert_allclose(dut.GetOutputPort("intrinsics").Eval(context),
                               ((A_F + A_STAR) / 2).ravel())


def test_ideal_camera_flags_markers_outside_or_behind_and_adds_repeatable_noise():
    X_WC = look_at([0.0, 0.0, 0.3], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    p_BM = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.01, 0.01, 0.0]])
    dut = IdealPointCamera(marker_body=0, p_BM=p_BM, schedule=ZoomSchedule(A, A), X_PC=X_WC,
                           noise_px=0.5, seed=3)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("body_poses").FixValue(context, AbstractValue.Make([RigidTransform()]))
    discrete_update(dut, context)
    np.testing.assert_array_equal(dut.GetOutputPort("valid").Eval(context), [1, 0, 0, 1])
    first = dut.GetOutputPort("pixels").Eval(context).copy()
    clean, _ = project_points(p_BM[[0, 3]], X_WC, A)
    noise = first.reshape(-1, 2)[[0, 3]] - clean
    assert 0.0 < np.abs(noise).max() < 3.0
    discrete_update(dut, context)  # same frame time, same noise
    np.testing.assert_array_equal(dut.GetOutputPort("pixels").Eval(context), first)
    rounded = IdealPointCamera(marker_body=0, p_BM=p_BM, schedule=ZoomSchedule(A, A), X_PC=X_WC,
                               quantize=True)
    context = rounded.CreateDefaultContext()
    rounded.GetInputPort("body_poses").FixValue(context, AbstractValue.Make([RigidTransform()]))
    discrete_update(rounded, context)
    pixels = rounded.GetOutputPort("pixels").Eval(context).reshape(-1, 2)
    np.testing.assert_array_equal(pixels[[0, 3]], np.round(clean))


def test_ideal_camera_on_a_moving_body_sees_what_project_points_gives_and_applies_faults():
    # The camera on body 1 at X_PC, the markers on body 2: X_WC = X_WP X_PC, X_WB from the poses.
    X_PC = pose(rotation_from_vector([0.05, -0.04, 0.05]), [0.01, 0.02, 0.05])
    X_WP = look_at([0.1, -0.05, 0.5], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    X_WB = pose(rotation_from_vector([0.0, 0.0, 0.3]), [0.02, 0.01, 0.0])
    poses = [RigidTransform(), RigidTransform(X_WP), RigidTransform(X_WB)]
    p_W = (X_WB[:3, :3] @ P_BM.T).T + X_WB[:3, 3]
    expected, _ = project_points(p_W, X_WP @ X_PC, A)
    for faults, hidden in (((), []), (((1, 0.0, 1.0, Hidden()),), [1])):
        dut = IdealPointCamera(marker_body=2, p_BM=P_BM, schedule=ZoomSchedule(A, A),
                               X_PC=X_PC, parent_body=1, faults=faults)
        context = dut.CreateDefaultContext()
        dut.GetInputPort("body_poses").FixValue(context, AbstractValue.Make(poses))
        discrete_update(dut, context)
        np.testing.assert_allclose(dut.GetOutputPort("pixels").Eval(context).reshape(-1, 2),
                                   expected, rtol=0, atol=1e-9)
        valid = np.ones(4)
        valid[hidden] = 0.0
        np.testing.assert_array_equal(dut.GetOutputPort("valid").Eval(context), valid)
        pixels, flags, A_out = dut.project(poses, 0.0)  # the public form, as arrays
        np.testing.assert_allclose(pixels, expected, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(flags, valid)
        np.testing.assert_array_equal(A_out, A)
    dut = IdealPointCamera(marker_body=2, p_BM=P_BM, schedule=ZoomSchedule(A, A), X_PC=X_PC,
                           parent_body=1, faults=((0, 0.0, 1.0, Collinear()),))
    pixels, _, _ = dut.project(poses, 0.5)
    np.testing.assert_allclose(pixels[0], 0.5 * (expected[1] + expected[2]), rtol=0, atol=1e-9)


def test_desired_image_recorder_holds_the_first_valid_frame_after_record_time():
    dut = DesiredImageRecorder(num_markers=4, record_time=1.0)
    context = dut.CreateDefaultContext()
    pixels = dut.GetInputPort("pixels")
    valid = dut.GetInputPort("valid")
    pixels.FixValue(context, np.arange(8.0))
    valid.FixValue(context, np.ones(4))
    context.SetTime(0.5)
    discrete_update(dut, context)
    assert dut.GetOutputPort("recorded").Eval(context)[0] == 0.0
    context.SetTime(1.0)
    valid.FixValue(context, [1.0, 0.0, 1.0, 1.0])
    discrete_update(dut, context)
    assert dut.GetOutputPort("recorded").Eval(context)[0] == 0.0
    valid.FixValue(context, np.ones(4))
    discrete_update(dut, context)
    np.testing.assert_array_equal(dut.GetOutputPort("p_star").Eval(context), np.arange(8.0))
    pixels.FixValue(context, np.ones(8))
    discrete_update(dut, context)
    np.testing.assert_array_equal(dut.GetOutputPort("p_star").Eval(context), np.arange(8.0))


def test_desired_image_recorder_averages_its_frames_and_records_their_spread():
    dut = DesiredImageRecorder(num_markers=4, frames=3)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("valid").FixValue(context, np.ones(4))
    frames = [np.arange(8.0), np.arange(8.0) + 1.0, np.arange(8.0) + 5.0]
    for k, frame in enumerate(frames):
        assert dut.GetOutputPort("recorded").Eval(context)[0] == 0.0, k
        dut.GetInputPort("pixels").FixValue(context, frame)
        discrete_update(dut, context)
    assert dut.GetOutputPort("recorded").Eval(context)[0] == 1.0
    np.testing.assert_allclose(dut.GetOutputPort("p_star").Eval(context), np.mean(frames, axis=0))
    np.testing.assert_allclose(dut.GetOutputPort("p_star_spread").Eval(context),
                               np.std(frames, axis=0))
    with pytest.raises(ValueError, match="frames: must be at least 1"):
        DesiredImageRecorder(num_markers=4, frames=0)


def scene_pixels():
    X_WD = look_at([0.02, 0.01, 0.5], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    X_WC = X_WD @ pose(rotation_from_vector([0.1, -0.1, 0.2]), [0.03, -0.02, -0.05])
    return project_points(P_BM, X_WC, A)[0], project_points(P_BM, X_WD, A)[0]


def test_homography_estimator_matches_the_controller_and_reports_status():
    A_hat = intrinsic_matrix(900.0, 850.0, 335.0, 255.0, 1.55)
    dut = HomographyEstimator(num_markers=4, A_hat=A_hat)
    context = dut.CreateDefaultContext()
    p, p_star = scene_pixels()
    dut.GetInputPort("pixels").FixValue(context, p.ravel())
    dut.GetInputPort("valid").FixValue(context, np.ones(4))
    dut.GetInputPort("p_star").FixValue(context, p_star.ravel())
    dut.GetInputPort("recorded").FixValue(context, [0.0])
    discrete_update(dut, context)
    assert dut.GetOutputPort("status").Eval(context)[0] == STATUS["waiting_for_desired_image"]
    dut.GetInputPort("recorded").FixValue(context, [1.0])
    discrete_update(dut, context)
    assert dut.GetOutputPort("status").Eval(context)[0] == STATUS["ok"]
    _, _, diag = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=1.0).step(p, p_star)
    np.testing.assert_allclose(dut.GetOutputPort("R_hat_d").Eval(context), diag.R_hat_d.ravel())
    np.testing.assert_allclose(dut.GetOutputPort("alpha_1").Eval(context), [diag.alpha_1])
    np.testing.assert_allclose(dut.GetOutputPort("G").Eval(context), diag.G.ravel())
    np.testing.assert_allclose(dut.GetOutputPort("normal").Eval(context), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(dut.GetOutputPort("m1_hat").Eval(context),
                               np.linalg.solve(A_hat, [*p[0], 1.0]))
    np.testing.assert_allclose(dut.GetOutputPort("m1d_hat").Eval(context),
                               np.linalg.solve(A_hat, [*p_star[0], 1.0]))
    dut.GetInputPort("valid").FixValue(context, [1.0, 1.0, 0.0, 1.0])
    discrete_update(dut, context)
    assert dut.GetOutputPort("status").Eval(context)[0] == STATUS["features_lost"]
    np.testing.assert_allclose(dut.GetOutputPort("R_hat_d").Eval(context), diag.R_hat_d.ravel())
    dut.GetInputPort("valid").FixValue(context, np.ones(4))
    collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]])
    dut.GetInputPort("pixels").FixValue(context, collinear.ravel())
    discrete_update(dut, context)
    assert dut.GetOutputPort("status").Eval(context)[0] == STATUS["degenerate"]


def test_rotation_and_translation_controllers_are_eqs_42_and_60():
    R_EC_hat = rotation_from_vector([0.05, 0.0, 0.0])
    R_hat = rotation_from_vector([0.1, -0.2, 0.3])
    rot = RotationController(R_EC_hat=R_EC_hat, lambda_w=2.0)
    ctx = rot.CreateDefaultContext()
    rot.GetInputPort("R_hat_d").FixValue(ctx, R_hat.ravel())
    rot.GetInputPort("status").FixValue(ctx, [0.0])
    np.testing.assert_array_equal(rot.GetOutputPort("w_E").Eval(ctx), np.zeros(3))  # held
    discrete_update(rot, ctx)
    np.testing.assert_allclose(rot.GetOutputPort("e_w").Eval(ctx), rotation_error(R_hat))
    np.testing.assert_allclose(rot.GetOutputPort("w_E").Eval(ctx),
                               rotation_law(rotation_error(R_hat), R_EC_hat, 2.0))
    rot.GetInputPort("status").FixValue(ctx, [STATUS["features_lost"]])
    discrete_update(rot, ctx)
    np.testing.assert_array_equal(rot.GetOutputPort("w_E").Eval(ctx), np.zeros(3))

    A_hat = intrinsic_matrix(900.0, 850.0, 335.0, 255.0, 1.55)
    gains = {"k_n0": 1.0, "k_n1": 0.5, "k_n2": 0.5}
    tra = TranslationController(R_EC_hat=R_EC_hat, Z1_star_hat=0.6, gains=gains)
    ctx = tra.CreateDefaultContext()
    p, p_star = scene_pixels()
    m1 = np.linalg.solve(A_hat, [*p[0], 1.0])
    m1d = np.linalg.solve(A_hat, [*p_star[0], 1.0])
    tra.GetInputPort("m1_hat").FixValue(ctx, m1)
    tra.GetInputPort("m1d_hat").FixValue(ctx, m1d)
    tra.GetInputPort("alpha_1").FixValue(ctx, [0.9])
    tra.GetInputPort("status").FixValue(ctx, [0.0])
    discrete_update(tra, ctx)
    e_v = np.array([m1[0] - m1d[0], m1[1] - m1d[1], -np.log(0.9)])
    np.testing.assert_allclose(tra.GetOutputPort("e_v").Eval(ctx), e_v)
    np.testing.assert_allclose(tra.GetOutputPort("v_E").Eval(ctx),
                               translation_law(e_v, m1, 0.6 / 0.9, R_EC_hat, 1.0, 0.5, 0.5))
    tra.GetInputPort("status").FixValue(ctx, [STATUS["degenerate"]])
    discrete_update(tra, ctx)
    np.testing.assert_array_equal(tra.GetOutputPort("v_E").Eval(ctx), np.zeros(3))


@pytest.fixture(scope="module")
def control_plant():
    return iiwa_like().plant


def test_twist_to_joint_velocity_is_damped_least_squares_within_limits(control_plant):
    plant = control_plant
    dut = EndEffectorTwistToJointVelocity(plant=plant, frame_E=plant.GetFrameByName(IIWA_FLANGE),
                                          null_gain=0.0)  # the null-space task: test_refine.py
    context = dut.CreateDefaultContext()
    q = np.array([0.1, 0.4, -0.3, -1.1, 0.1, 1.6, 1.4])
    w_E, v_E = np.array([0.01, -0.02, 0.03]), np.array([0.02, 0.0, -0.01])
    dut.GetInputPort("w_E").FixValue(context, w_E)
    dut.GetInputPort("v_E").FixValue(context, v_E)
    dut.GetInputPort("state").FixValue(context, np.concatenate([q, np.zeros(7)]))
    qdot = dut.GetOutputPort("qdot").Eval(context)
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    from pydrake.multibody.tree import JacobianWrtVariable

    E = plant.GetFrameByName(IIWA_FLANGE)
    J = plant.CalcJacobianSpatialVelocity(plant_context, JacobianWrtVariable.kV, E, np.zeros(3),
                                          plant.world_frame(), E)
    np.testing.assert_allclose(qdot, damped_least_squares(J, np.concatenate([w_E, v_E]), 0.02))
    np.testing.assert_allclose(J @ qdot, np.concatenate([w_E, v_E]), atol=2e-3)
    # X_WE is E's pose at the measured q (the adaptive depth's motion measurement).
    X_WE = dut.GetOutputPort("X_WE").Eval(context).reshape(4, 4)
    np.testing.assert_allclose(X_WE, plant.CalcRelativeTransform(
        plant_context, plant.world_frame(), E).GetAsMatrix4(), atol=1e-12)
    # A huge twist is saturated and the result obeys the speed limits.
    dut.GetInputPort("v_E").FixValue(context, [50.0, 0.0, 0.0])
    qdot = dut.GetOutputPort("qdot").Eval(context)
    assert np.all(np.abs(qdot) <= plant.GetVelocityUpperLimits() + 1e-12)
    # At the upper limit of joint 4, it does not move further up.
    q_limit = q.copy()
    q_limit[3] = plant.GetPositionUpperLimits()[3]
    for sign in (1.0, -1.0):
        dut.GetInputPort("state").FixValue(context, np.concatenate([q_limit, np.zeros(7)]))
        dut.GetInputPort("v_E").FixValue(context, [0.0, 0.0, 0.0])
        dut.GetInputPort("w_E").FixValue(context, sign * np.array([0.0, 0.3, 0.0]))
        assert dut.GetOutputPort("qdot").Eval(context)[3] <= 0.0


def test_joint_velocity_integrator_integrates_and_clamps():
    from pydrake.systems.analysis import Simulator

    dut = JointVelocityIntegrator(q0=[0.0, 0.9], q_lower=[-1.0, -1.0], q_upper=[1.0, 1.0],
                                  rate_hz=100.0, time_step=1e-3, margin=0.0)
    context = dut.CreateDefaultContext()
    np.testing.assert_allclose(dut.get_output_port().Eval(context), [0.0, 0.9, 0.0, 0.0])
    dut.get_input_port().FixValue(context, [0.5, 1.0])
    simulator = Simulator(dut, context)
    simulator.AdvanceTo(0.05)
    # The integral runs one time step behind the sample taken at t = 0.
    np.testing.assert_allclose(dut.get_output_port().Eval(context),
                               [0.5 * 0.049, 0.9 + 0.049, 0.5, 1.0], atol=1e-12)
    simulator.AdvanceTo(0.2)
    np.testing.assert_allclose(dut.get_output_port().Eval(context)[:2], [0.5 * 0.199, 1.0],
                               atol=1e-12)


def test_body_poses_at_matches_forward_kinematics(control_plant):
    q = np.array([0.1, 0.4, -0.3, -1.1, 0.1, 1.6, 1.4])
    poses = body_poses_at(control_plant, q)
    context = control_plant.CreateDefaultContext()
    control_plant.SetPositions(context, q)
    body = control_plant.GetBodyByName(IIWA_FLANGE)
    np.testing.assert_allclose(poses[int(body.index())].GetAsMatrix4(),
                               control_plant.EvalBodyPoseInWorld(context, body).GetAsMatrix4())


def test_camera_recorder_and_estimator_carry_vanishing_points():
    from tbz_drake.vision.camera import project_directions

    X_WD = look_at([0.02, 0.01, 0.5], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    X_WC = X_WD @ pose(rotation_from_vector([0.1, -0.1, 0.2]), [0.03, -0.02, -0.05])
    X_WV = RigidTransform(pose(rotation_from_vector([0.0, 0.0, 0.5]), [0.1, 0.1, 0.0]))
    poses = [RigidTransform(), X_WV]
    cameras = [IdealPointCamera(marker_body=0, p_BM=P_BM, schedule=ZoomSchedule(A, A), X_PC=X,
                                rig_body=1, directions_B=VP_DIRECTIONS) for X in (X_WC, X_WD)]
    q = []
    for cam, X in zip(cameras, (X_WC, X_WD), strict=False):
        ctx = cam.CreateDefaultContext()
        cam.GetInputPort("body_poses").FixValue(ctx, AbstractValue.Make(poses))
        discrete_update(cam, ctx)
        expected = project_directions(np.array(VP_DIRECTIONS) @ X_WV.rotation().matrix().T, X, A)
        np.testing.assert_allclose(cam.GetOutputPort("vanishing_points").Eval(ctx),
                                   expected.ravel(), atol=1e-12)
        q.append(expected.ravel())
    recorder = DesiredImageRecorder(num_markers=4, num_directions=4)
    ctx = recorder.CreateDefaultContext()
    recorder.GetInputPort("pixels").FixValue(ctx, np.arange(8.0))
    recorder.GetInputPort("valid").FixValue(ctx, np.ones(4))
    recorder.GetInputPort("vanishing_points").FixValue(ctx, q[1])
    discrete_update(recorder, ctx)
    np.testing.assert_array_equal(recorder.GetOutputPort("q_star").Eval(ctx), q[1])

    A_hat = intrinsic_matrix(900.0, 850.0, 335.0, 255.0, 1.55)
    dut = HomographyEstimator(num_markers=4, A_hat=A_hat, num_directions=4,
                              rotation=VanishingPointRotation())
    ctx = dut.CreateDefaultContext()
    p, p_star = scene_pixels()
    for name, value in (("pixels", p.ravel()), ("valid", np.ones(4)),
                        ("p_star", p_star.ravel()), ("recorded", [1.0]),
                        ("vanishing_points", q[0]), ("q_star", q[1])):
        dut.GetInputPort(name).FixValue(ctx, value)
    discrete_update(dut, ctx)
    assert dut.GetOutputPort("status").Eval(ctx)[0] == STATUS["ok"]
    est = TbzEstimator(A_hat=A_hat, rotation=VanishingPointRotation()).estimate(
        p, p_star, q[0].reshape(-1, 3), q[1].reshape(-1, 3))
    np.testing.assert_allclose(dut.GetOutputPort("R_hat_d").Eval(ctx), est.R_hat_d.ravel())
