"""The precision stage (refine: image): its pieces against ground truth, its switch, the
null-space task of the redundant arm, and the closed loop on tilted targets."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synthetic import perturbed_intrinsics, random_intrinsics

from tbz_drake.control import TbzController
from tbz_drake.control.estimator import (
    FirstNormal,
    PlanarRotation,
    PriorNormal,
    ReestimatedNormal,
)
from tbz_drake.control.interaction import AtCurrent
from tbz_drake.control.joints import (
    damped_least_squares,
    joint_centering_velocity,
    null_space_projector,
    redundant_joint_velocity,
)
from tbz_drake.control.kinematic import simulate_kinematic
from tbz_drake.control.layout import layout_depths, pixel_interaction_matrix
from tbz_drake.control.measured_jacobian import MeasuredJacobianParams, flange_to_camera
from tbz_drake.control.refine import (
    NO_PROGRESS,
    PrecisionStage,
    RefineParams,
    damped_step,
)
from tbz_drake.geometry import inverse, look_at
from tbz_drake.kinematics import iiwa_like
from tbz_drake.scenario import Scenario
from tbz_drake.scene import marker_positions, onboard_camera_pose, tilted_target
from tbz_drake.signals import STATUS
from tbz_drake.vision.camera import project_points
from tbz_drake.vision.markers import plane_layout
from tbz_drake.vision.realizability import best_camera_pose

LAYOUT = plane_layout(Scenario().target.markers_T)


def plate_view(rng, A):
    """Pixels and depths of the default plate seen from a random pose about 0.6 m away."""
    eye = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.4, 0.8)])
    X_WC = look_at(eye, np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02), 0.0]))
    p_WM = np.asarray(Scenario().target.markers_T)
    p, Z = project_points(p_WM, X_WC, A)
    return p, Z, X_WC, p_WM


def test_layout_depths_are_the_true_depth_ratios_whatever_the_intrinsics():
    rng = np.random.default_rng(1)
    for _ in range(30):
        A = random_intrinsics(rng)
        p, Z, _, _ = plate_view(rng, A)
        np.testing.assert_allclose(layout_depths(p, LAYOUT), Z / Z[0], rtol=1e-9)
        # Any affine map of the layout gives the same ratios.
        M = np.array([[1.7, 0.3], [-0.2, 0.9]])
        np.testing.assert_allclose(layout_depths(p, LAYOUT @ M.T + [0.3, -1.0]), Z / Z[0],
                                   rtol=1e-9)


def test_layout_depths_refuse_a_degenerate_configuration():
    p = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    with pytest.raises(ValueError, match=r"collinear|degenerate"):
        layout_depths(p, LAYOUT)
    with pytest.raises(ValueError, match="layout must have shape"):
        layout_depths(p, LAYOUT[:3])


def test_pixel_interaction_matrix_matches_finite_differences():
    rng = np.random.default_rng(2)
    A = random_intrinsics(rng)
    p, Z, X_WC, p_WM = plate_view(rng, A)
    J = pixel_interaction_matrix(p, Z, A)
    h = 1e-7
    for k in range(6):
        twist = np.zeros(6)
        twist[k] = h
        X = X_WC.copy()  # [v; w] in the camera frame
        X[:3, 3] += X[:3, :3] @ twist[:3]
        from tbz_drake.geometry import rotation_from_vector

        X[:3, :3] = X[:3, :3] @ rotation_from_vector(twist[3:])
        numeric = (project_points(p_WM, X, A)[0] - p).ravel() / h
        np.testing.assert_allclose(J[:, k], numeric, rtol=1e-4, atol=1e-3)


def stage(**params):
    s = Scenario()
    return PrecisionStage(A_hat=s.A_hat.matrix(), R_EC_hat=np.eye(3), p_EC_hat=[0.06, 0, 0.02],
                          layout=LAYOUT, Z1_star_hat=0.6, params=RefineParams(**params))


def test_the_switch_has_hysteresis_and_passes_the_papers_twist_far_away():
    rng = np.random.default_rng(3)
    A = Scenario().A.matrix()
    p, _, _, _ = plate_view(rng, A)
    dut = stage(switch_px=10.0, release_px=20.0)
    w_tbz, v_tbz = np.array([0.1, 0.2, 0.3]), np.array([0.01, 0.02, 0.03])
    last = "tbz"
    for offset, expected in ((30.0, "tbz"), (15.0, "tbz"), (5.0, "image"), (15.0, "image"),
                             (25.0, "tbz"), (15.0, "tbz")):
        w, v, tick = dut.step(p, p + offset / np.sqrt(2.0), w_tbz, v_tbz, 1.0, stage=last)
        assert tick.stage == expected == dut.next_stage(last, offset)[0], offset
        last = tick.stage
        assert tick.image_error_px == pytest.approx(offset)
        if expected == "tbz":
            np.testing.assert_array_equal(w, w_tbz)
            np.testing.assert_array_equal(v, v_tbz)
        else:
            assert not np.allclose(w, w_tbz)


def _run_stage(dut, p, errors, stage="tbz", progress=(np.inf, 0, 0.0)):
    """Step ``dut`` once per RMS error in ``errors`` (the desired image offset diagonally) and
    return the stages it was in."""
    w_tbz, v_tbz = np.array([0.1, 0.2, 0.3]), np.array([0.01, 0.02, 0.03])
    stages = []
    for error in errors:
        _, _, tick = dut.step(p, p + error / np.sqrt(2.0), w_tbz, v_tbz, 1.0, stage=stage,
                              progress=progress)
        stage, progress = tick.stage, tick.progress
        stages.append(stage)
    return stages


def test_a_stalled_papers_stage_hands_over_to_the_image_law():
    rng = np.random.default_rng(3)
    p, _, _, _ = plate_view(rng, Scenario().A.matrix())
    dut = stage()  # 30 frames a second, stall_s 1 s, stall_fraction 2%
    # Falling by 3% a frame, or by 1% (2% every third frame): never a stall.
    assert set(_run_stage(dut, p, 300.0 * 0.97 ** np.arange(60))) == {"tbz"}
    assert set(_run_stage(dut, p, 100.0 * 0.99 ** np.arange(85))) == {"tbz"}
    # Held at 55 px (a joint at its limit): 30 frames after its last progress, the image law.
    stages = _run_stage(dut, p, [60.0] + [55.0] * 40)
    assert stages[:31] == ["tbz"] * 31 and stages[31:] == ["image"] * 10, stages.index("image")
    # After a stall at 55 px, the image stage goes back only above twice that (110 px), not
    # above release_px (80 px); after an ordinary switch, above release_px.
    after = _run_stage(dut, p, [55.0] * 32 + [100.0, 105.0, 111.0])
    assert after[-3:] == ["image", "image", "tbz"]
    normal = _run_stage(dut, p, [30.0, 70.0, 85.0])
    assert normal == ["image", "image", "tbz"]


def test_the_image_law_reduces_the_image_error_and_is_zero_at_the_goal():
    rng = np.random.default_rng(4)
    A = Scenario().A.matrix()
    p, Z, _X_WC, _p_WM = plate_view(rng, A)
    dut = PrecisionStage(A_hat=A, R_EC_hat=np.eye(3), p_EC_hat=np.zeros(3), layout=LAYOUT,
                         Z1_star_hat=Z[0], params=RefineParams(interaction=AtCurrent()))
    w, v, tick = dut.step(p, p, np.zeros(3), np.zeros(3), 1.0, stage="image")
    assert tick.status == "ok" and np.allclose(w, 0.0) and np.allclose(v, 0.0)
    p_star = p + rng.normal(0.0, 2.0, p.shape)
    w, v, _ = dut.step(p, p_star, np.zeros(3), np.zeros(3), 1.0, stage="image")
    J = pixel_interaction_matrix(p, Z, A)
    rate = J @ np.concatenate([v, w])  # E = C here
    assert rate @ (p - p_star).ravel() < 0.0  # the error shrinks


def test_the_gain_schedule_falls_near_the_goal():
    dut = stage(gain=2.0, gain_near=0.5, near_px=2.0)
    assert dut.gain(0.0) == 0.5 and dut.gain(1.0) == pytest.approx(1.25)
    assert dut.gain(2.0) == dut.gain(50.0) == 2.0


def test_a_frame_the_image_law_cannot_use_gives_a_zero_twist_and_degenerate():
    dut = stage()
    p = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    w, v, tick = dut.step(p, p + 1.0, np.ones(3), np.ones(3), 1.0, stage="tbz")
    assert tick.stage == "image" and tick.status == "degenerate"
    assert not w.any() and not v.any()
    w, v, tick = dut.step(p, p + 1.0, np.ones(3), np.ones(3), float("nan"), stage="image")
    assert tick.status == "degenerate" and "depth ratio" in tick.message


@pytest.mark.parametrize("field, value, match", [
    ("release_px", 10.0, "release_px: must exceed switch_px"),
    ("gain_near", 5.0, "gain_near: must not exceed gain"),
    ("near_px", 0.0, "near_px: must be a positive finite number"),
    ("interaction", "both", r"interaction: must be !AtMean \{\}, !AtCurrent \{\} or "
                            r"!AtDesired \{\}, got 'both'"),
    ("stall_s", 0.0, "stall_s: must be a positive finite number"),
    ("stall_fraction", 1.0, "stall_fraction: must be in"),
])
def test_bad_refinement_parameters_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        RefineParams(**{field: value}).check()


def test_the_null_space_task_does_not_change_the_end_effector_twist():
    plant = iiwa_like().plant
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("iiwa_link_ee")
    from pydrake.multibody.tree import JacobianWrtVariable

    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(0.9 * lower, 0.9 * upper)
        plant.SetPositions(context, q)
        J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame,
                                              np.zeros(3), plant.world_frame(), frame)
        V = rng.normal(0.0, 0.1, 6)
        plain = damped_least_squares(J, V, 0.02)
        both = redundant_joint_velocity(J, V, q, lower, upper, 0.02, 0.5)
        assert np.abs(J @ (both - plain)).max() < 1e-9
        assert np.linalg.norm(both - plain) > 1e-3  # it does move the joints
        np.testing.assert_allclose(J @ null_space_projector(J), 0.0, atol=1e-9)
        # With no twist the arm holds still: the self-motion fades with the twist.
        np.testing.assert_array_equal(
            redundant_joint_velocity(J, np.zeros(6), q, lower, upper, 0.02, 0.5), np.zeros(7))


def test_joint_centering_pushes_every_joint_towards_the_middle_of_its_range():
    lower, upper = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 1.0])
    z = joint_centering_velocity([0.9, -1.0, 0.5], lower, upper, 0.2)
    np.testing.assert_allclose(z, [-0.18, 0.1, 0.0])


def tilted_case(seed, tilt=30.0):
    """A tilted-target TBZ scene with the sweep's calibration errors (focal 20%, centre 20 px,
    R_EC 5 deg), its desired image and its best achievable error."""
    rng = np.random.default_rng(seed)
    s = Scenario()
    s.X_WT = tilted_target(s, rng.uniform(0.6, 1.0) * tilt, rng.uniform(0, 360),
                           rng.uniform(-180, 180))
    teacher = s.teacher
    A_hat = perturbed_intrinsics(s.A.matrix(), rng, focal=0.2, centre=20.0, skew=0.02)
    from synthetic import random_rotation

    R_EC_hat = s.X_EC.matrix()[:3, :3] @ random_rotation(rng, np.radians(5.0))
    p_WM = marker_positions(s)
    p_star = project_points(p_WM, teacher.X_WF.matrix(), teacher.A_star.matrix())[0]
    X_WC0 = onboard_camera_pose(s, s.arm.q0)
    _, best = best_camera_pose(p_WM, s.A.matrix(), p_star, X_WC0)
    return s, A_hat, R_EC_hat, p_WM, p_star, X_WC0 @ inverse(s.X_EC.matrix()), best


class RefinedTbzController:
    """The paper's controller followed by a precision stage, as one controller with the
    ``step`` that :func:`~tbz_drake.control.kinematic.simulate_kinematic` calls; it holds the
    stage and its stall detector between ticks (:attr:`stage`)."""

    def __init__(self, *, A_hat, R_EC_hat, p_EC_hat, layout, Z1_star_hat, params=None,
                 **tbz_kwargs):
        self.tbz = TbzController(A_hat=A_hat, R_EC_hat=R_EC_hat, Z1_star_hat=Z1_star_hat,
                                 **tbz_kwargs)
        self.precision = PrecisionStage(A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
                                        layout=layout, Z1_star_hat=Z1_star_hat, params=params)
        self.stage, self.progress = "tbz", NO_PROGRESS

    def step(self, p, p_star, q=None, q_star=None, n_held=None):
        w_tbz, v_tbz, diag = self.tbz.step(p, p_star, q, q_star, n_held=n_held)
        if diag.status != "ok":
            return w_tbz, v_tbz, diag
        w_E, v_E, tick = self.precision.step(p, p_star, w_tbz, v_tbz, diag.alpha_1,
                                             stage=self.stage, progress=self.progress)
        self.stage, self.progress = tick.stage, tick.progress
        if tick.status != "ok":
            diag.status, diag.message = tick.status, tick.message
        return w_E, v_E, diag


def final_rms(s, run, p_WM, p_star):
    p = project_points(p_WM, run.X_WC[-1], s.A.matrix())[0]
    return float(np.sqrt(np.mean(np.sum((p - p_star) ** 2, axis=1))))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_on_tilted_targets_the_precision_stage_lands_near_the_best_pose(seed):
    s, A_hat, R_EC_hat, p_WM, p_star, X_WE0, best = tilted_case(seed)
    args = dict(p_WM=p_WM, A=s.A.matrix(), X_EC=s.X_EC.matrix(), X_WE0=X_WE0, p_star=p_star,
                duration=15.0, dt=1.0 / 30.0)
    refined = RefinedTbzController(A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=s.X_EC_hat.xyz,
                                   layout=LAYOUT, Z1_star_hat=s.Z1_star_hat)
    ratio = final_rms(s, simulate_kinematic(refined, **args), p_WM, p_star) / best
    paper = TbzController(A_hat=A_hat, R_EC_hat=R_EC_hat, Z1_star_hat=s.Z1_star_hat)
    ratio_paper = final_rms(s, simulate_kinematic(paper, **args), p_WM, p_star) / best
    assert refined.stage == "image"
    assert ratio < 1.1, (ratio, ratio_paper)
    assert ratio < ratio_paper


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), tilt=st.floats(0.0, 40.0),
       policy=st.sampled_from([PriorNormal(), FirstNormal(), ReestimatedNormal()]))
def test_no_tick_raises_on_tilted_planes(seed, tilt, policy):
    s, A_hat, R_EC_hat, p_WM, p_star, X_WE0, _ = tilted_case(seed, tilt)
    args = dict(p_WM=p_WM, A=s.A.matrix(), X_EC=s.X_EC.matrix(), X_WE0=X_WE0, p_star=p_star,
                duration=3.0, dt=0.1)
    rotation = PlanarRotation(normal=policy)
    for controller in (TbzController(A_hat=A_hat, R_EC_hat=R_EC_hat, Z1_star_hat=0.6,
                                     rotation=rotation),
                       RefinedTbzController(A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=[0, 0, 0],
                                            layout=LAYOUT, Z1_star_hat=0.6,
                                            rotation=rotation)):
        run = simulate_kinematic(controller, **args)
        assert set(run.status) <= {"ok", "degenerate"}
        assert np.all(np.isfinite(run.X_WC))


def test_the_precision_stage_can_be_added_for_any_arm():
    from pydrake.systems.framework import DiagramBuilder

    from tbz_drake.controllers.own_arm import add_tbz_controller

    s = Scenario()
    plant = iiwa_like().plant
    builder = DiagramBuilder()
    ports = add_tbz_controller(
        builder, control_plant=plant, frame_E=plant.GetFrameByName("iiwa_link_ee"),
        markers_T=s.target.markers_T, A_hat=s.A_hat.matrix(), R_EC_hat=np.eye(3),
        Z1_star_hat=0.6, q0=s.arm.q0, p_EC_hat=[0.06, 0.0, 0.02])
    controller = ports.controller.diagram
    assert controller.HasSubsystemNamed("tbz_controller")  # the fused default
    assert ports.controller.outputs[-1] == "stage"
    diagram = builder.Build()
    assert diagram.HasSubsystemNamed("twist_to_joint_velocity")
    # pixels and p_star feed the one fused system
    for port in ("pixels", "p_star"):
        index = controller.GetInputPort(port).get_index()
        fed = {system.get_name() for system, _ in controller.GetInputPortLocators(index)}
        assert fed == {"tbz_controller"}, port


def test_the_filter_starts_off_and_weighs_noise_against_the_model_once_settled():
    dut = stage(noise_floor_px=0.1, model_error_px=0.1, filter_gain_min=0.05)
    assert dut.filter_gain(0.0) == dut.filter_gain(0.01) == 1.0  # at or below the floor
    assert dut.filter_gain(0.01 + 0.01) == pytest.approx(0.5)
    assert dut.filter_gain(100.0) == 0.05  # never below the least gain
    rng = np.random.default_rng(6)
    A = Scenario().A.matrix()
    p, _, _, _ = plate_view(rng, A)
    p_star = p + 3.0
    prediction = (p - p_star) + 1.0  # one pixel off the measured error
    args = (p, p_star, np.zeros(3), np.zeros(3), 1.0)
    plain = dut.step(*args, stage="image")
    # Before the stage has settled, the noise is not estimated and the error is used as it is.
    early = dut.step(*args, stage="image", prediction=prediction, noise_var=1.0,
                     frames_in_stage=0)
    np.testing.assert_array_equal(early[0], plain[0])
    assert early[2].noise_var == 1.0
    # Settled, a noise well above the floor: the law acts on the prediction, moved a little.
    late = dut.step(*args, stage="image", prediction=prediction, noise_var=0.5,
                    frames_in_stage=60)
    assert 0.5 < late[2].noise_var < 1.0  # the estimate moves towards the misses' 1 px^2
    moved = dut.step(p_star + prediction + 0.05 * (p - p_star - prediction), p_star,
                     np.zeros(3), np.zeros(3), 1.0, stage="image")
    np.testing.assert_allclose(late[0], moved[0], rtol=0.05)
    assert not np.allclose(late[0], plain[0], rtol=0.05)
    # And the prediction it hands on is its filtered error plus the commanded step.
    assert late[2].prediction.shape == p.shape and late[2].step_ms > 0.0


def test_a_noisy_hold_lowers_the_gain_as_T_over_t_and_a_disturbance_starts_it_again():
    """``hold_gain``: the gain as it is for ``hold_after_s + hold_average_s`` (2 + 4 s), then
    ``gain T / (t - hold_after_s)``, never below ``hold_gain_min``. In the law: with the
    filter's noise estimate above the floor, 8 s past ``hold_after_s`` the twist is half the
    one at the start of the hold; with no noise, or ``hold_average_s: 0``, it is the same. The
    tick counts the hold on, and a filtered error above ``hold_reset_px`` sets it to 0."""
    dut = stage()

    def frames(seconds):
        return round(seconds * 30.0)

    assert dut.hold_gain(2.0, frames(5.9)) == 2.0
    assert dut.hold_gain(2.0, frames(10.0)) == pytest.approx(1.0)
    assert dut.hold_gain(2.0, frames(1000.0)) == 0.05
    assert dut.hold_gain(0.01, frames(1000.0)) == 0.01  # never above the gain it is given
    rng = np.random.default_rng(6)
    p, _, _, _ = plate_view(rng, Scenario().A.matrix())
    p_star = p + 0.3
    args = (p, p_star, np.zeros(3), np.zeros(3), 1.0)
    twist = {}
    ten = frames(10) - 1  # this frame counts too: 10 s held with it
    for name, dut_, noise_var, held in (("start", dut, 0.25, 0), ("held", dut, 0.25, ten),
                                         ("quiet", dut, 0.0, ten),
                                         ("off", stage(hold_average_s=0.0), 0.25, ten)):
        w, v, tick = dut_.step(*args, stage="image", noise_var=noise_var, hold_frames=held)
        assert tick.status == "ok" and tick.hold_frames == held + 1
        twist[name] = np.r_[w, v]
    np.testing.assert_allclose(twist["held"], 0.5 * twist["start"], rtol=1e-12)
    np.testing.assert_array_equal(twist["quiet"], twist["start"])
    np.testing.assert_array_equal(twist["off"], twist["start"])
    far = dut.step(p, p + 6.0, np.zeros(3), np.zeros(3), 1.0, stage="image", noise_var=0.25,
                   hold_frames=frames(10))
    assert far[2].image_error_px > 5.0 and far[2].hold_frames == 0
    # frame() keeps the count in its memory: it grows by one a frame in the image stage.
    memory = dut.initial_memory()
    for k in range(3):
        *_, memory = dut.frame(memory, STATUS["ok"], p.ravel(), np.ones(len(p)),
                               p_star.ravel(), np.zeros(3), np.zeros(3), 1.0)
        assert dut.hold_frames(memory) == k + 1


def test_the_holds_gain_needs_the_white_noise_to_show_too_where_it_is_measured():
    """With the measured Jacobian's memory at hand, the hold lowers the gain only when its
    white-noise estimate (second differences) is above the floor as well as the filter's: a
    noise-free hold whose filter reads a joint stop's misses as noise keeps its gain. Without
    that memory (``!ModelJacobian``) the filter's estimate alone decides."""
    rng = np.random.default_rng(6)
    p, _, _, _ = plate_view(rng, Scenario().A.matrix())
    p_star = p + 0.3
    args = (p, p_star, np.zeros(3), np.zeros(3), 1.0)
    held = 299  # with this frame 10 s held: past hold_after_s + hold_average_s

    def twist(dut, white, hold_frames):
        memory = None
        if white is not None:
            memory = dut.fit.initial_memory()
            memory[dut.fit._white] = white
        w, v, tick = dut.step(*args, stage="image", noise_var=0.25, hold_frames=hold_frames,
                              fit_memory=memory)
        assert tick.status == "ok"
        return np.r_[w, v]

    dut = damped_stage(teach_frames=100, current_damping=0.0)
    quiet_start, quiet = twist(dut, 0.0, 0), twist(dut, 0.0, held)
    np.testing.assert_array_equal(quiet, quiet_start)  # white under the floor: full gain
    noisy_start, noisy = twist(dut, 0.25, 0), twist(dut, 0.25, held)
    np.testing.assert_allclose(noisy, 0.5 * noisy_start, rtol=1e-12)  # 4 / (10 - 2) of it
    model = stage()
    np.testing.assert_allclose(twist(model, None, held), 0.5 * twist(model, None, 0),
                               rtol=1e-12)


def test_a_rise_of_the_error_in_a_noisy_hold_starts_it_again_and_its_noise_does_not():
    """``rise``: ten minutes of frames of a steady hold, four features with 2 px of noise
    about a 1.5 px residual, never read as a rise; the same frames with the image moved by
    2 px RMS after 20 s do within a second, and with ``hold_rise_px: 0`` never. In the law,
    the frame that reads a rise starts the hold again: its gain is the full one, its count
    0 and its statistics None."""
    rng = np.random.default_rng(3)
    residual = np.full(8, 1.5)
    knock = np.full(8, math.sqrt(2.0))  # 2 px RMS over the four features

    def first_rise(dut, frames, knock_at=None):
        stats = None
        for k in range(frames):
            e = residual + rng.normal(0.0, 2.0, 8)
            if knock_at is not None and k >= knock_at:
                e = e + knock
            risen, stats = dut.rise(e, stats)
            if risen:
                assert stats is None
                return k
        return None

    assert first_rise(stage(), 30 * 600) is None
    k = first_rise(stage(), 1200, knock_at=600)
    assert k is not None and 600 <= k < 630, k
    assert first_rise(stage(hold_rise_px=0.0), 1200, knock_at=600) is None
    # In the law: a hold 10 s long, its statistics steady, or with the last second 1 px up.
    p, _, _, _ = plate_view(np.random.default_rng(6), Scenario().A.matrix())
    args = (p, p + 0.3, np.zeros(3), np.zeros(3), 1.0)
    e = np.full(2 * len(p), -0.3)  # this frame's error
    dut, held = stage(), 299
    start = dut.step(*args, stage="image", noise_var=0.25, hold_frames=0)
    kept = dut.step(*args, stage="image", noise_var=0.25, hold_frames=held,
                    rise=(100.0, 0.25, e.copy(), e.copy()))
    risen = dut.step(*args, stage="image", noise_var=0.25, hold_frames=held,
                     rise=(100.0, 0.25, e - 1.0, e.copy()))
    assert kept[2].hold_frames == held + 1 and kept[2].rise[0] == 101.0
    np.testing.assert_allclose(np.r_[kept[0], kept[1]], 0.5 * np.r_[start[0], start[1]],
                               rtol=1e-12)
    assert risen[2].hold_frames == 0 and risen[2].rise is None
    np.testing.assert_array_equal(np.r_[risen[0], risen[1]], np.r_[start[0], start[1]])
    # frame() keeps the statistics in its memory, and none out of a noisy hold.
    memory = dut.initial_memory()
    *_, memory = dut.frame(memory, STATUS["ok"], p.ravel(), np.ones(len(p)),
                           (p + 0.3).ravel(), np.zeros(3), np.zeros(3), 1.0)
    assert not memory[2 * len(p) + 9:].any()


@pytest.mark.parametrize("field, value, match", [
    ("hold_average_s", -1.0, "hold_average_s: must be a finite number >= 0"),
    ("hold_rise_px", -1.0, "hold_rise_px: must be a finite number >= 0"),
    ("hold_gain_min", 0.0, "hold_gain_min: must be a positive"),
    ("hold_reset_px", float("inf"), "hold_reset_px: must be a positive"),
    ("current_damping", -2.0, "current_damping: must be a finite number >= 0"),
    ("filter_gain_min", 0.0, "filter_gain_min: must be in"),
    ("model_error_px", -1.0, "model_error_px: must be a positive"),
    ("noise_floor_px", -0.1, "noise_floor_px: must be a finite number >= 0"),
    ("noise_damping", -1.0, "noise_damping: must be a finite number >= 0"),
    ("noise_deadband", float("nan"), "noise_deadband: must be a finite number >= 0"),
])
def test_bad_filter_parameters_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        RefineParams(**{field: value}).check()


def damped_stage(teach_frames=1, **params):
    s = Scenario()
    return PrecisionStage(A_hat=s.A_hat.matrix(), R_EC_hat=np.eye(3), p_EC_hat=[0.06, 0, 0.02],
                          layout=LAYOUT, Z1_star_hat=0.6, params=RefineParams(**params),
                          jacobian=MeasuredJacobianParams(), teach_frames=teach_frames)


def test_noise_damps_the_weak_directions_of_the_image_law_and_not_the_strong_ones():
    """With 1 px of white noise seen and a one-frame desired image, the law's twist along the
    Jacobian's weakest direction (the plate's tilt) falls by the Levenberg-Marquardt factor
    ``s^2 / (s^2 + mu^2)``, ``mu = noise_damping sqrt(1 - floor^2)``; along the strongest it
    hardly changes. With 100 averaged teach frames (the desired image's noise under the floor)
    the current image's noise damps it instead once the hold averages, by
    ``mu = current_damping sqrt(1 - floor^2)``;
    with that off too, or with ``noise_damping: 0, current_damping: 0``, the law is the
    undamped one. (No deadband here: see the next test.)"""
    rng = np.random.default_rng(5)
    p, _, _, _ = plate_view(rng, Scenario().A.matrix())
    p_star = p + rng.normal(0.0, 3.0, p.shape)
    twists = {}
    for name, dut in (("undamped", damped_stage(noise_damping=0.0, current_damping=0.0)),
                      ("damped", damped_stage(noise_deadband=0.0)),
                      ("averaged", damped_stage(teach_frames=100, current_damping=0.0)),
                      ("averaged, current", damped_stage(teach_frames=100))):
        memory = dut.fit.initial_memory()
        memory[dut.fit._white] = 1.0  # 1 px of white noise seen
        # 10 s into a hold (the current image's damping applies while the hold averages; the
        # filter's noise estimate, 0 here, leaves the gain as it is).
        w, v, tick = dut.step(p, p_star, np.zeros(3), np.zeros(3), 1.0, stage="image",
                              fit_memory=memory, hold_frames=300)
        assert tick.status == "ok" and tick.stage == "image"
        twists[name] = np.r_[w, v]
    np.testing.assert_array_equal(twists["averaged"], twists["undamped"])
    # The law's Jacobian, in the flange's coordinates: the mean of the current and the desired
    # image's, at the layout's depths (alpha_1 = 1, Z1_star_hat = 0.6).
    s = Scenario()
    J = 0.5 * sum(pixel_interaction_matrix(x, 0.6 * layout_depths(x, LAYOUT), s.A_hat.matrix())
                  for x in (p, p_star)) @ flange_to_camera(np.eye(3), np.array([0.06, 0, 0.02]))
    N = J.T @ J
    mu2 = 200.0 ** 2 * (1.0 - 0.1 ** 2)
    d, u = twists["damped"], twists["undamped"]
    np.testing.assert_allclose(N @ (u - d), mu2 * d, rtol=1e-6, atol=1e-9 * mu2 * abs(d).max())
    _, S, Vt = np.linalg.svd(J)
    assert S[-1] ** 2 < 0.05 * mu2 and S[0] ** 2 > 100 * mu2
    assert abs(d @ Vt[-1]) < 0.1 * abs(u @ Vt[-1])
    assert abs(d @ Vt[0] - u @ Vt[0]) < 0.01 * abs(u @ Vt[0])
    c, mu2_now = twists["averaged, current"], 40.0 ** 2 * (1.0 - 0.1 ** 2)
    np.testing.assert_allclose(N @ (u - c), mu2_now * c, rtol=1e-6,
                               atol=1e-9 * mu2_now * abs(c).max())
    # The weak direction is slowed by its s^2 / (s^2 + mu^2), not stopped as with mu = 200.
    slowed = S[-1] ** 2 / (S[-1] ** 2 + mu2_now)
    np.testing.assert_allclose(c @ Vt[-1], slowed * (u @ Vt[-1]), rtol=0.05)
    assert abs(c @ Vt[-1]) > 5.0 * abs(d @ Vt[-1])


def test_the_deadband_stops_the_weak_directions_within_the_desired_images_noise():
    """``damped_step``: an error along the weakest left singular vector within ``band`` asks
    for no motion; beyond it, the motion of the excess alone. Along a strong direction the
    band takes nothing away."""
    rng = np.random.default_rng(2)
    p, _, _, _ = plate_view(rng, Scenario().A.matrix())
    J = pixel_interaction_matrix(p, 0.6 * layout_depths(p, LAYOUT), Scenario().A_hat.matrix())
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    mu2, band = 400.0 ** 2, 6.0
    assert S[-1] < 0.1 * np.sqrt(mu2) and S[0] > np.sqrt(mu2)
    for k, inside in ((5, 0.0), (0, 1.0)):
        e = 5.0 * U[:, k]  # 5 px along u_k
        step = damped_step(J, e, mu2, band)
        plain = damped_step(J, e, mu2, 0.0)
        np.testing.assert_allclose(plain, S[k] / (S[k] ** 2 + mu2) * 5.0 * Vt[k], rtol=1e-9)
        np.testing.assert_allclose(step, inside * plain, atol=1e-12)
    e = 9.0 * U[:, 5]  # the band fades in as s_k falls under mu / 4: 1 - 16 s_k^2 / mu^2
    left = 9.0 - band * (1.0 - 16.0 * S[5] ** 2 / mu2)
    assert 2.9 < left < 3.5
    np.testing.assert_allclose(damped_step(J, e, mu2, band),
                               damped_step(J, left * U[:, 5], mu2, 0.0), rtol=1e-9)


def test_teach_frames_must_be_a_whole_number_of_frames():
    for value in (0, 1.5, True):
        with pytest.raises(ValueError, match="teach_frames: must be a whole number >= 1"):
            damped_stage(teach_frames=value)
