"""The fused ``!Tbz`` controller (one system, the default) against the chain of systems: the same
math, so the same closed-loop run; and its state lives in the Context."""

import dataclasses

import numpy as np
import pytest
from conftest import run_quietly, scenario_of
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.control.fused import OUTPUT_SIZE, OUTPUTS, FusedTick, output_slices
from tbz_drake.controllers.tbz import Chain, Fused
from tbz_drake.scenario import Scenario
from tbz_drake.signals import STATUS

#: Logged series that both structures must give alike.
SERIES = ("w_E", "v_E", "e_w", "e_v", "q", "features_in_use", "stage", "z1_star_hat")
#: Marker 1 (point 1) and 5 hidden over 1.5-2.5 s on the 16-feature grid.
HIDDEN = ("camera: !Ideal {faults: [{marker: 1, start: 1.5, end: 2.5}, "
          "{marker: 5, start: 1.5, end: 2.5}]}")


def with_structure(scenario, structure):
    return dataclasses.replace(scenario, controller=dataclasses.replace(
        scenario.controller, structure=structure))


def assert_same_run(fused, chain):
    for key in SERIES:
        if key in chain:
            a, b = np.asarray(fused[key], float), np.asarray(chain[key], float)
            assert a.shape == b.shape, key
            assert np.allclose(a, b, rtol=0.0, atol=1e-9), (key, np.abs(a - b).max())
    assert fused["intervals"] == chain["intervals"]
    assert fused["final"]["converged"] == chain["final"]["converged"]


@pytest.mark.parametrize("text, path", [
    ("{duration: 8.0}", None),
    ("{teacher: !Showing {}, duration: 6.0, Z1_star_hat: 1.2, "
     "controller: !Tbz {depth: !AdaptiveDepth {}}}", None),
    ("{teacher: !Showing {}, duration: 5.0, camera: !Ideal {noise_px: 1.0}}", None),
    (f"{{duration: 4.0, {HIDDEN}}}", "many_features.yaml"),
    pytest.param("{teacher: !Showing {}, duration: 6.0, controller: !Tbz {rotation: "
                 "!VanishingPoints {}, refine: !NoRefine {}}}", None, marks=pytest.mark.slow),
])
def test_the_fused_controller_runs_as_the_chain_of_systems(text, path):
    scenario = scenario_of(text, path)
    assert isinstance(scenario.controller.structure, Fused)
    fused = run_quietly(scenario)
    chain = run_quietly(with_structure(scenario, Chain()))
    assert_same_run(fused, chain)
    if path:  # the occlusion: point 1 hidden, predicted, and every feature back
        in_use = np.asarray(fused["features_in_use"])
        t = np.asarray(fused["t"])
        assert set(in_use[(t > 1.6) & (t < 2.4)]) == {14} and set(in_use[t > 2.6]) == {16}


def test_a_second_simulation_of_one_diagram_repeats_the_first():
    built = build_diagram(scenario_of("{duration: 3.0}"))
    tick = built.controller.diagram.GetSubsystemByName("tbz_controller")
    finals = []
    for _ in range(2):
        simulator = Simulator(built.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(3.0)
        context = tick.GetMyContextFromRoot(simulator.get_context())
        finals.append(tick.get_output_port().Eval(context).copy())
    assert finals[0][output_slices()["status"]] == STATUS["ok"]
    assert np.array_equal(finals[0], finals[1])


def test_the_state_starts_waiting_and_the_outputs_lead_it():
    s = Scenario()
    tick = FusedTick(num_markers=4, A_hat=s.A_hat.matrix(), R_EC_hat=np.eye(3),
                     p_EC_hat=np.zeros(3), Z1_star_hat=0.6)
    state = tick.initial_state()
    out = output_slices()
    assert [name for name, _ in OUTPUTS][:2] == ["w_E", "v_E"]
    assert state[out["status"]] == STATUS["waiting_for_desired_image"]
    assert state[out["z1_star_hat"]] == 0.6 and state[out["caution"]] == 1.0
    assert tick.size == OUTPUT_SIZE + 4  # the outputs and the held normal
    # Not recorded: nothing moves, nothing is read.
    after = tick.step(state, None, None, None, 0.0)
    assert np.array_equal(after, state)
    # Recorded, with 4 visible features at the desired image: ok, no twist.
    p = np.array([[300.0, 200.0], [340.0, 200.0], [340.0, 240.0], [300.0, 240.0]]).ravel()
    after = tick.step(state, p, np.ones(4), p, 1.0)
    assert after[out["status"]] == STATUS["ok"] and after[out["features_in_use"]] == 4
    assert np.allclose(after[:12], 0.0, atol=1e-12)
    # A hidden one of 4 stops the tick.
    lost = tick.step(after, p, np.array([1.0, 0.0, 1.0, 1.0]), p, 1.0)
    assert lost[out["status"]] == STATUS["features_lost"] and lost[out["features_in_use"]] == 0


def test_the_precision_stage_needs_a_layout_of_every_feature():
    s = Scenario()
    with pytest.raises(ValueError, match="layout: the precision stage needs 4 points"):
        FusedTick(num_markers=4, A_hat=s.A_hat.matrix(), R_EC_hat=np.eye(3),
                  p_EC_hat=np.zeros(3), Z1_star_hat=0.6, refine=s.controller.refine,
                  layout=np.zeros((3, 2)))


def test_a_tick_with_no_new_frame_holds_the_twist_and_does_without_the_measurement():
    """Over a link (``frame_time`` connected) a tick whose frame is the last one's holds the
    controller's state; a probe's motion alone is not held; and the precision stage runs as
    with the model's Jacobian."""
    from tbz_drake.controllers.base import Calibration
    from tbz_drake.controllers.tbz import Tbz
    from tbz_drake.scene import marker_positions, onboard_camera_pose
    from tbz_drake.signals import YES
    from tbz_drake.vision.camera import project_points

    s = Scenario()
    socket = Tbz().build(Calibration.of(s)._replace(over_link=True))
    assert socket.inputs[-1] == "frame_time"
    assert "frame_time" not in Tbz().build(Calibration.of(s)).inputs
    system = socket.diagram.GetSubsystemByName("tbz_controller")
    context = system.CreateDefaultContext()
    p_star = project_points(marker_positions(s), onboard_camera_pose(
        s, np.asarray(s.arm.q0) + 0.01), s.A.matrix())[0].ravel()
    pixels = project_points(marker_positions(s), onboard_camera_pose(s, s.arm.q0),
                            s.A.matrix())[0].ravel()
    for name, value in (("pixels", pixels), ("valid", np.ones(4)), ("p_star", p_star),
                        ("recorded", [YES]), ("X_WE", np.eye(4).ravel()),
                        ("frame_time", [0.0])):
        system.GetInputPort(name).FixValue(context, value)

    def tick():
        context.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(context))
        return np.array(system.get_output_port().Eval(context))

    first = tick()
    w = output_slices()["w_E"]
    assert np.linalg.norm(first[w]) > 0
    np.testing.assert_array_equal(tick(), first)  # the same frame: held
    system.GetInputPort("frame_time").FixValue(context, [1.0 / 30.0])
    assert not np.array_equal(tick(), first)  # a new frame: a tick
    fused = system.tick
    np.testing.assert_array_equal(fused.hold(first), first)  # not probing: the twist is held
    probing = first.copy()
    memory = probing[fused._stage_memory]
    memory[2 * fused.num_markers + 8 + fused.stage.fit._probe] = 1.0  # a probe's first frame
    probing[fused._stage_memory] = memory
    held = fused.hold(probing)
    assert not held[w].any() and not held[output_slices()["v_E"]].any()
    v = output_slices()["v_E"]
    held[w], held[v] = probing[w], probing[v]
    np.testing.assert_array_equal(held, probing)  # the rest is held
