"""Rendered cameras with Drake's VTK renderer in the whole diagram: feature accuracy, the sensor
pipeline, faults, and closed loops. The closed loops of 15-20 s are marked ``slow`` (a minute or
two each); ``pytest -m "not slow"`` skips them."""

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import run_quietly as run
from conftest import scenario_of
from pydrake.geometry import SceneGraph
from pydrake.systems.analysis import Simulator

from tbz_drake.app.feature_accuracy import TargetRenderer, accuracy_poses, measure
from tbz_drake.builder import build_diagram
from tbz_drake.cameras.ideal import Ideal
from tbz_drake.geometry import pose_error
from tbz_drake.scenario import Scenario, load_scenario
from tbz_drake.scene import marker_positions, onboard_camera_pose, true_image_errors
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
    s = load_scenario(text="{camera: !Rendered {}}")
    built = build_diagram(s)
    context = built.diagram.CreateDefaultContext()
    simulator = Simulator(built.diagram, context)
    simulator.AdvanceTo(1e-9)  # the frame at t = 0
    camera = built.diagram.GetSubsystemByName("onboard_camera")
    camera_context = camera.GetMyContextFromRoot(context)
    pixels = camera.GetOutputPort("pixels").Eval(camera_context).reshape(-1, 2)
    assert (camera.GetOutputPort("valid").Eval(camera_context) == 1.0).all()
    X_WC = onboard_camera_pose(s, s.arm.q0)
    ideal = project_points(marker_positions(s), X_WC, s.A.matrix())[0]
    np.testing.assert_allclose(pixels, ideal, atol=0.2)
    np.testing.assert_array_equal(camera.GetOutputPort("intrinsics").Eval(camera_context),
                                  s.A.matrix().ravel())
    image = camera.GetOutputPort("color_image").Eval(camera_context)
    assert (image.width(), image.height()) == (640, 480)


def test_the_fixed_camera_zooms_and_stops_rendering_once_the_image_is_recorded():
    s = load_scenario(text="{camera: !Rendered {}, duration: 2.0}")
    teacher = s.teacher
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    fixed = built.diagram.GetSubsystemByName("fixed_camera")
    camera = fixed.GetSubsystemByName("camera")
    simulator.AdvanceTo(0.5 + 1e-6)  # just past the frame at 0.5 s
    fixed_context = fixed.GetMyContextFromRoot(context)
    A_half = fixed.GetOutputPort("intrinsics").Eval(fixed_context).reshape(3, 3)
    np.testing.assert_allclose(A_half, (teacher.A_f.matrix() + teacher.A_star.matrix()) / 2,
                               atol=1e-9)
    simulator.AdvanceTo(2.0)
    # Frames at 0, 1/30, ..., 1.0 s: the recorder holds the zoomed image from t = 1 s on.
    camera_context = camera.GetMyContextFromRoot(context)
    assert camera.GetOutputPort("frames_rendered").Eval(camera_context)[0] == 31
    recorder = built.diagram.GetSubsystemByName("desired_image")
    recorder_context = recorder.GetMyContextFromRoot(context)
    p_star = recorder.GetOutputPort("p_star").Eval(recorder_context).reshape(-1, 2)
    ideal = project_points(marker_positions(s), teacher.X_WF.matrix(),
                           teacher.A_star.matrix())[0]
    np.testing.assert_allclose(p_star, ideal, atol=0.25)


@pytest.mark.slow  # rendered closed loops, 15-30 s
def test_teach_by_showing_with_rendered_cameras_reaches_the_teach_pose():
    s = load_scenario(text="{teacher: !Showing {}, camera: !Rendered {supersample: 2}, "
                           "duration: 6}")
    results = run(s)
    distance, angle = pose_error(np.array(results["final"]["X_WC"]),
                                 np.array(results["truth"]["X_WC_teach"]))
    assert results["final"]["status"] == "ok"
    assert distance < 2e-3 and np.degrees(angle) < 0.2, (distance, np.degrees(angle))


@pytest.mark.slow  # rendered closed loops, 15-30 s
def test_teach_by_zooming_with_rendered_cameras_reaches_the_ideal_runs_equilibrium():
    text = "{duration: 8, camera: %s, controller: !Tbz {refine: !NoRefine {}}}"  # the paper's
    ideal = run(load_scenario(text=text % "!Ideal {}"))
    rendered = run(load_scenario(text=text % "!Rendered {}"))
    assert rendered["final"]["status"] == "ok"
    assert rendered["final"]["converged"]  # under the rendered bounds of tbz_drake.evaluation
    distance, angle = pose_error(np.array(rendered["final"]["X_WC"]),
                                 np.array(ideal["final"]["X_WC"]))
    assert distance < 2e-3 and np.degrees(angle) < 0.2, (distance, np.degrees(angle))


def test_klt_tracking_follows_the_markers_between_detections():
    s = load_scenario(text="{teacher: !Showing {}, camera: !Rendered {extractor: !Klt {}}, "
                           "duration: 2}")
    built = build_diagram(s)
    simulator = Simulator(built.diagram)
    context = simulator.get_mutable_context()
    plant_context = built.plant.GetMyContextFromRoot(context)
    camera = built.diagram.GetSubsystemByName("onboard_camera")
    tracker = camera.GetSubsystemByName("features")
    errors = []
    for k in range(2, 60, 3):  # the first two seconds, while the arm moves fastest
        # The (discrete) plant state that frame k's image shows: the camera has one frame of
        # latency, so the state the frame before saw.
        simulator.AdvanceTo((k - 1) / 30.0 - 1e-7)
        X_WC = onboard_camera_pose(s, built.plant.GetPositions(plant_context,
                                                               built.scene.arm))
        simulator.AdvanceTo(k / 30.0 + 1e-4)  # past the frame and the tracker's update
        ideal = project_points(marker_positions(s), X_WC, s.A.matrix())[0]
        pixels = camera.GetOutputPort("pixels").Eval(camera.GetMyContextFromRoot(context))
        errors.append(np.abs(pixels.reshape(-1, 2) - ideal).max())
    detections = tracker.detections(tracker.GetMyContextFromRoot(context))
    assert detections <= 3, detections  # tracked, not re-detected each frame
    assert max(errors) < 0.4, np.round(errors, 3)


def test_a_renderer_that_cannot_start_says_so_and_suggests_ideal_cameras(monkeypatch):
    # A real failure: the GLX backend with no X display.
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(RendererUnavailable, match=r"could not start \(.*display.*\); use "
                                                  "camera: !Ideal {}"):
        add_renderer(SceneGraph(), backend="GLX")
    with pytest.raises(RendererUnavailable, match=r"use camera: !Ideal \{\}"):
        build_diagram(load_scenario(text="{camera: !Rendered {backend: GLX}}"))


def test_the_cli_reports_a_renderer_failure_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    result = subprocess.run(
        [sys.executable, "-m", "tbz_drake.app.cli", "run", "--scenario_text",
         "{camera: !Rendered {backend: GLX}}", "--out", str(tmp_path)],
        capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "use camera: !Ideal {}" in lines[0], result.stderr


@pytest.mark.parametrize("text, match", [
    ("{camera: !Rendered {noise_px: 0.5}}", "camera.noise_px: unknown field of !Rendered"),
    ("{camera: !Rendered {}, target: !Points {}}", "target: a rendered camera sees the model's"),
    ("{camera: !Rendered {supersample: 5}}", "camera.supersample: must be an integer"),
    ("{camera: !Pinhole {}}",
     "camera: unknown type !Pinhole; choose from !Ideal, !Rendered or !LcmImages"),
    ("{camera: !Rendered {extractor: !Sift {}}}",
     "camera.extractor: unknown type !Sift; choose from !Detection or !Klt"),
    ("{camera: !Rendered {backend: OSMesa}}", "camera.backend: must be"),
    ("{teacher: !Showing {}, camera: !Rendered {}, controller: !Tbz {rotation: "
     "!VanishingPoints {}}}", "controller.rotation: rendered cameras detect the target's"),
])
def test_bad_rendered_scenarios_are_refused(text, match):
    with pytest.raises(ValueError, match=match):
        load_scenario(text=text)


def test_scenario_default_is_still_the_ideal_camera():
    assert isinstance(Scenario().camera, Ideal)


def rendered_steady(text):
    """The run of ``text`` and its noise-free image error RMS over the last 5 s."""
    s = load_scenario(text=text)
    results = run(s)
    t = np.asarray(results["t"])
    errors = true_image_errors(s, np.asarray(results["q"])[t >= t[-1] - 5.0])
    return results, float(np.sqrt((errors ** 2).mean()))


@pytest.mark.slow
@pytest.mark.parametrize("extractor", ["Detection", "Klt"])
def test_the_rendered_default_converges_and_settles_no_worse_than_rendered_ibvs(extractor):
    # 14 s: the default converges by about 4 s; the last 5 s are the steady error
    text = (f"{{camera: !Rendered {{extractor: !{extractor} {{}}}}, duration: 14, "
            "controller: %s}")
    default, default_steady = rendered_steady(text % "!Tbz {}")
    _, ibvs_steady = rendered_steady(text % "!Ibvs {}")
    assert default["final"]["converged"], default["final"]["verdict"]  # tbz-drake: exit 0
    assert default_steady <= ibvs_steady, (default_steady, ibvs_steady)
    assert default_steady < 1.2 * default["truth"]["realizability_residual_px"]


GRID = "many_features_rendered.yaml"
#: A 1 cm ball between the camera and the plate at the start, off the view at the teach pose.
OCCLUDER = "occluder: {xyz: [0.545, 0.032, 0.514]}"


def test_the_16_disc_target_is_extracted_to_a_tenth_of_a_pixel():
    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    m = measure(accuracy_poses(12, seed=4, A=A, target="grid"), A,
                TargetRenderer(target="grid"))
    assert m["valid_fraction"] == 1.0
    assert m["rms"] <= 0.1 and np.all(np.abs(m["bias"]) <= 0.05)


@pytest.mark.slow
def test_the_16_disc_target_converges_rendered_in_teach_by_zooming():
    r = run(scenario_of("duration: 12", GRID))
    assert r["final"]["converged"], r["final"]["verdict"]
    assert set(np.asarray(r["features_in_use"])[-30:]) == {16}
    assert r["final"]["pixel_error"].__len__() == 16


@pytest.mark.slow
def test_rendered_a_ball_passing_in_front_of_the_plate_is_survived():
    # Teach by showing: at the start the ball hides some discs; as the camera moves it leaves
    # the view, and later it clips the red anchor (point 1) for a while.
    r = run(scenario_of(f"teacher: !Showing {{}}\nduration: 14\n{OCCLUDER}", GRID))
    t, in_use = np.asarray(r["t"]), np.asarray(r["features_in_use"])
    assert list(r["intervals"]) == ["waiting_for_desired_image"]  # never lost
    assert in_use[(t > 0.02) & (t < 0.1)].max() < 16  # some hidden at the start
    assert set(in_use[-30:]) == {16}
    assert r["final"]["converged"], r["final"]["verdict"]
    distance, angle = pose_error(np.asarray(r["final"]["X_WC"]),
                                 np.asarray(r["truth"]["X_WC_teach"]))
    assert distance < 2e-3 and np.degrees(angle) < 0.2
