"""The whole diagram with ideal cameras: named subsystems, scenario errors, closed loops."""

import json

import numpy as np
import pytest

from tbz_drake.builder import MODELS, build_diagram, make_control_plant
from tbz_drake.app.cli import main
from tbz_drake.geometry import pose_error
from tbz_drake.app.run import run
from tbz_drake.scenario import Scenario, load_scenario


def test_every_subsystem_is_named():
    diagram = build_diagram(Scenario()).diagram
    assert diagram.get_name() == "teach_by_zooming"
    for name in ("fixed_camera", "onboard_camera", "desired_image", "homography_estimator",
                 "rotation_controller", "translation_controller", "twist_to_joint_velocity",
                 "joint_velocity_integrator", "arm_controller", "plant", "scene_graph"):
        assert diagram.HasSubsystemNamed(name), name
    tbs = build_diagram(Scenario(mode="tbs")).diagram
    assert tbs.HasSubsystemNamed("teach_camera") and not tbs.HasSubsystemNamed("fixed_camera")


@pytest.mark.parametrize("text, error, match", [
    ("{mode: tbx}", ValueError, "mode: must be 'tbz' or 'tbs'"),
    ("{mdoe: tbs}", ValueError, "mdoe: unknown field; did you mean 'mode'"),
    ("{duration: -1.0}", ValueError, "duration: must be a positive finite number"),
    ("{A: {l1: -5.0}}", ValueError, "A: focal terms must be positive"),
    ("{A_hat: {phi: 3.5}}", ValueError, r"A_hat: phi must lie in \(0, pi\)"),
    ("{rotation_estimate: vanishing_points}", ValueError,
     "invalid in teach by zooming: the desired image came from another camera"),
    ("{q0: [0.0, 1.0]}", ValueError, "q0: needs 7 joint angles"),
    ("{converged_e_v: 0.0}", ValueError, "converged_e_v: must be a positive finite number"),
    ("{gains: {lambda_w: 0.0}}", ValueError, "gains.lambda_w: must be a positive finite"),
])
def test_bad_scenarios_are_refused_with_the_field_named(text, error, match):
    with pytest.raises(error, match=match):
        load_scenario(text=text)


def test_cli_reports_bad_input_in_one_line(capsys):
    assert main(["run", "--scenario_text", "{mode: tbx}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tbz-drake: bad scenario: mode:") and "\n" not in err
    assert main(["run", "no/such/file.yaml"]) == 2


# The paper's controller (refine: none): its errors e_w, e_v are what it drives to zero.
@pytest.fixture(scope="module")
def tbs():
    return run(scenario=load_scenario(text="{mode: tbs, duration: 20.0, refine: none}"))


@pytest.fixture(scope="module")
def tbz():
    return run(scenario=load_scenario(text="{mode: tbz, duration: 20.0, refine: none}"))


@pytest.fixture(scope="module")
def tbs_refined():
    return run(scenario=load_scenario(text="{mode: tbs, duration: 20.0}"))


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
    scenario = load_scenario(text="{mode: tbs, rotation_estimate: vanishing_points}")
    assert build_diagram(scenario).plant.HasModelInstanceNamed("vp_rig")
    results = run(scenario=scenario)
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
    plant = make_control_plant()
    q, qdot = np.array(results["q"]), np.array(results["qdot"])
    assert np.all(q <= plant.GetPositionUpperLimits()) and np.all(
        q >= plant.GetPositionLowerLimits())
    assert np.all(np.abs(qdot) <= plant.GetVelocityUpperLimits())


def test_meshcat_is_accepted():
    from pydrake.geometry import StartMeshcat

    meshcat = StartMeshcat()
    results = run(scenario=load_scenario(text="{mode: tbs, duration: 0.2}"), meshcat=meshcat)
    assert len(results["t"]) > 3
    assert meshcat.web_url().startswith("http://")


@pytest.mark.parametrize("path", sorted((MODELS.parent / "diagrams").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_every_scenario_file_in_diagrams_loads_and_builds(path):
    scenario = load_scenario(path)
    built = build_diagram(scenario)
    expected = "teach_camera" if scenario.mode == "tbs" else "fixed_camera"
    assert built.diagram.HasSubsystemNamed(expected)


def test_convergence_bounds_default_by_camera_and_can_be_set():
    from tbz_drake.app.run import convergence_thresholds

    assert convergence_thresholds(Scenario()) == (1e-4, 1e-4)
    assert convergence_thresholds(Scenario(camera="rendered")) == (1e-2, 2e-3)
    assert convergence_thresholds(Scenario(converged_e_w=3e-3)) == (3e-3, 1e-4)


def test_on_a_tilted_target_the_default_lands_at_the_best_pose_and_the_paper_alone_does_not():
    path = MODELS.parent / "diagrams" / "tilted_target.yaml"
    default = run(scenario=load_scenario(path))
    paper = run(scenario=load_scenario(path, text="{refine: none}"))
    best = default["truth"]["realizability_residual_px"]

    def rms(results):
        return float(np.sqrt(np.mean(np.square(results["final"]["pixel_error"]))))

    assert default["final"]["converged"], default["final"]["verdict"]
    assert rms(default) < 1.05 * best
    assert rms(paper) > 3.0 * best
    assert "joint 6 at its limit" in paper["final"]["reason"]
