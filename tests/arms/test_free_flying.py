"""``arm: !FreeFlying``: the body system alone, the scenario's checks, and closed loops with the
ideal cameras, the rendered ones and Meshcat."""

import numpy as np
import pytest
from conftest import run_quietly, scenario_of
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from tbz_drake.arms.free_flying import FreeFlying, pose_values
from tbz_drake.builder import build_diagram
from tbz_drake.control import TbzController
from tbz_drake.control.joint_qp import CONSTRAINTS
from tbz_drake.controllers.tbz import Tbz
from tbz_drake.geometry import pose_error
from tbz_drake.scene import marker_positions
from tbz_drake.systems.free_flying_body import FreeFlyingBody
from tbz_drake.vision.camera import project_points

T = 1.0 / 30.0


def _hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _exp_twist(w, v, dt):
    """The group exponential by its series (written here, not the project's)."""
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3] = _hat(np.asarray(w) * dt), np.asarray(v) * dt
    out, term = np.eye(4), np.eye(4)
    for k in range(1, 30):
        term = term @ M / k
        out = out + term
    return out


def _body(**kwargs):
    X_WE0 = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.5, 0.0, 0.7])
    dut = FreeFlyingBody(X_WE0=X_WE0, rate_hz=30.0, **kwargs)
    return dut, X_WE0.GetAsMatrix4()


def test_each_update_moves_the_body_to_where_the_held_twist_takes_it_over_a_frame():
    dut, X0 = _body()
    context = dut.CreateDefaultContext()
    w, v = np.array([0.2, -0.1, 0.4]), np.array([0.05, 0.02, -0.03])
    dut.GetInputPort("w_E").FixValue(context, w)
    dut.GetInputPort("v_E").FixValue(context, v)
    X = X0
    for k in range(3):  # frame k: where the last update left it, then the update of frame k
        context.SetTime(k * T)
        np.testing.assert_allclose(dut.GetOutputPort("X_WE").Eval(context).reshape(4, 4), X,
                                   atol=1e-14)
        context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
        X = X @ _exp_twist(w, v, T)
        np.testing.assert_allclose(dut.GetOutputPort("X_WE").Eval(context).reshape(4, 4), X,
                                   atol=1e-14)
    state = dut.GetOutputPort("state").Eval(context)
    positions = dut.GetOutputPort("positions").Eval(context)
    R = X[:3, :3]
    np.testing.assert_allclose(state[:7], positions)
    np.testing.assert_allclose(state[7:], np.r_[R @ w, R @ v], atol=1e-15)
    np.testing.assert_allclose(positions[4:], X[:3, 3])
    assert abs(np.linalg.norm(positions[:4]) - 1.0) < 1e-12
    assert not dut.GetOutputPort("bound").Eval(context).any()


def test_the_speed_limits_scale_the_twist_and_say_so():
    dut, X0 = _body(max_angular=0.1, max_linear=0.01)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("w_E").FixValue(context, [0.0, 0.0, 0.5])
    dut.GetInputPort("v_E").FixValue(context, [0.0, 0.03, 0.04])
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    context.SetTime(T)
    X = dut.GetOutputPort("X_WE").Eval(context).reshape(4, 4)
    np.testing.assert_allclose(X, X0 @ _exp_twist([0, 0, 0.1], [0, 0.006, 0.008], T),
                               atol=1e-14)
    bound = dut.GetOutputPort("bound").Eval(context)
    assert bound[CONSTRAINTS.index("velocity")] == 1.0 and bound.sum() == 1.0


def test_a_twist_that_is_not_finite_holds_the_body_and_set_pose_moves_it():
    dut, X0 = _body()
    context = dut.CreateDefaultContext()
    dut.GetInputPort("w_E").FixValue(context, [np.nan, 0.0, 0.0])
    dut.GetInputPort("v_E").FixValue(context, [0.0, 0.0, 0.0])
    context.SetDiscreteState(dut.EvalUniquePeriodicDiscreteUpdate(context))
    context.SetTime(1.0)
    np.testing.assert_allclose(dut.GetOutputPort("X_WE").Eval(context).reshape(4, 4), X0)
    X1 = RigidTransform([0.1, 0.2, 0.3]).GetAsMatrix4()
    dut.set_pose(context, X1)
    np.testing.assert_allclose(dut.GetOutputPort("X_WE").Eval(context).reshape(4, 4), X1)
    with pytest.raises(ValueError, match="max_angular and max_linear: must be positive"):
        _body(max_linear=0.0)


def test_its_fields_are_checked_and_its_poses_are_in_metres_and_degrees():
    for text, match in [
            ("{arm: !FreeFlying {q0: [0.5, 0, 0.7]}}",
             "arm.q0: needs 6 numbers for a free-flying camera"),
            ("{arm: !FreeFlying {max_linear_speed: -1}}",
             "arm.max_linear_speed: must be a positive finite number"),
            ("{arm: !FreeFlying {}, teacher: !Showing {q_teach: [0.1, 0.2]}}",
             "teacher.q_teach: needs 6 numbers")]:
        with pytest.raises(ValueError, match=match):
            scenario_of(text)
    arm = FreeFlying()
    X = arm.kinematics().flange_pose(arm.positions_of([0.5, 0.1, 0.7, 180.0, 10.0, 90.0]))
    np.testing.assert_allclose(pose_values(X), [0.5, 0.1, 0.7, 180.0, 10.0, 90.0], atol=1e-9)


def test_teach_by_showing_returns_to_the_teach_pose():
    s = scenario_of("{arm: !FreeFlying {}, teacher: !Showing {}, duration: 15}")
    results = run_quietly(s)
    assert results["final"]["converged"], results["final"]["verdict"]
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_teach"]))
    assert distance < 1e-4 and np.degrees(angle) < 0.01
    assert np.asarray(results["q"]).shape[1] == 7 and np.asarray(results["qdot"]).shape[1] == 6


def test_the_papers_laws_agree_with_an_euler_integration_written_here():
    """``refine: !NoRefine {}``: the run's camera poses at every frame against a loop of the
    paper's laws (the numpy controller, one tick a frame) on a free camera, integrated here with
    the twist held over each frame."""
    s = scenario_of("{arm: !FreeFlying {}, teacher: !Showing {}, "
                    "controller: !Tbz {refine: !NoRefine {}}, duration: 8}")
    results = run_quietly(s)
    cal, gains = s.X_EC_hat.matrix(), Tbz().gains.as_dict()
    law = TbzController(A_hat=s.A_hat.matrix(), R_EC_hat=cal[:3, :3],
                        Z1_star_hat=s.Z1_star_hat, gains=gains)
    p_WM, A, X_EC = marker_positions(s), s.A.matrix(), s.X_EC.matrix()
    X_WE = s.arm.kinematics().flange_pose(s.arm.start_positions())
    p_star = project_points(p_WM, np.asarray(results["truth"]["X_WC_teach"]), A)[0]
    poses = []
    for _ in range(len(results["t"])):
        poses.append(X_WE @ X_EC)
        w_E, v_E, _ = law.step(project_points(p_WM, X_WE @ X_EC, A)[0], p_star)
        X_WE = X_WE @ _exp_twist(w_E, v_E, T)
    kinematics = s.arm.kinematics()
    gap = [pose_error(kinematics.camera_pose(q, X_EC), X)[0]
           for q, X in zip(np.asarray(results["q"])[1:], poses[1:], strict=False)]
    assert max(gap) < 1e-4, max(gap)
    assert pose_error(poses[0], poses[-1])[0] > 0.05  # it did move


def test_the_default_teach_by_zooming_run_lands_at_the_best_image():
    results = run_quietly(scenario_of("{arm: !FreeFlying {}}"))
    final = results["final"]
    rms = float(np.sqrt(np.mean(np.square(final["pixel_error"]))))
    assert final["converged"], final["verdict"]
    assert rms <= 1.01 * results["truth"]["realizability_residual_px"]


def test_it_is_shown_in_meshcat():
    from pydrake.geometry import StartMeshcat

    meshcat = StartMeshcat()
    built = build_diagram(scenario_of("{arm: !FreeFlying {}, duration: 0.5}"), meshcat=meshcat)
    assert built.visualizer is not None and built.diagram.HasSubsystemNamed("meshcat_overlay")
    assert not built.diagram.HasSubsystemNamed("plant")  # the plant is posed, not simulated
    Simulator(built.diagram).AdvanceTo(0.5)
    assert meshcat.HasPath("/drake/visualizer/free_flange")


@pytest.mark.slow
def test_teach_by_showing_with_rendered_cameras_returns_to_the_teach_pose():
    s = scenario_of("{arm: !FreeFlying {}, teacher: !Showing {}, "
                    "camera: !Rendered {supersample: 2}, duration: 7}")
    results = run_quietly(s)
    assert results["final"]["converged"], results["final"]["verdict"]
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_teach"]))
    assert distance < 2e-3 and np.degrees(angle) < 0.2
