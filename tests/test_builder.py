"""The whole diagram with ideal cameras: named subsystems and the controller socket, closed
loops, and a second simulation of one diagram that equals the first."""

import numpy as np
import pytest
from conftest import DIAGRAMS, run_quietly, scenario_of
from pydrake.geometry import StartMeshcat
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.controllers.socket import SOCKET
from tbz_drake.geometry import pose_error
from tbz_drake.kinematics import iiwa_like
from tbz_drake.scenario import Scenario


def test_every_subsystem_is_named():
    built = build_diagram(Scenario())
    diagram = built.diagram
    assert diagram.get_name() == "teach_by_zooming"
    for name in ("fixed_camera", "onboard_camera", "desired_image", "controller",
                 "twist_to_joint_velocity", "joint_velocity_integrator", "arm_controller",
                 "plant", "scene_graph"):
        assert diagram.HasSubsystemNamed(name), name
    controller = diagram.GetSubsystemByName("controller")
    assert controller is built.controller.diagram
    # The default !Tbz is one fused system, its outputs split in C++.
    assert {s.get_name() for s in controller.GetSystems()} == {"tbz_controller", "tick_outputs"}
    chain = build_diagram(scenario_of("{controller: !Tbz {structure: !Chain {}}}")).diagram
    chain_controller = chain.GetSubsystemByName("controller")
    for name in ("homography_estimator", "rotation_controller", "translation_controller",
                 "precision_stage"):
        assert chain_controller.HasSubsystemNamed(name), name
    tbs = build_diagram(scenario_of("{teacher: !Showing {}}")).diagram
    assert tbs.get_name() == "teach_by_showing"
    assert tbs.HasSubsystemNamed("teach_camera") and not tbs.HasSubsystemNamed("fixed_camera")


@pytest.mark.parametrize("text, optional", [
    ("", ("stage",)),
    ("{controller: !Tbz {refine: !NoRefine {}, depth: !AdaptiveDepth {}}}",
     ("z1_star_hat", "caution")),
    ("{controller: !Ibvs {}}", ()),
])
def test_the_builder_wires_and_logs_exactly_the_ports_the_controller_exports(text, optional):
    built = build_diagram(scenario_of(text))
    socket = built.controller
    assert socket.outputs == (*SOCKET.outputs, *optional)
    assert set(built.log_slices) == {*socket.outputs, "pixels", "p_star", "state", "mapper_bound",
                                     "backing_out"}  # the default recovery's flag
    connected = {(system.get_name(), int(index))
                 for system, index in built.diagram.connection_map()}
    for name in socket.inputs:  # every input the controller exports is wired
        assert ("controller", int(socket.input(name).get_index())) in connected, name
    assert socket.diagram.num_input_ports() == len(socket.inputs)
    # the mapper's stage input, where the controller has a stage (it reroutes in the image law)
    stage = built.socket.inputs["stage"]
    assert (("twist_to_joint_velocity", int(stage.get_index())) in connected) == (
        "stage" in socket.outputs)
    from tbz_drake.scenario import merge_scenario

    held = build_diagram(merge_scenario(scenario_of(text), "{recovery: !Hold {}}"))
    assert "backing_out" not in held.log_slices


# The paper's controller (refine: !NoRefine): its errors e_w, e_v are what it drives to zero.
@pytest.fixture(scope="module")
def tbs():
    return run_quietly(scenario_of(
        "{teacher: !Showing {}, duration: 20.0, controller: !Tbz {refine: !NoRefine {}}}"))


@pytest.fixture(scope="module")
def tbz():
    return run_quietly(scenario_of("{duration: 20.0, controller: !Tbz {refine: !NoRefine {}}}"))


@pytest.fixture(scope="module")
def tbs_refined():
    return run_quietly(scenario_of("{teacher: !Showing {}, duration: 20.0}"))


@pytest.mark.parametrize("run_name", ["tbs", "tbs_refined"])
def test_teach_by_showing_returns_to_the_teach_pose(run_name, request):
    tbs = request.getfixturevalue(run_name)
    distance, angle = pose_error(np.array(tbs["final"]["X_WC"]),
                                 np.array(tbs["truth"]["X_WC_teach"]))
    assert distance < 1e-3
    assert np.degrees(angle) < 0.1
    assert tbs["final"]["converged"] and tbs["final"]["status"] == "ok"
    assert max(tbs["final"]["pixel_error"]) < 0.01


def test_vanishing_points_in_teach_by_showing_return_to_the_teach_pose():
    scenario = scenario_of("{teacher: !Showing {}, controller: !Tbz {rotation: "
                           "!VanishingPoints {}}}")
    built = build_diagram(scenario)
    assert built.plant.HasModelInstanceNamed("vp_rig")
    assert built.controller.inputs[-2:] == ("vanishing_points", "q_star")
    results = run_quietly(scenario, built=built)
    distance, angle = pose_error(np.array(results["final"]["X_WC"]),
                                 np.array(results["truth"]["X_WC_teach"]))
    assert distance < 1e-3 and np.degrees(angle) < 0.1
    assert results["final"]["converged"]


def test_teach_by_zooming_reaches_the_equilibrium(tbz):
    final = tbz["final"]
    assert np.linalg.norm(final["e_w"]) < 1e-5
    assert np.linalg.norm(final["e_v"]) < 1e-5
    assert final["pixel_error"][0] < 0.01
    # The other markers keep the residual of an image the on-board camera cannot reproduce
    # (docs/design.md section 5); with the target facing the fixed camera it is about 1-2 px.
    assert max(final["pixel_error"][1:]) < 2.0
    assert 0.0 < tbz["truth"]["realizability_residual_px"] < 1.0
    assert tbz["truth"]["beta0"] > 0.0


@pytest.mark.parametrize("run_name", ["tbs", "tbz"])
def test_errors_decay_exponentially(run_name, request):
    results = request.getfixturevalue(run_name)
    t = np.array(results["t"])
    for key in ("e_w", "e_v"):
        e = np.linalg.norm(np.array(results[key]), axis=1)
        window = (t > 1.5) & (e > 1e-8)  # after the teach step, above the noise floor
        assert window.sum() > 0.6 * len(t)  # most of the run
        slope = np.polyfit(t[window], np.log(e[window]), 1)[0]
        assert slope < -0.5, key


@pytest.mark.parametrize("run_name", ["tbs", "tbz"])
def test_arm_limits_hold(run_name, request):
    results = request.getfixturevalue(run_name)
    plant = iiwa_like().plant
    q, qdot = np.array(results["q"]), np.array(results["qdot"])
    assert np.all(q <= plant.GetPositionUpperLimits()) and np.all(
        q >= plant.GetPositionLowerLimits())
    assert np.all(np.abs(qdot) <= plant.GetVelocityUpperLimits())


def in_the_hysteresis_band():
    """Teach by showing from a start about 60 px RMS from the goal: inside the precision
    stage's band (40-80 px), where a stage left switched on by an earlier simulation would
    change the run."""
    s = Scenario()
    shown = scenario_of("{teacher: !Showing {}}")
    q_teach = shown.teacher.teach_positions(shown)
    q0 = q_teach + 0.45 * (np.asarray(s.arm.q0) - q_teach)
    return scenario_of(f"{{teacher: !Showing {{}}, duration: 4.0, "
                       f"arm: {{q0: {[float(x) for x in q0]}}}}}")


def test_a_second_simulation_of_one_diagram_equals_a_fresh_diagrams():
    from tbz_drake.scene import true_image_errors

    s = in_the_hysteresis_band()
    assert 40.0 < np.sqrt(np.mean(true_image_errors(s, [s.arm.q0]) ** 2)) < 80.0
    built = build_diagram(s)
    first = run_quietly(s, built=built)
    second = run_quietly(s, built=built)  # the same diagram, a fresh context
    fresh = run_quietly(s)  # a new diagram
    assert np.asarray(first["stage"])[-1] == 1.0  # the first run did switch
    for key in ("w_E", "v_E", "q", "stage", "e_w"):
        np.testing.assert_array_equal(second[key], fresh[key], err_msg=key)
        np.testing.assert_array_equal(first[key], fresh[key], err_msg=key)
    # And after Simulator.reset_context, in place.
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(s.duration)
    _, once = built.logs(simulator.get_context())
    simulator.reset_context(built.diagram.CreateDefaultContext())
    simulator.Initialize()
    simulator.AdvanceTo(s.duration)
    _, again = built.logs(simulator.get_context())
    for key in once:
        np.testing.assert_array_equal(once[key], again[key], err_msg=key)
    np.testing.assert_array_equal(again["state"][:, :7], np.asarray(fresh["q"]))


@pytest.mark.parametrize("mapper", ["!Dls {}", "!Qp {}"])
def test_the_mapper_solves_once_a_control_tick_and_logs_the_flags_it_applied(mapper,
                                                                             monkeypatch):
    """The logger reads the mapper's bound flags through a ZeroOrderHold sampled with the joint
    velocity, so it never solves the mapper again (it did at about one tick in four), and the
    flags it logs are those of the velocity the arm was given."""
    from tbz_drake.systems.twist_to_joint_velocity import EndEffectorTwistToJointVelocity

    applied, original = [], EndEffectorTwistToJointVelocity.solve

    def counting(self, *args, **kwargs):
        result = original(self, *args, **kwargs)
        applied.append(np.array(result[1], float))
        return result

    monkeypatch.setattr(EndEffectorTwistToJointVelocity, "solve", counting)
    s = scenario_of(f"{{duration: 4.0, arm: !Simulated {{mapper: {mapper}}}}}")
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(s.duration)
    t, series = built.logs(simulator.get_context())
    ticks = round(s.duration * s.arm.control_rate_hz) + 1
    assert len(applied) <= ticks, (len(applied), ticks)
    logged = series["mapper_bound"]
    assert len(logged) == len(t) and np.all((logged == 0.0) | (logged == 1.0))
    # As for every output that a frame's update sets, the log's sample at tick k (taken before
    # that tick's updates) holds what tick k - 1 set: the flags of the velocity held since.
    np.testing.assert_array_equal(logged[0], 0.0)
    np.testing.assert_array_equal(logged[1:], np.asarray(applied[:len(logged) - 1]))
    if mapper == "!Qp {}":  # the QP's visibility rows bind in the first frames here
        assert logged[:, 3].any()


def test_meshcat_is_accepted():
    meshcat = StartMeshcat()
    results = run_quietly(scenario_of("{teacher: !Showing {}, duration: 0.2}"), meshcat=meshcat)
    assert len(results["t"]) > 3
    assert meshcat.web_url().startswith("http://")


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.name)
def test_every_scenario_file_in_diagrams_loads_and_builds(path):
    scenario = scenario_of(path=path)
    # An arm over LCM is built on a bus of this process, from its expected start.
    built = build_diagram(scenario, offline=True)
    expected = {"teach_by_zooming": "fixed_camera", "teach_by_showing": "teach_camera"}
    assert built.diagram.HasSubsystemNamed(
        expected[built.diagram.get_name().removesuffix("_over_lcm")])


def test_convergence_bounds_default_by_camera_and_can_be_set():
    assert Scenario().convergence_thresholds() == (1e-4, 1e-4)
    assert scenario_of("{camera: !Rendered {}}").convergence_thresholds() == (1e-2, 2e-3)
    assert scenario_of("{converged_e_w: 3e-3}").convergence_thresholds() == (3e-3, 1e-4)
    assert scenario_of("{camera: !Ideal {noise_px: 0.5}}").settled_bound() == pytest.approx(1e-2)
    assert scenario_of("{camera: !Ideal {quantize: true}}").settled_bound() == 2e-3


def test_on_a_tilted_target_the_default_lands_at_the_best_pose_and_the_paper_alone_does_not():
    default = run_quietly(scenario_of(path="tilted_target.yaml"))
    paper = run_quietly(scenario_of("{controller: !Tbz {refine: !NoRefine {}}}",
                                    "tilted_target.yaml"))
    best = default["truth"]["realizability_residual_px"]

    def rms(results):
        return float(np.sqrt(np.mean(np.square(results["final"]["pixel_error"]))))

    assert default["final"]["converged"], default["final"]["verdict"]
    assert rms(default) < 1.05 * best
    assert rms(paper) > 3.0 * best
    assert "joint 6 at its limit" in paper["final"]["reason"]
