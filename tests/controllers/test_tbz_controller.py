"""``controller: !Tbz``: its config type's checks and choices, the Diagram it builds, and the
adaptive depth in the closed loop."""

import numpy as np
import pytest
from conftest import run_quietly, scenario_of

from tbz_drake.controllers.base import Calibration
from tbz_drake.controllers.socket import SOCKET
from tbz_drake.controllers.tbz import (
    AdaptiveDepth,
    Chain,
    FixedDepth,
    ImageRefine,
    MeasuredJacobian,
    ModelJacobian,
    NoRefine,
    Tbz,
    VanishingPoints,
)
from tbz_drake.scenario import Scenario


@pytest.mark.parametrize("text, match", [
    ("{controller: !Tbz {gains: {k_n0: 0}}}", r"controller\.gains\.k_n0: must be a positive"),
    ("{controller: !Tbz {refine: !ImageRefine {release_px: 10}}}",
     r"controller\.refine\.release_px: must exceed switch_px"),
    ("{controller: !Tbz {refine: !Off {}}}",
     r"controller\.refine: unknown type !Off; choose from !ImageRefine or !NoRefine"),
    ("{controller: !Tbz {depth: !AdaptiveDepth {band: 1.0}}}",
     r"controller\.depth\.band: must be a finite number above 1"),
    ("{controller: !Tbz {depth: !AdaptiveDepth {noise: 0}}}", r"controller\.depth\.noise"),
    ("{controller: !Tbz {depth: !AdaptiveDepth {caution: -1}}}", r"controller\.depth\.caution"),
    ("{controller: !Tbz {depth: !AdaptiveDepth {gain: 1}}}",
     r"controller\.depth\.gain: unknown field of !AdaptiveDepth"),
    ("{controller: !Tbz {rotation: !Planar {normal_policy: best}}}",
     r"controller\.rotation\.normal_policy: must be !PriorNormal \{\}, !FirstNormal \{\} or "
     r"!ReestimatedNormal \{\}, got 'best'"),
    ("{controller: !Tbz {rotation: !Planar {normal: !ReestimatedNormal {threshold: -1}}}}",
     r"controller\.rotation\.normal\.threshold: must be a positive finite number, got -1"),
    ("{controller: !Tbz {rotation: !VanishingPoints {}}}",
     r"controller\.rotation: !VanishingPoints is invalid in teach by zooming"),
    ("{controller: {depth: adaptive}}",
     r"controller\.depth: expected one of !FixedDepth or !AdaptiveDepth"),
    ("{controller: !Tbz {refine: !ImageRefine {jacobian: !MeasuredJacobian {probe_px: 0}}}}",
     r"controller\.refine\.jacobian\.probe_px: must be a positive finite number"),
    ("{controller: !Tbz {refine: !ImageRefine {jacobian: !MeasuredJacobian {probes: 0}}}}",
     r"controller\.refine\.jacobian\.probes: must be a whole number >= 1"),
    ("{controller: !Tbz {refine: !ImageRefine {jacobian: !Guess {}}}}",
     r"controller\.refine\.jacobian: unknown type !Guess; choose from !MeasuredJacobian or "
     r"!ModelJacobian"),
])
def test_bad_tbz_settings_are_named(text, match):
    with pytest.raises(ValueError, match=match):
        scenario_of(text)


def test_the_defaults_are_the_precision_stage_and_the_fixed_depth():
    c = Scenario().controller
    assert isinstance(c, Tbz) and isinstance(c.depth, FixedDepth)
    assert isinstance(c.refine, ImageRefine) and isinstance(c.refine.jacobian, MeasuredJacobian)
    assert c.refine.measured_jacobian() is c.refine.jacobian
    assert ImageRefine(jacobian=ModelJacobian()).measured_jacobian() is None
    assert not c.verdict_by_errors and c.vanishing_point_rig() is None
    assert Tbz(refine=NoRefine()).verdict_by_errors
    assert Tbz(rotation=VanishingPoints()).vanishing_point_rig() == VanishingPoints().X_WV


FUSED = {"tbz_controller", "tick_outputs"}
MODEL = ImageRefine(jacobian=ModelJacobian())


@pytest.mark.parametrize("config, inputs, outputs, systems", [
    (Tbz(), ("X_WE",), ("stage",), FUSED),
    (Tbz(refine=MODEL), (), ("stage",), FUSED),
    (Tbz(refine=NoRefine()), (), (), FUSED),
    (Tbz(depth=AdaptiveDepth()), ("X_WE",), ("stage", "z1_star_hat", "caution"), FUSED),
    (Tbz(rotation=VanishingPoints(), refine=NoRefine()), ("vanishing_points", "q_star"), (),
     FUSED),
    (Tbz(structure=Chain()), ("X_WE",), ("stage",),
     {"homography_estimator", "rotation_controller", "translation_controller",
      "precision_stage"}),
    (Tbz(refine=MODEL, structure=Chain()), (), ("stage",),
     {"homography_estimator", "rotation_controller", "translation_controller",
      "precision_stage"}),
    (Tbz(refine=NoRefine(), structure=Chain()), (), (),
     {"homography_estimator", "rotation_controller", "translation_controller"}),
    (Tbz(depth=AdaptiveDepth(), structure=Chain()), ("X_WE",),
     ("stage", "z1_star_hat", "caution"),
     {"homography_estimator", "rotation_controller", "translation_controller",
      "precision_stage", "depth_estimator"}),
    (Tbz(rotation=VanishingPoints(), refine=NoRefine(), structure=Chain()),
     ("vanishing_points", "q_star"), (),
     {"homography_estimator", "rotation_controller", "translation_controller"}),
])
def test_each_choice_builds_one_named_diagram_with_the_sockets_ports(config, inputs, outputs,
                                                                      systems):
    socket = config.build(Calibration.of(Scenario()))
    diagram = socket.diagram
    assert diagram.get_name() == "controller"
    assert socket.inputs == (*SOCKET.inputs, *inputs)
    assert socket.outputs == (*SOCKET.outputs, *outputs)
    exported_in = {diagram.get_input_port(k).get_name() for k in range(diagram.num_input_ports())}
    exported_out = {diagram.get_output_port(k).get_name()
                    for k in range(diagram.num_output_ports())}
    assert exported_in == set(socket.inputs) and exported_out == set(socket.outputs)
    assert {s.get_name() for s in diagram.GetSystems()} == systems


@pytest.fixture(scope="module")
def adaptive_tbs():
    return run_quietly(scenario_of(
        "{teacher: !Showing {}, duration: 10.0, Z1_star_hat: 1.2, "
        "controller: !Tbz {depth: !AdaptiveDepth {}}}"))


def test_closed_loop_with_a_guess_twice_the_depth(adaptive_tbs):
    r = adaptive_tbs
    z = np.asarray(r["z1_star_hat"])
    caution = np.asarray(r["caution"])
    assert z[0] == pytest.approx(1.2)
    truth = r["truth"]["Z1_star"]
    assert truth == pytest.approx(0.6, abs=0.01)
    t = np.asarray(r["t"])
    assert abs(np.interp(0.5, t, z) - truth) < 0.03 * truth   # informed within half a second
    assert caution[0] < 0.2 and caution[-1] > 0.99
    assert r["final"]["converged"], r["final"]["verdict"]
    assert np.linalg.norm(r["final"]["e_v"]) < 1e-3
