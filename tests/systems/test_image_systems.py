"""The image systems alone: the feature extractor and the KLT tracker on synthetic images
(``FixValue`` of an image), and the two rendered cameras on a real scene graph with Drake's
renderer."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import ImageRgba8U
from synthetic import disc_image

from tbz_drake.geometry import look_at
from tbz_drake.scenario import Scenario
from tbz_drake.scene import add_scene, marker_positions, onboard_camera_pose
from tbz_drake.signals import NO, YES
from tbz_drake.systems import (
    KltFeatureTracker,
    MarkerFeatureExtractor,
    OnboardRenderedCamera,
    RendererUnavailable,
    ZoomingRenderedCamera,
    ZoomSchedule,
    add_renderer,
)
from tbz_drake.targets import DISC_MARKERS_T
from tbz_drake.vision.camera import intrinsic_matrix, project_points
from tbz_drake.vision.markers import TARGET_COLORS, extract_markers, plane_layout

A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
MARKERS_W = np.asarray(DISC_MARKERS_T) + np.array([0.6, 0.0, 0.0])
LAYOUT = plane_layout(DISC_MARKERS_T)


def image_of(X_WC):
    rgba = disc_image(A, X_WC, MARKERS_W, [0.0, 0.0, 1.0], 0.012, TARGET_COLORS)
    image = ImageRgba8U(rgba.shape[1], rgba.shape[0])
    image.mutable_data[:] = rgba
    return image


def view(dx=0.0):
    return look_at([0.62 + dx, 0.05, 0.45], [0.6 + dx, 0.0, 0.0], up_W=(1.0, 0.0, 0.0))


def test_the_extractor_outputs_the_detections_of_its_input_image():
    dut = MarkerFeatureExtractor(layout=LAYOUT)
    context = dut.CreateDefaultContext()
    image = image_of(view())
    dut.get_input_port().FixValue(context, AbstractValue.Make(image))
    expected = extract_markers(image.data, layout=LAYOUT)
    np.testing.assert_array_equal(dut.GetOutputPort("pixels").Eval(context),
                                  expected.pixels.ravel())
    np.testing.assert_array_equal(dut.GetOutputPort("valid").Eval(context), np.ones(4))
    np.testing.assert_array_equal(dut.GetOutputPort("reason").Eval(context), np.zeros(4))
    truth = project_points(MARKERS_W, view(), A)[0]
    assert np.abs(dut.GetOutputPort("pixels").Eval(context).reshape(-1, 2) - truth).max() < 0.05
    # A blank image: every marker missing, reported as such (reason 1), pixels zero.
    blank = ImageRgba8U(640, 480)
    blank.mutable_data[:] = 242
    dut.get_input_port().FixValue(context, AbstractValue.Make(blank))
    assert not dut.GetOutputPort("valid").Eval(context).any()
    np.testing.assert_array_equal(dut.GetOutputPort("reason").Eval(context), np.ones(4))
    assert not dut.GetOutputPort("pixels").Eval(context).any()


def test_the_tracker_detects_first_then_follows_the_markers_in_its_state():
    pytest.importorskip("cv2")
    dut = KltFeatureTracker(layout=LAYOUT)
    simulator = Simulator(dut)
    context = simulator.get_mutable_context()
    for k, dx in enumerate((0.0, 0.002, 0.004)):
        dut.get_input_port().FixValue(context, AbstractValue.Make(image_of(view(dx))))
        simulator.AdvanceTo(k / 30.0 + 1e-6)  # the frame's update
        truth = project_points(MARKERS_W, view(dx), A)[0]
        pixels = dut.GetOutputPort("pixels").Eval(context).reshape(-1, 2)
        assert np.abs(pixels - truth).max() < 0.3, (k, np.abs(pixels - truth).max())
        assert dut.GetOutputPort("valid").Eval(context).all()
    assert dut.detections(context) == 1  # detected once, then tracked
    assert dut.detections(dut.CreateDefaultContext()) == 0


@pytest.fixture(scope="module")
def scene():
    """A diagram of the default scene with the renderer, its context and the scene."""
    builder = DiagramBuilder()
    s = Scenario()
    sc = add_scene(builder, s)
    try:
        add_renderer(sc.scene_graph)
    except RendererUnavailable as error:
        pytest.skip(str(error))
    X_WF = s.teacher.X_WF.transform()
    zoom = builder.AddNamedSystem("zoom", ZoomingRenderedCamera(
        schedule=ZoomSchedule(s.teacher.A_f.matrix(), s.teacher.A_star.matrix(), 0.0, 1.0),
        X_PC=X_WF))
    onboard = builder.AddNamedSystem("onboard", OnboardRenderedCamera(
        parent_frame_id=sc.plant.GetBodyFrameIdOrThrow(sc.flange), X_PC=s.X_EC.transform(),
        A=s.A.matrix()))
    for camera in (zoom, onboard):
        builder.Connect(sc.scene_graph.get_query_output_port(),
                        camera.GetInputPort("query_object"))
    builder.ExportInput(zoom.GetInputPort("recorded"), "recorded")
    diagram = builder.Build()
    return diagram, s, zoom, onboard


def frames(system, diagram, recorded, until):
    """Simulate the scene's diagram to ``until`` with ``recorded`` fixed; the system's
    context."""
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    diagram.get_input_port().FixValue(root, [recorded])
    simulator.AdvanceTo(until)
    return system.GetMyContextFromRoot(root), simulator


def test_the_onboard_camera_renders_the_discs_where_the_ideal_camera_projects_them(scene):
    diagram, s, _, onboard = scene
    context, _ = frames(onboard, diagram, NO, 1e-6)  # the frame at t = 0
    image = onboard.GetOutputPort("color_image").Eval(context)
    assert (image.width(), image.height()) == (640, 480)
    det = extract_markers(image.data, layout=LAYOUT)
    ideal = project_points(marker_positions(s), onboard_camera_pose(s, s.arm.q0), s.A.matrix())[0]
    assert det.valid.all() and np.abs(det.pixels - ideal).max() < 0.2
    assert onboard.GetOutputPort("frames_rendered").Eval(context)[0] == 1


def test_the_zooming_camera_follows_its_schedule_and_stops_once_recorded(scene):
    diagram, s, zoom, _ = scene
    context, simulator = frames(zoom, diagram, NO, 0.5 + 1e-6)  # frames at 0, 1/30, ..., 0.5
    assert zoom.GetOutputPort("frames_rendered").Eval(context)[0] == 16
    A_half = zoom.GetOutputPort("intrinsics").Eval(context).reshape(3, 3)
    np.testing.assert_allclose(A_half, (s.teacher.A_f.matrix() + s.teacher.A_star.matrix()) / 2)
    det = extract_markers(zoom.GetOutputPort("color_image").Eval(context).data, layout=LAYOUT)
    ideal = project_points(marker_positions(s), s.teacher.X_WF.matrix(), A_half)[0]
    assert det.valid.all() and np.abs(det.pixels - ideal).max() < 0.25
    root = simulator.get_mutable_context()
    diagram.get_input_port().FixValue(root, [YES])  # recorded: nothing more to render
    simulator.AdvanceTo(1.0)
    context = zoom.GetMyContextFromRoot(root)
    assert zoom.GetOutputPort("frames_rendered").Eval(context)[0] == 16
    np.testing.assert_array_equal(zoom.GetOutputPort("intrinsics").Eval(context), A_half.ravel())


def test_a_remembering_detector_keeps_its_memory_in_the_extractors_state():
    from synthetic import grid_image

    from tbz_drake.targets import GRID_MARKERS_T
    from tbz_drake.vision.grid import GRID_ANCHORS, GridMarkerDetector

    dut = MarkerFeatureExtractor(detector=GridMarkerDetector(plane_layout(GRID_MARKERS_T)),
                                 rate_hz=30.0, offset=1e-5)
    hidden = grid_image((GRID_ANCHORS[0][0], GRID_ANCHORS[1][0]))
    full = grid_image()

    def frames(images):
        simulator = Simulator(dut)
        context = simulator.get_mutable_context()
        for k, rgba in enumerate(images):
            image = ImageRgba8U(rgba.shape[1], rgba.shape[0])
            image.mutable_data[:] = rgba
            dut.get_input_port().FixValue(context, AbstractValue.Make(image))
            simulator.AdvanceTo(k / 30.0 + 2e-5)
        return dut.GetOutputPort("valid").Eval(context)

    assert frames([full, hidden]).sum() == 14  # the fills placed from the last frame
    assert frames([hidden]).sum() == 2  # a fresh context has no memory: only the anchors
