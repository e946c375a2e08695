"""The QP mapper (``arm: !Simulated {mapper: !Qp {}}``): each constraint alone on fixed inputs,
the same joint velocities as damped least squares where nothing binds, the system alone with
``FixValue``, and the optical-axis turn that the hard stop of ``!Dls`` disturbed."""

import functools
from types import SimpleNamespace

import numpy as np
import pytest

from tbz_drake.control.joint_qp import CONSTRAINTS, joint_bounds
from tbz_drake.control.joints import (
    clamped_least_squares,
    damped_least_squares,
    joint_centering_velocity,
    limit_joint_velocity,
    null_space_projector,
    redundant_joint_velocity,
    take_up,
)
from tbz_drake.systems.twist_to_joint_velocity import Clarabel, JointVelocityQp, Osqp

N = 7
LOWER, UPPER = np.full(N, -2.9), np.full(N, 2.9)
V_MAX = np.full(N, 1.5)
DAMPING, MARGIN, DT = 0.02, 0.02, 1.0 / 30.0


def qp(max_acceleration=1e6, solver=None):
    """The QP with the mapper's damping and margin bound into its ``solve``."""
    solver = JointVelocityQp(max_acceleration=max_acceleration, control_period=DT,
                             solver=solver)
    return SimpleNamespace(qp=solver, solve=functools.partial(solver.solve, damping=DAMPING,
                                                              margin=MARGIN))


def problem(seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(6, N)), rng.uniform(-1.0, 1.0, N)


@pytest.mark.parametrize("solver", [Clarabel(), Osqp()])
def test_where_nothing_binds_the_qp_gives_the_damped_least_squares_answer(solver):
    for seed in range(20):
        J, q = problem(seed)
        V = 0.05 * np.random.default_rng(100 + seed).normal(size=6)
        x_null = 0.2 * null_space_projector(J) @ joint_centering_velocity(q, LOWER, UPPER, 0.2)
        x, flags = qp(solver=solver).solve(J, V, q, np.zeros(N), LOWER, UPPER, V_MAX, x_null)
        expected = redundant_joint_velocity(J, V, q, LOWER, UPPER, DAMPING, 0.0) + x_null
        assert np.abs(x - expected).max() < 1e-6 and not flags.any()


def test_a_joint_at_its_limit_stops_there_and_the_others_take_up_the_twist():
    J, q = problem(1)
    free = damped_least_squares(J, np.r_[0.0, 0.0, 0.3, 0.1, 0.0, 0.0], DAMPING)
    k = int(np.argmax(np.abs(free)))
    q[k] = (UPPER[k] - MARGIN) if free[k] > 0 else (LOWER[k] + MARGIN)  # at its limit's margin
    V = J @ free
    x, flags = qp().solve(J, V, q, np.zeros(N), LOWER, UPPER, V_MAX, np.zeros(N))
    assert abs(x[k]) < 1e-7 and flags[CONSTRAINTS.index("position")]
    assert np.all(np.abs(x) <= V_MAX + 1e-7)
    # DLS stops the joint and loses its share of the twist; the QP moves the others instead.
    stopped, _ = limit_joint_velocity(damped_least_squares(J, V, DAMPING), q, LOWER, UPPER,
                                      V_MAX, MARGIN)
    assert np.linalg.norm(J @ x - V) < 0.5 * np.linalg.norm(J @ stopped - V)


def test_the_default_mapper_takes_a_joint_at_its_limit_out_and_keeps_the_twist():
    """``clamped_least_squares`` (``!Dls {}``): where no joint is at its margin it is damped
    least squares plus the centering, bit for bit; with one at its margin and moving towards
    the limit, that joint stops and the six others give the twist (to the damping's error, small
    where their columns are well conditioned), where the hard stop loses the stopped joint's
    share; a joint at its margin moving away is free."""
    for seed in range(10):
        J, q = problem(seed)
        V = 0.1 * np.random.default_rng(200 + seed).normal(size=6)
        x_null = 0.2 * null_space_projector(J) @ joint_centering_velocity(q, LOWER, UPPER, 0.2)
        x, blocked = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN, x_null)
        assert np.array_equal(x, damped_least_squares(J, V, DAMPING) + x_null)
        assert not blocked.any()
        free = damped_least_squares(J, V, DAMPING)
        k = int(np.argmax(np.abs(free)))
        at = q.copy()
        at[k] = (UPPER[k] - 0.5 * MARGIN) if free[k] > 0 else (LOWER[k] + 0.5 * MARGIN)
        x, blocked = clamped_least_squares(J, V, at, LOWER, UPPER, DAMPING, MARGIN)
        assert x[k] == 0.0 and blocked[k] and blocked.sum() == 1
        stopped, _ = limit_joint_velocity(free, at, LOWER, UPPER, V_MAX, MARGIN)
        lost, kept = np.linalg.norm(J @ stopped - V), np.linalg.norm(J @ x - V)
        assert kept < lost, seed
        if np.linalg.svd(np.delete(J, k, axis=1), compute_uv=False).min() > 0.05:
            assert kept < 0.1 * lost, seed  # six joints that span the twists: it is kept
        away = q.copy()  # at the other limit's margin, moving away from it: nothing changes
        away[k] = (LOWER[k] + 0.5 * MARGIN) if free[k] > 0 else (UPPER[k] - 0.5 * MARGIN)
        x, blocked = clamped_least_squares(J, V, away, LOWER, UPPER, DAMPING, MARGIN)
        assert np.array_equal(x, free) and not blocked.any()


def test_the_free_joints_take_up_a_stopped_joints_share_at_a_bounded_acceleration():
    stopped, v = np.r_[0.0, 0.2, -0.1], np.r_[0.8, 0.2, -0.1]  # joint 1 stopped from 0.8 rad/s
    rerouted = np.r_[0.0, 1.7, -0.4]
    x = take_up(stopped, rerouted, v, 0.5)
    assert np.allclose(x, stopped + (0.5 / 1.5) * (rerouted - stopped))  # joint 2 sets the pace
    assert abs(x[1] - v[1]) == pytest.approx(0.5) and x[0] == 0.0
    assert np.array_equal(take_up(stopped, rerouted, v, 2.0), rerouted)  # within reach: all
    # over the next ticks, with the arm following, the whole share is taken up
    for _ in range(3):
        v = take_up(stopped, rerouted, v, 0.5)
    assert np.allclose(v, rerouted)
    J, q = problem(5)
    V = 0.1 * np.random.default_rng(5).normal(size=6)
    free = damped_least_squares(J, V, DAMPING)
    k = int(np.argmax(np.abs(free)))
    q[k] = UPPER[k] if free[k] > 0 else LOWER[k]
    full, _ = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN)
    slow, blocked = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN, v=free,
                                          max_change=0.01)
    assert blocked[k] and slow[k] == 0.0
    assert np.abs(np.delete(slow - free, k)).max() <= 0.01 + 1e-12
    assert np.abs(full - free).max() > 0.01  # the bound did bind


def test_where_the_free_joints_miss_the_twist_the_joint_is_stopped_instead():
    """``max_miss``: the rerouted velocity where the six free joints give the twist to within
    that fraction of its size, the hard stop where they cannot."""
    J, q = problem(0)  # seed 0: the six free columns nearly singular (0.0017)
    V = 0.1 * np.random.default_rng(200).normal(size=6)
    free = damped_least_squares(J, V, DAMPING)
    k = int(np.argmax(np.abs(free)))
    q[k] = (UPPER[k] - 0.5 * MARGIN) if free[k] > 0 else (LOWER[k] + 0.5 * MARGIN)
    rerouted, _ = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN)
    miss = np.linalg.norm(J @ rerouted - V) / np.linalg.norm(V)
    assert 0.2 < miss < 1.0, miss
    kept, _ = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN, max_miss=1.0)
    assert np.array_equal(kept, rerouted)
    stopped, blocked = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN,
                                             max_miss=0.5 * miss)
    assert blocked[k] and np.array_equal(stopped, np.where(blocked, 0.0, free))


def test_with_every_joint_at_its_limit_the_default_mapper_stops_the_arm():
    J, q = problem(4)
    free = damped_least_squares(J, np.r_[0.1, 0.0, 0.0, 0.0, 0.1, 0.0], DAMPING)
    V = J @ free
    q = np.where(free > 0, UPPER, LOWER)  # every joint on the side it is asked to move to
    x, blocked = clamped_least_squares(J, V, q, LOWER, UPPER, DAMPING, MARGIN)
    # each re-solve may push the free joints on towards theirs; none ever moves into a limit
    assert np.all((x == 0.0) | ((q == UPPER) & (x < 0)) | ((q == LOWER) & (x > 0)))
    assert blocked.any()


def test_a_joint_near_its_limit_slows_to_reach_the_margin_in_one_step():
    lb, ub, lb_from, ub_from = joint_bounds(np.r_[2.85, np.zeros(N - 1)], np.zeros(N), LOWER,
                                            UPPER, V_MAX, 1e6, DT, MARGIN)
    assert ub[0] == pytest.approx((2.9 - MARGIN - 2.85) / DT) and ub_from[0] == 0
    assert lb[0] == -V_MAX[0] and lb_from[0] == 1
    inside = joint_bounds(np.r_[2.89, np.zeros(N - 1)], np.zeros(N), LOWER, UPPER, V_MAX, 1e6,
                          DT, MARGIN)
    assert inside[1][0] == 0.0  # inside the margin: no further towards the limit


def test_the_velocity_limit_keeps_the_twist_better_than_uniform_scaling():
    J, q = problem(2)
    J[:, 3:] *= 0.05  # a nearly singular arm: a modest twist needs fast joints
    V = np.r_[0.2, -0.1, 0.3, 0.1, 0.05, -0.1]
    x, flags = qp().solve(J, V, q, np.zeros(N), LOWER, UPPER, V_MAX, np.zeros(N))
    assert np.all(np.abs(x) <= V_MAX + 1e-7) and flags[CONSTRAINTS.index("velocity")]
    scaled, limited = limit_joint_velocity(damped_least_squares(J, V, DAMPING), q, LOWER, UPPER,
                                           V_MAX, MARGIN)
    assert limited and np.linalg.norm(J @ x - V) < np.linalg.norm(J @ scaled - V)


def test_the_acceleration_limit_bounds_the_change_from_the_measured_velocity():
    J, q = problem(3)
    v = np.full(N, 0.1)
    V = J @ np.full(N, 1.0)
    x, flags = qp(max_acceleration=3.0).solve(J, V, q, v, LOWER, UPPER, V_MAX, np.zeros(N))
    assert np.all(np.abs(x - v) <= 3.0 * DT + 1e-7) and flags[CONSTRAINTS.index("acceleration")]
    # a joint too fast to stop before its limit: position comes first
    lb, ub, _, _ub_from = joint_bounds(np.r_[2.87, np.zeros(N - 1)], np.r_[1.4, np.zeros(N - 1)],
                                      LOWER, UPPER, V_MAX, 3.0, DT, MARGIN)
    assert lb[0] == ub[0] == pytest.approx(max((2.9 - MARGIN - 2.87) / DT, 0.0))


def test_the_system_alone_with_fixed_inputs_maps_through_the_qp_and_flags_the_bound():
    from tbz_drake.kinematics import IIWA_FLANGE, iiwa_like
    from tbz_drake.systems import EndEffectorTwistToJointVelocity

    plant = iiwa_like().plant
    q = np.array([0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654])
    q[5] = plant.GetPositionUpperLimits()[5] - MARGIN  # joint 6 at its limit's margin
    for mapper in (None, qp(max_acceleration=10.0).qp):
        system = EndEffectorTwistToJointVelocity(plant=plant, frame_E=plant.GetFrameByName(
            IIWA_FLANGE), qp=mapper)
        context = system.CreateDefaultContext()
        system.GetInputPort("state").FixValue(context, np.r_[q, np.zeros(N)])
        for w, v in (([0.0, 0.0, 0.0], [0.0, 0.0, 0.01]), ([0.3, -0.2, 0.1], [0.1, 0.1, -0.2])):
            system.GetInputPort("w_E").FixValue(context, w)
            system.GetInputPort("v_E").FixValue(context, v)
            qdot = system.GetOutputPort("qdot").Eval(context)
            bound = system.GetOutputPort("bound").Eval(context)
            expected, flags = system.solve(q, np.array(w), np.array(v), np.zeros(N))
            assert np.allclose(qdot, expected, atol=1e-12) and np.all(bound == flags)
            assert qdot[5] <= 1e-7  # never further past the margin
    assert bound.sum() >= 1  # the large twist meets a limit


def test_a_bad_mapper_is_refused_with_its_field_named():
    from tbz_drake.scenario import load_scenario

    s = load_scenario(text="{arm: !Simulated {mapper: !Qp {}}}")
    assert s.arm.mapper.solver == Clarabel()
    for text, message in (("{arm: !Simulated {mapper: !Qp {solver: gurobi}}}",
                           r"arm.mapper.solver: must be !Clarabel \{\} or !Osqp \{\}, got "
                           "'gurobi'"),
                          ("{arm: !Simulated {mapper: !Qp {solver: osqp}}}",
                           r"arm.mapper.solver: osqp: a string choice of an earlier form; write "
                           r"arm: !Simulated \{mapper: !Qp \{solver: !Osqp \{\}\}\}"),
                          ("{arm: !Simulated {mapper: !Qp {max_acceleration: -1}}}",
                           "arm.mapper.max_acceleration: must be a positive"),
                          ("{arm: !Simulated {mapper: !Qp {image_margin: 120}}}",
                           "arm.mapper.image_margin: must be from 0 to below 100 px"),
                          ("{arm: !Simulated {mapper: !Qp {view_horizon: 0}}}",
                           "arm.mapper.view_horizon: must be above 0 and at most 5 s"),
                          ("{arm: !Simulated {mapper: !Dls {at_limit: !Halt {}}}}",
                           "arm.mapper.at_limit: unknown type !Halt; choose from "
                           "!RerouteInImageStage, !Reroute or !Stop"),
                          ("{arm: !Simulated {mapper: !Dls {max_acceleration: -1}}}",
                           "arm.mapper.max_acceleration: must be a positive finite number")):
        with pytest.raises(ValueError, match=message):
            load_scenario(text=text)


def test_in_the_optical_axis_turn_the_image_error_never_rises_after_the_hand_over():
    """Issue: with the hard stop (``!Dls {at_limit: !Stop {}}``), joint 6 reaches its margin at
    the hand-over to the precision stage, the mapper stops it, and the RMS image error rises by
    more than 20 px. With the default (in the image stage the stopped joint is taken out and
    the twist solved again without it) and with !Qp it never rises more than 1 px above its
    value at the hand-over, and the run converges."""
    from pathlib import Path

    from tbz_drake.control.refine import STAGES
    from tbz_drake.scenario import load_scenario, merge_scenario
    from tbz_drake.scene import true_image_errors
    from tbz_drake.simulation import simulate

    path = Path(__file__).resolve().parents[2] / "diagrams" / "optical_axis_rotation.yaml"
    rises = {}
    for mapper in ("!Dls {}", "!Dls {at_limit: !Stop {}}", "!Qp {}"):
        s = merge_scenario(load_scenario(path), f"{{arm: !Simulated {{mapper: {mapper}}}}}")
        results = simulate(scenario=s)
        rms = np.sqrt(np.mean(true_image_errors(s, results["q"]) ** 2, axis=1))
        k = int(np.argmax(np.asarray(results["stage"]) == STAGES.index("image")))
        rises[mapper] = rms[k:].max() - rms[k]
        assert results["final"]["converged"], mapper
        assert results["mapper_bound_frames"]["position"] > 0, mapper
    assert rises["!Qp {}"] <= 1.0 and rises["!Dls {}"] <= 1.0, rises
    assert rises["!Dls {at_limit: !Stop {}}"] > 20.0, rises


def test_the_mapper_reroutes_only_where_its_at_limit_choice_says():
    """The system alone, a joint at its margin: ``!Stop`` and an unconnected or 0 ``stage``
    under ``!RerouteInImageStage`` give the hard stop; ``!Reroute`` and ``stage`` 1 give the
    rerouted velocity, which keeps more of the twist."""
    from pydrake.multibody.tree import JacobianWrtVariable
    from pydrake.systems.framework import DiagramBuilder

    from tbz_drake.arms.chain import Dls, Reroute, Stop, add_twist_to_arm
    from tbz_drake.kinematics import IIWA_FLANGE, iiwa_like

    kinematics = iiwa_like()
    plant = kinematics.plant
    q = np.array([0.2, 0.5, -0.3, -1.2, 0.4, 1.0, 0.3])
    w_E, v_E = np.array([0.0, 0.3, 0.1]), np.array([0.05, 0.0, -0.02])
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    frame = plant.GetFrameByName(IIWA_FLANGE)
    J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, np.zeros(3),
                                          plant.world_frame(), frame)
    free = damped_least_squares(J, np.r_[w_E, v_E], DAMPING)
    k = int(np.argmax(np.abs(free)))
    upper, lower = plant.GetPositionUpperLimits(), plant.GetPositionLowerLimits()
    q[k] = upper[k] - 0.01 if free[k] > 0 else lower[k] + 0.01
    plant.SetPositions(context, q)  # the Jacobian where the mapper sees the arm
    J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame, np.zeros(3),
                                          plant.world_frame(), frame)

    def qdot(mapper, stage=None):
        builder = DiagramBuilder()
        ports = add_twist_to_arm(builder, control_plant=plant, frame_E=frame, q0=q,
                                 mapper=mapper)
        diagram = builder.Build()
        root = diagram.CreateDefaultContext()
        system = ports.mapper
        ctx = system.GetMyContextFromRoot(root)
        system.GetInputPort("w_E").FixValue(ctx, w_E)
        system.GetInputPort("v_E").FixValue(ctx, v_E)
        system.GetInputPort("state").FixValue(ctx, np.r_[q, np.zeros(7)])
        if stage is not None:
            ports.inputs["stage"].FixValue(ctx, [stage])
        return system.GetOutputPort("qdot").Eval(ctx), ("stage" in ports.inputs)

    stopped, has_stage = qdot(Dls(at_limit=Stop()))
    assert not has_stage and stopped[k] == 0.0
    default, has_stage = qdot(Dls())
    assert has_stage and np.array_equal(default, stopped)  # unconnected: the hard stop
    assert np.array_equal(qdot(Dls(), stage=0.0)[0], stopped)
    rerouted = qdot(Dls(), stage=1.0)[0]
    assert np.array_equal(qdot(Dls(at_limit=Reroute()))[0], rerouted)
    V = np.r_[w_E, v_E]
    assert rerouted[k] == 0.0
    assert np.linalg.norm(J @ rerouted - V) < np.linalg.norm(J @ stopped - V)


@pytest.mark.slow
def test_a_tilted_trial_held_at_a_limit_by_the_qp_hands_over_and_converges():
    """Trial 189 of the 200-trial ``--tilt 35`` sweep: under the paper's laws joint 6 reaches
    its margin at 2.0 s and the QP holds it there, about 53 px from the desired image. The
    precision stage sees the error stall, takes over, and the image law leads the arm away from
    the limit to the best image (docs/design.md section 15)."""
    from pathlib import Path

    from tbz_drake.app.sweep.execution import trial_scenario
    from tbz_drake.app.sweep.sampling import SweepConfig, make_tasks
    from tbz_drake.control.refine import STAGES
    from tbz_drake.scenario import load_scenario, merge_scenario
    from tbz_drake.simulation import simulate

    path = Path(__file__).resolve().parents[2] / "diagrams" / "teach_by_zooming.yaml"
    s = merge_scenario(load_scenario(path), "{arm: !Simulated {mapper: !Qp {}}}")
    task = next(t for t in make_tasks(s, SweepConfig(runs=190, controllers=("tbz",), tilt=35.0))
            if t["trial"] == 189)
    results = simulate(scenario=trial_scenario(task))
    t, stage = np.asarray(results["t"]), np.asarray(results["stage"])
    first = t[np.argmax(stage == STAGES.index("image"))]
    assert results["mapper_bound_frames"]["position"] > 0  # the limit held the arm
    assert 2.5 < first < 5.0, first  # a stall of 1 s after the limit, not the 40 px switch
    assert results["final"]["converged"], results["final"]["verdict"]
    error = np.asarray(results["final"]["pixel_error"])
    assert error.max() < 3.0, error


@pytest.mark.parametrize("solver", [Clarabel(), Osqp()])
def test_a_feature_at_the_border_stays_inside_the_image_and_the_visibility_row_is_flagged(
        solver):
    """The visibility rows alone: one feature 2 px inside the margin, and a twist whose damped
    least squares carries it 6 px past it in one step; the QP's step stops it at the margin,
    flags visibility and nothing else, and tracks the twist otherwise."""
    from tbz_drake.control.joint_qp import feature_depths, visibility_rows
    from tbz_drake.kinematics import IIWA_FLANGE, iiwa_like
    from tbz_drake.scenario import load_scenario
    from tbz_drake.systems import EndEffectorTwistToJointVelocity
    from tbz_drake.systems.twist_to_joint_velocity import ImageBounds
    from tbz_drake.vision.markers import plane_layout

    s = load_scenario(text="{}")
    margin = 15.0
    image = ImageBounds(A_hat=s.A_hat.matrix(), X_EC_hat=s.X_EC_hat.matrix(),
                        width=s.image_width, height=s.image_height, margin=margin,
                        layout=plane_layout(s.target.markers_T), Z1=s.Z1_star_hat, horizon=DT)
    plant = iiwa_like().plant
    system = EndEffectorTwistToJointVelocity(
        plant=plant, frame_E=plant.GetFrameByName(IIWA_FLANGE),
        qp=JointVelocityQp(max_acceleration=1e6, control_period=DT, solver=solver, image=image))
    q = np.asarray(s.arm.q0)
    edge = s.image_width - margin
    p = np.array([[edge - 2.0, 240.0], [300.0, 200.0], [340.0, 300.0], [260.0, 280.0]])
    valid = np.ones(4)
    # The twist: the flange motion that moves feature 0 straight right, 8 px in one step.
    J = system_jacobian(plant, q)
    G, _ = visibility_rows(J, p, feature_depths(p, image.layout, image.Z1), image.A_hat,
                           image.X_EC_hat, image.width, image.height, margin, DT)
    x_dir = np.linalg.pinv(G[:1]) @ [8.0]  # G's first row: feature 0's u after one step
    V = J @ x_dir
    context = system.CreateDefaultContext()
    system.GetInputPort("state").FixValue(context, np.r_[q, np.zeros(N)])
    system.GetInputPort("w_E").FixValue(context, V[:3])
    system.GetInputPort("v_E").FixValue(context, V[3:])
    system.GetInputPort("pixels").FixValue(context, p.ravel())
    system.GetInputPort("valid").FixValue(context, valid)
    qdot = system.GetOutputPort("qdot").Eval(context)
    flags = system.GetOutputPort("bound").Eval(context)
    dls = damped_least_squares(J, V, DAMPING)
    u_dls, u_qp = p[0, 0] + G[0] @ dls, p[0, 0] + G[0] @ qdot
    assert u_dls > edge + 5.0  # unconstrained, the feature would leave the margin
    assert u_qp <= edge + 1e-3 and u_qp >= edge - 0.5  # held at the margin, not short of it
    assert list(flags) == [0.0, 0.0, 0.0, 1.0], dict(zip(CONSTRAINTS, flags, strict=False))
    # Without the pixels connected there are no rows: the step is damped least squares.
    bare = system.CreateDefaultContext()
    system.GetInputPort("state").FixValue(bare, np.r_[q, np.zeros(N)])
    system.GetInputPort("w_E").FixValue(bare, V[:3])
    system.GetInputPort("v_E").FixValue(bare, V[3:])
    assert not system.GetOutputPort("bound").Eval(bare).any()
    # An invalid feature has no row of its own.
    system.GetInputPort("valid").FixValue(context, [0.0, 1.0, 1.0, 1.0])
    assert not system.GetOutputPort("bound").Eval(context)[CONSTRAINTS.index("visibility")]


def system_jacobian(plant, q):
    from pydrake.multibody.tree import JacobianWrtVariable

    from tbz_drake.kinematics import IIWA_FLANGE

    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    E = plant.GetFrameByName(IIWA_FLANGE)
    return plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, E, np.zeros(3),
                                             plant.world_frame(), E)


def test_the_visibility_rows_predict_the_pixel_motion_of_a_small_step():
    """``visibility_rows``' pixel velocity against the camera model: a small joint step, the
    true pixels before and after (exact intrinsics, camera pose and depths), and the rows'
    prediction agree to first order."""
    from tbz_drake.control.joint_qp import visibility_rows
    from tbz_drake.kinematics import IIWA_FLANGE, iiwa_like
    from tbz_drake.scenario import load_scenario

    s = load_scenario(text="{}")
    plant = iiwa_like().plant
    context = plant.CreateDefaultContext()
    E = plant.GetFrameByName(IIWA_FLANGE)
    X_EC, A = s.X_EC.matrix(), s.A.matrix()
    P_W = np.array([[0.55, 0.02, 0.05], [0.6, -0.03, 0.0], [0.58, 0.05, -0.04]])

    def pixels(q):
        plant.SetPositions(context, q)
        X_WC = plant.CalcRelativeTransform(context, plant.world_frame(), E).GetAsMatrix4() @ X_EC
        P_C = (np.linalg.inv(X_WC) @ np.c_[P_W, np.ones(3)].T)[:3].T
        uv = (A @ (P_C / P_C[:, 2:]).T).T[:, :2]
        return uv, P_C[:, 2]

    q = np.asarray(s.arm.q0)
    p, Z = pixels(q)
    assert np.all(Z > 0)
    x = np.random.default_rng(0).normal(size=N) * 0.3
    G, _h = visibility_rows(system_jacobian(plant, q), p, Z, A, X_EC, s.image_width,
                           s.image_height, 0.0, DT)
    moved, _ = pixels(q + DT * x)
    predicted = p.ravel() + G[: 2 * len(p)] @ x
    step = np.abs(moved.ravel() - p.ravel()).max()
    assert step > 2.0  # a step that moves the pixels
    assert np.abs(predicted - moved.ravel()).max() < 0.05 * step


@pytest.mark.parametrize("n", [4, 16])
def test_the_mappers_visibility_rows_are_the_reference_functions(n):
    """``VisibilityRows`` (what the mapper calls each tick, its constants computed once) gives
    the rows of ``visibility_rows`` at the depths of ``feature_depths``, with features unseen."""
    from tbz_drake.control.joint_qp import VisibilityRows, feature_depths, visibility_rows

    rng = np.random.default_rng(n)
    A_hat = np.array([[900.0, -20.0, 330.0], [0.0, 860.0, 250.0], [0.0, 0.0, 1.0]])
    X_EC = np.eye(4)
    X_EC[:3, 3] = [0.01, -0.02, 0.05]
    layout = rng.uniform(-0.05, 0.05, size=(n, 2))
    # The plate 0.7 m away, tilted, seen through the true intrinsics A_hat.
    c, s_ = np.cos(0.3), np.sin(0.3)
    R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])
    P = (R @ np.c_[layout, np.zeros(n)].T).T + np.array([0.01, 0.02, 0.7])
    p = ((A_hat @ (P / P[:, 2:]).T).T)[:, :2]
    J = rng.normal(size=(6, N))
    rows = VisibilityRows(A_hat=A_hat, X_EC=X_EC, layout=layout, Z1=0.6, width=640,
                          height=480, margin=30.0, horizon=0.1)
    for seen in (np.ones(n, bool), np.arange(n) != 1):
        G, h = rows(J, p, seen)
        Z = feature_depths(p[seen], layout[seen], 0.6, A_hat)
        if seen.all():
            assert np.allclose(Z, P[:, 2], rtol=1e-6)  # metric depths, exact for exact A_hat
        G_ref, h_ref = visibility_rows(J, p[seen], Z, A_hat, X_EC, 640, 480, 30.0, 0.1)
        assert G.shape == (4 * seen.sum(), N)
        assert np.allclose(G, G_ref, rtol=1e-9, atol=1e-9) and np.allclose(h, h_ref)


def test_the_camera_twist_matrix_is_eq_31():
    """``end_effector_to_camera_twist`` is the matrix of ``camera_twist_from_end_effector_twist``
    (eq. 31), with the camera twist ordered ``[v_C; w_C]`` as the interaction matrix takes it."""
    from tbz_drake.control.joint_qp import end_effector_to_camera_twist
    from tbz_drake.control.translation import camera_twist_from_end_effector_twist
    from tbz_drake.scenario import load_scenario

    X_EC = load_scenario(text="{}").X_EC_hat.matrix()
    X_EC[:3, 3] = [0.02, -0.01, 0.07]
    rng = np.random.default_rng(5)
    for _ in range(3):
        w_E, v_E = rng.normal(size=3), rng.normal(size=3)
        w_C, v_C = camera_twist_from_end_effector_twist(w_E, v_E, X_EC)
        assert np.allclose(end_effector_to_camera_twist(X_EC) @ np.r_[w_E, v_E], np.r_[v_C, w_C],
                           atol=1e-12)
