"""Rendered cameras with Drake's VTK renderer: feature accuracy, the sensor pipeline, faults,
and short closed loops. These are the suite's rendering tests; each is kept short."""

import os
import subprocess
import sys

import numpy as np
import pytest
from pydrake.geometry import SceneGraph
from pydrake.systems.analysis import Simulator

from tbz_drake.builder import build_diagram
from tbz_drake.app.feature_accuracy import TargetRenderer, accuracy_poses, measure
from tbz_drake.geometry import pose_error
from tbz_drake.app.run import run
from tbz_drake.scene import camera_pose, marker_positions
from tbz_drake.scenario import Scenario, load_scenario
from tbz_drake.systems import RendererUnavailable, add_renderer
from tbz_drake.vision.camera import intrinsic_matrix, project_points


@pytest.fixture(scope="module")
def renderer():
    return TargetRenderer()


@pytest.mark.parametrize("phi", [1.53, np.pi / 2], ids=["skewed", "skew_free"])
def test_extracted_centres_match_the_ideal_projection(renderer, phi):
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, phi)
    m = measure(accuracy_poses(24, seed=1, A=A), A, renderer)
    assert m["valid_fraction"] == 1.0
    assert m["rms"] < 0.1
    assert np.all(np.abs(m["bias"]) < 0.05)
    # Without the perspective correction the centres are visibly worse.
    assert m["raw_rms"] > 2 * m["rms"] and m["max_correction"] > 0.3


def test_supersampling_cuts_the_pixelisation_noise(renderer):
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    poses = accuracy_poses(8, seed=2, A=A)
    plain, fine = measure(poses, A, renderer), measure(poses, A, renderer, supersample=2)
    assert fine["rms"] < 0.6 * plain["rms"]


def test_the_onboard_sensor_pipeline_sees_what_the_ideal_camera_sees():
    # The render on the flange, finished with the skew warp, -> extractor, in the diagram.
    s = load_scenario(text="{mode: tbz, camera: rendered}")
    built = build_diagram(s)
    context = built.diagram.CreateDefaultContext()
    built.plant.SetPositions(built.plant.GetMyContextFromRoot(context), built.arm, s.q0)
    simulator = Simulator(built.diagram, context)
    simulator.AdvanceTo(1e-9)  # the frame at t = 0
    camera = built.diagram.GetSubsystemByName("onboard_camera")
    camera_context = camera.GetMyContextFromRoot(context)
    pixels = camera.GetOutputPort("pixels").Eval(camera_context).reshape(-1, 2)
    assert (camera.GetOutputPort("valid").Eval(camera_context) == 1.0).all()
    X_WC = camera_pose(built.plant, built.arm, s.q0, s.X_EC.matrix())
    ideal = project_points(marker_positions(s), X_WC, s.A.matrix())[0]
    np.testing.assert_allclose(pixels, ideal, atol=0.2)
    np.testing.assert_array_equal(camera.GetOutputPort("intrinsics").Eval(camera_context),
                                  s.A.matrix().ravel())
    image = camera.GetOutputPort("color_image").Eval(camera_context)
    assert (image.width(), image.height()) == (640, 480)


def test_the_fixed_camera_zooms_and_stops_rendering_once_the_image_is_recorded():
    s = load_scenario(text="{mode: tbz, camera: rendered, duration: 2.0}")
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    built.plant.SetPositions(built.plant.GetMyContextFromRoot(context), built.arm, s.q0)
    fixed = built.diagram.GetSubsystemByName("fixed_camera")
    camera = fixed.GetSubsystemByName("camera")
    simulator.AdvanceTo(0.5 + 1e-6)  # just past the frame at 0.5 s
    fixed_context = fixed.GetMyContextFromRoot(context)
    A_half = fixed.GetOutputPort("intrinsics").Eval(fixed_context).reshape(3, 3)
    np.testing.assert_allclose(A_half, (s.A_f.matrix() + s.A_star.matrix()) / 2, atol=1e-9)
    simulator.AdvanceTo(2.0)
    # Frames at 0, 1/30, ..., 1.0 s: the recorder holds the zoomed image from t = 1 s on.
    assert camera.frames_rendered == 31
    recorder = built.diagram.GetSubsystemByName("desired_image")
    recorder_context = recorder.GetMyContextFromRoot(context)
    p_star = recorder.GetOutputPort("p_star").Eval(recorder_context).reshape(-1, 2)
    ideal = project_points(marker_positions(s), s.X_WF.matrix(), s.A_star.matrix())[0]
    np.testing.assert_allclose(p_star, ideal, atol=0.25)


def test_teach_by_showing_with_rendered_cameras_reaches_the_teach_pose():
    s = load_scenario(text="{mode: tbs, camera: rendered, render_supersample: 2, duration: 6}")
    results = run(scenario=s)
    distance, angle = pose_error(np.array(results["final"]["X_WC"]),
                                 np.array(results["truth"]["X_WC_teach"]))
    assert results["final"]["status"] == "ok"
    assert distance < 2e-3 and np.degrees(angle) < 0.2, (distance, np.degrees(angle))


def test_teach_by_zooming_with_rendered_cameras_reaches_the_ideal_runs_equilibrium():
    text = "{mode: tbz, duration: 8, camera: %s, refine: none}"  # the paper's controller
    ideal = run(scenario=load_scenario(text=text % "ideal"))
    rendered = run(scenario=load_scenario(text=text % "rendered"))
    assert rendered["final"]["status"] == "ok"
    assert rendered["final"]["converged"]  # under the rendered bounds of tbz_drake.app.run
    distance, angle = pose_error(np.array(rendered["final"]["X_WC"]),
                                 np.array(ideal["final"]["X_WC"]))
    assert distance < 2e-3 and np.degrees(angle) < 0.2, (distance, np.degrees(angle))


def test_klt_tracking_follows_the_markers_between_detections():
    s = load_scenario(text="{mode: tbs, camera: rendered, features: klt, duration: 2}")
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    plant_context = built.plant.GetMyContextFromRoot(context)
    built.plant.SetPositions(plant_context, built.arm, s.q0)
    camera = built.diagram.GetSubsystemByName("onboard_camera")
    tracker = camera.GetSubsystemByName("features")
    errors = []
    for k in range(1, 60, 3):  # the first two seconds, while the arm moves fastest
        simulator.AdvanceTo(k / 30.0 - 1e-7)  # the (discrete) plant state the frame will see
        X_WC = camera_pose(built.plant, built.arm, built.plant.GetPositions(plant_context,
                                                                             built.arm),
                           s.X_EC.matrix())
        simulator.AdvanceTo(k / 30.0 + 1e-4)  # past the frame and the tracker's update
        ideal = project_points(marker_positions(s), X_WC, s.A.matrix())[0]
        pixels = camera.GetOutputPort("pixels").Eval(camera.GetMyContextFromRoot(context))
        errors.append(np.abs(pixels.reshape(-1, 2) - ideal).max())
    assert tracker.detections <= 3, tracker.detections  # tracked, not re-detected each frame
    assert max(errors) < 0.4, np.round(errors, 3)


def test_a_renderer_that_cannot_start_says_so_and_suggests_ideal_cameras(monkeypatch):
    # A real failure: the GLX backend with no X display.
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RendererUnavailable, match=r"could not start \(.*display.*\); use "
                                                  "camera: ideal"):
        add_renderer(SceneGraph(), backend="GLX")
    with pytest.raises(RendererUnavailable, match="use camera: ideal"):
        build_diagram(load_scenario(text="{camera: rendered, render_backend: GLX}"))


def test_the_cli_reports_a_renderer_failure_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    result = subprocess.run(
        [sys.executable, "-m", "tbz_drake.app.cli", "run", "--scenario_text",
         "{camera: rendered, render_backend: GLX}", "--out", str(tmp_path)],
        capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "use camera: ideal" in lines[0], result.stderr


@pytest.mark.parametrize("text, match", [
    ("{camera: rendered, noise_px: 0.5}", "noise_px: pixel noise and quantize apply to ideal"),
    ("{camera: rendered, markers_T: [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]}",
     "markers_T: rendered cameras see models/target.sdf"),
    ("{camera: rendered, render_supersample: 5}", "render_supersample: must be an integer"),
    ("{camera: pinhole}", "camera: must be 'ideal' or 'rendered'"),
    ("{features: sift}", "features: must be 'markers' or 'klt'"),
    ("{render_backend: OSMesa}", "render_backend: must be"),
    ("{mode: tbs, camera: rendered, rotation_estimate: vanishing_points}",
     "rotation_estimate: rendered cameras detect the target's markers only"),
])
def test_bad_rendered_scenarios_are_refused(text, match):
    with pytest.raises(ValueError, match=match):
        load_scenario(text=text)


def test_scenario_default_is_still_the_ideal_camera():
    assert Scenario().camera == "ideal"


def rendered_steady(text):
    """The run of ``text`` and its noise-free image error RMS over the last 5 s."""
    from tbz_drake.scene import true_image_errors

    s = load_scenario(text=text)
    results = run(scenario=s)
    t = np.asarray(results["t"])
    errors = true_image_errors(s, np.asarray(results["q"])[t >= t[-1] - 5.0])
    return results, float(np.sqrt((errors ** 2).mean()))


@pytest.mark.parametrize("features", ["markers", "klt"])
def test_the_rendered_default_converges_and_settles_no_worse_than_rendered_ibvs(features):
    text = f"{{camera: rendered, features: {features}, controller: %s}}"
    default, default_steady = rendered_steady(text % "tbz")
    _, ibvs_steady = rendered_steady(text % "ibvs")
    assert default["final"]["converged"], default["final"]["verdict"]  # tbz-drake: exit 0
    assert default_steady <= ibvs_steady, (default_steady, ibvs_steady)
    assert default_steady < 1.2 * default["truth"]["realizability_residual_px"]


GRID = "diagrams/many_features_rendered.yaml"
#: A 1 cm ball between the camera and the plate at the start, off the view at the teach pose.
OCCLUDER = "occluder: {xyz: [0.545, 0.032, 0.514]}"


def test_the_16_disc_target_is_extracted_to_a_tenth_of_a_pixel():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    m = measure(accuracy_poses(12, seed=4, A=A, target="grid"), A,
                TargetRenderer(target="grid"))
    assert m["valid_fraction"] == 1.0
    assert m["rms"] <= 0.1 and np.all(np.abs(m["bias"]) <= 0.05)


def test_the_16_disc_target_converges_rendered_in_teach_by_zooming():
    r = run(scenario=load_scenario(GRID))
    assert r["final"]["converged"], r["final"]["verdict"]
    assert set(np.asarray(r["features_in_use"])[-30:]) == {16}
    assert r["final"]["pixel_error"].__len__() == 16


def test_rendered_a_ball_passing_in_front_of_the_plate_is_survived():
    # Teach by showing: at the start the ball hides some discs; as the camera moves it leaves
    # the view, and later it clips the red anchor (point 1) for a while.
    r = run(scenario=load_scenario(GRID, text=f"mode: tbs\n{OCCLUDER}"))
    t, in_use = np.asarray(r["t"]), np.asarray(r["features_in_use"])
    assert list(r["intervals"]) == ["waiting_for_desired_image"]  # never lost
    assert in_use[(t > 0.02) & (t < 0.1)].max() < 16  # some hidden at the start
    assert set(in_use[-30:]) == {16}
    assert r["final"]["converged"], r["final"]["verdict"]
    distance, angle = pose_error(np.asarray(r["final"]["X_WC"]),
                                 np.asarray(r["truth"]["X_WC_teach"]))
    assert distance < 2e-3 and np.degrees(angle) < 0.2
