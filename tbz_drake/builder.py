"""Assemble the teach-by-zooming Diagram from a :class:`~tbz_drake.scenario.Scenario`.

fixed (zooming) camera -> desired-image recorder; on-board camera -> controller (any of
:data:`~tbz_drake.controllers.CONTROLLERS`) -> twist to joint velocity -> joint-velocity
integrator -> InverseDynamicsController -> arm (MultibodyPlant) -> body poses back to the
cameras (docs/design.md section 6).

Each choice is one small factory: the on-board camera per ``camera`` (:data:`ONBOARD_CAMERAS`),
the teacher per ``(mode, camera)`` (:data:`TEACHERS`), and the controller per ``controller``
(:data:`~tbz_drake.controllers.CONTROLLERS`). A new camera, teacher or controller is one
function and one entry.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import MeshcatVisualizer
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantValueSource,
    ConstantVectorSource,
    LogVectorOutput,
    Multiplexer,
)

from tbz_drake.controllers import (  # noqa: F401 (re-exported: the builder's public API)
    CONTROLLERS,
    STAGE,
    ArmPorts,
    ServoPorts,
    TbzControllerPorts,
    add_tbz_controller,
    add_twist_to_arm,
)
from tbz_drake.scene import (  # noqa: F401 (re-exported)
    FLANGE,
    MODELS,
    add_arm,
    add_scene,
    body_poses_at,
    check_geometry,
    make_control_plant,
)
from tbz_drake.scenario import VP_DIRECTIONS
from tbz_drake.systems import (
    DesiredImageRecorder,
    IdealPointCamera,
    KltFeatureTracker,
    MarkerFeatureExtractor,
    MeshcatOverlay,
    ZoomSchedule,
    add_renderer,
    make_fixed_camera,
    make_onboard_camera,
)
from tbz_drake.vision.markers import GridMarkerDetector, plane_layout


@dataclass
class TbzDiagram:
    """The built diagram and handles to what a caller needs to read."""

    diagram: object
    plant: object
    arm: object
    logger: object
    """One VectorLogSink of every logged signal, side by side (one sink is much cheaper than
    one per signal); :meth:`logs` splits it."""
    log_slices: dict
    """Name -> slice of the logged vector: ``e_w, w_E, e_v, v_E, pixels, p_star, status,
    state`` (the arm's ``[q, v]``)."""
    visualizer: object = None
    """The ``MeshcatVisualizer`` when built with ``meshcat``."""

    def logs(self, root_context):
        """``(t, {name: (T, k) array})`` of the logged signals, sampled once a camera frame."""
        log = self.logger.FindLog(root_context)
        data = log.data().T
        return log.sample_times(), {name: data[:, sl] for name, sl in self.log_slices.items()}


@dataclass
class Scene:
    """What every factory may need: the scenario, the plant and its handles."""

    scenario: object
    plant: object
    scene_graph: object
    arm: object

    @property
    def flange(self):
        return self.plant.GetBodyByName(FLANGE, self.arm).index()

    @property
    def plate(self):
        return self.plant.GetBodyByName("plate").index()

    def ideal_camera_args(self, with_rig=False):
        """Keyword arguments of an :class:`~tbz_drake.systems.IdealPointCamera` of the target
        (and of the vanishing-point rig with ``with_rig``)."""
        s = self.scenario
        args = dict(marker_body=self.plate, p_BM=s.markers_T, width=s.image_width,
                    height=s.image_height, rate_hz=s.camera_rate_hz, noise_px=s.noise_px,
                    quantize=s.quantize)
        if with_rig and s.rotation_estimate == "vanishing_points":
            args.update(rig_body=self.plant.GetBodyByName("rig").index(),
                        directions_B=VP_DIRECTIONS)
        return args


def marker_extractor(scenario):
    """The feature extractor of ``scenario``'s rendered cameras (the target's 4 markers,
    perspective-corrected with their layout)."""
    layout = plane_layout(scenario.markers_T)
    if scenario.features == "klt":
        return KltFeatureTracker(layout=layout, rate_hz=scenario.camera_rate_hz,
                                 offset=STAGE / (2.0 * scenario.camera_rate_hz))
    return detection_extractor(scenario)


def detection_extractor(scenario):
    """A :class:`~tbz_drake.systems.MarkerFeatureExtractor` that detects ``scenario``'s markers
    in every frame (no tracking): the target's colour discs with their layout, or for
    ``target: grid`` a :class:`~tbz_drake.vision.markers.GridMarkerDetector`."""
    layout = plane_layout(scenario.markers_T)
    if scenario.target == "grid":
        return MarkerFeatureExtractor(detector=GridMarkerDetector(layout))
    return MarkerFeatureExtractor(layout=layout)


def add_rendered_onboard_camera(builder, scenario, plant, scene_graph, arm, name,
                                extractor=None):
    """The rendered camera-in-hand of ``scenario`` on ``arm``'s flange, at the true ``X_EC``
    (``extractor`` defaults to :func:`marker_extractor`)."""
    s = scenario
    flange = plant.GetBodyByName(FLANGE, arm)
    camera = builder.AddNamedSystem(name, make_onboard_camera(
        parent_frame_id=plant.GetBodyFrameIdOrThrow(flange.index()), X_PC=s.X_EC.transform(),
        A=s.A.matrix(), width=s.image_width, height=s.image_height,
        rate_hz=s.camera_rate_hz, supersample=s.render_supersample,
        extractor=extractor or marker_extractor(s)))
    builder.Connect(scene_graph.get_query_output_port(), camera.GetInputPort("query_object"))
    return camera


def render_teach_image(scenario):
    """Teach by showing with rendered cameras: ``(pixels (2N,), valid (N,), image)`` of the
    on-board camera with the arm at ``q_teach``, rendered in a copy of the scene. The markers
    are detected (a single still image has nothing to track)."""
    builder = DiagramBuilder()
    plant, scene_graph, arm = add_scene(builder, scenario)
    add_renderer(scene_graph, scenario.render_backend)
    camera = add_rendered_onboard_camera(
        builder, scenario, plant, scene_graph, arm, "camera",
        extractor=detection_extractor(scenario))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyContextFromRoot(context), arm, scenario.q_teach)
    simulator.AdvanceTo(1e-9)  # the camera's frame at t = 0
    camera_context = camera.GetMyContextFromRoot(context)
    return (camera.GetOutputPort("pixels").Eval(camera_context).copy(),
            camera.GetOutputPort("valid").Eval(camera_context).copy(),
            np.array(camera.GetOutputPort("color_image").Eval(camera_context).data))


def _teach_image_source(pixels, valid):
    builder = DiagramBuilder()
    for port_name, value in (("pixels", pixels), ("valid", valid)):
        source = builder.AddNamedSystem(port_name, ConstantVectorSource(value))
        builder.ExportOutput(source.get_output_port(), port_name)
    return builder.Build()


# --- on-board cameras: (builder, scene) -> a system with pixels and valid outputs -----------

def ideal_onboard_camera(builder, scene):
    """``camera: ideal``: exact projection of the markers, with the scenario's noise and
    feature faults."""
    s = scene.scenario
    A = s.A.matrix()
    faults = [(f.marker - 1, f.start, f.end, f.kind) for f in s.feature_faults]
    camera = builder.AddNamedSystem("onboard_camera", IdealPointCamera(
        schedule=ZoomSchedule(A, A), X_PC=s.X_EC.transform(), parent_body=scene.flange,
        seed=s.seed, faults=faults, **scene.ideal_camera_args(with_rig=True)))
    builder.Connect(scene.plant.get_body_poses_output_port(), camera.get_input_port())
    return camera


def rendered_onboard_camera(builder, scene):
    """``camera: rendered``: Drake's renderer and the scenario's feature extractor."""
    return add_rendered_onboard_camera(builder, scene.scenario, scene.plant, scene.scene_graph,
                                       scene.arm, "onboard_camera")


#: ``Scenario.camera`` -> on-board camera factory.
ONBOARD_CAMERAS = {"ideal": ideal_onboard_camera, "rendered": rendered_onboard_camera}


# --- teachers: (builder, scene) -> (system with pixels and valid, record time [s]) ----------

def _zoom(scenario):
    return ZoomSchedule(scenario.A_f.matrix(), scenario.A_star.matrix(), scenario.zoom_start,
                        scenario.zoom_end)


def ideal_zooming_teacher(builder, scene):
    """Teach by zooming, ideal: the fixed camera's projection through its zoom."""
    s = scene.scenario
    teacher = builder.AddNamedSystem("fixed_camera", IdealPointCamera(
        schedule=_zoom(s), X_PC=s.X_WF.transform(), seed=s.seed + 1,
        **scene.ideal_camera_args()))
    builder.Connect(scene.plant.get_body_poses_output_port(), teacher.get_input_port())
    return teacher, s.zoom_end


def rendered_zooming_teacher(builder, scene):
    """Teach by zooming, rendered: the zooming camera renders until the image is recorded."""
    s = scene.scenario
    teacher = builder.AddNamedSystem("fixed_camera", make_fixed_camera(
        schedule=_zoom(s), X_PC=s.X_WF.transform(), width=s.image_width,
        height=s.image_height, rate_hz=s.camera_rate_hz, supersample=s.render_supersample,
        extractor=marker_extractor(s)))
    builder.Connect(scene.scene_graph.get_query_output_port(),
                    teacher.GetInputPort("query_object"))
    return teacher, s.zoom_end


def ideal_showing_teacher(builder, scene):
    """Teach by showing, ideal: the on-board camera's model with the arm at ``q_teach``."""
    s = scene.scenario
    A = s.A.matrix()
    teacher = builder.AddNamedSystem("teach_camera", IdealPointCamera(
        schedule=ZoomSchedule(A, A), X_PC=s.X_EC.transform(), parent_body=scene.flange,
        seed=s.seed + 1, **scene.ideal_camera_args(with_rig=True)))
    poses = builder.AddNamedSystem("teach_pose", ConstantValueSource(
        AbstractValue.Make(body_poses_at(scene.plant, s.q_teach))))
    builder.Connect(poses.get_output_port(), teacher.get_input_port())
    return teacher, 0.0


def rendered_showing_teacher(builder, scene):
    """Teach by showing, rendered: one image rendered with the arm at ``q_teach``."""
    pixels, valid, _ = render_teach_image(scene.scenario)
    return builder.AddNamedSystem("teach_camera", _teach_image_source(pixels, valid)), 0.0


#: ``(Scenario.mode, Scenario.camera)`` -> teacher factory.
TEACHERS = {("tbz", "ideal"): ideal_zooming_teacher,
            ("tbz", "rendered"): rendered_zooming_teacher,
            ("tbs", "ideal"): ideal_showing_teacher,
            ("tbs", "rendered"): rendered_showing_teacher}


def _add_logger(builder, logged, period):
    sizes = [port.size() for _, port in logged]
    mux = builder.AddNamedSystem("log_signals", Multiplexer(sizes))
    log_slices, start = {}, 0
    for k, ((name, port), size) in enumerate(zip(logged, sizes)):
        builder.Connect(port, mux.get_input_port(k))
        log_slices[name] = slice(start, start + size)
        start += size
    logger = LogVectorOutput(mux.get_output_port(), builder, period)
    logger.set_name("log")
    return logger, log_slices


def _add_meshcat(builder, scene, meshcat):
    s = scene.scenario
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene.scene_graph, meshcat)
    overlay = builder.AddNamedSystem("meshcat_overlay", MeshcatOverlay(
        meshcat, A=s.A.matrix(), X_PC=s.X_EC.transform(), parent_body=scene.flange,
        marker_body=scene.plate, p_BM=s.markers_T, width=s.image_width, height=s.image_height,
        schedule=_zoom(s) if s.mode == "tbz" else None, X_WF=s.X_WF.transform(),
        rate_hz=s.camera_rate_hz))
    builder.Connect(scene.plant.get_body_poses_output_port(), overlay.get_input_port())
    return visualizer


def build_diagram(scenario, meshcat=None):
    """The named teach-by-zooming Diagram for ``scenario``; optional ``meshcat`` visualisation.

    Returns a :class:`TbzDiagram`. Every subsystem is named (``fixed_camera``,
    ``onboard_camera``, ``desired_image``, the controller's systems -- for ``tbz``
    ``homography_estimator``, ``rotation_controller``, ``translation_controller`` --,
    ``twist_to_joint_velocity``, ``joint_velocity_integrator``, ``arm_controller``, ``plant``,
    ``scene_graph``; ``teach_camera`` in teach by showing; ``meshcat_overlay`` with
    ``meshcat``).
    Raises ``ValueError`` (see :func:`~tbz_drake.scene.check_geometry`) for a scenario that
    cannot start. With ``camera: rendered`` the cameras are the Diagrams of
    :mod:`tbz_drake.systems.rendered_camera`, with the same ``pixels``, ``valid`` and
    ``intrinsics`` outputs; raises :class:`~tbz_drake.systems.RendererUnavailable` if the
    renderer cannot start.
    """
    s = scenario.check()
    builder = DiagramBuilder()
    plant, scene_graph, arm = add_scene(builder, s)
    check_geometry(s, plant, arm)
    if s.camera == "rendered":
        add_renderer(scene_graph, s.render_backend)
    scene = Scene(s, plant, scene_graph, arm)

    onboard = ONBOARD_CAMERAS[s.camera](builder, scene)
    teacher, record_time = TEACHERS[(s.mode, s.camera)](builder, scene)
    use_vp = s.rotation_estimate == "vanishing_points"
    recorder = builder.AddNamedSystem("desired_image", DesiredImageRecorder(
        num_markers=len(s.markers_T), record_time=record_time, rate_hz=s.camera_rate_hz,
        offset=STAGE / s.camera_rate_hz, num_directions=len(VP_DIRECTIONS) if use_vp else 0))
    for name in ("pixels", "valid"):
        builder.Connect(teacher.GetOutputPort(name), recorder.GetInputPort(name))
    if s.mode == "tbz" and s.camera == "rendered":
        builder.Connect(recorder.GetOutputPort("recorded"), teacher.GetInputPort("recorded"))

    servo = CONTROLLERS[s.controller](builder, s)
    servo.connect(builder, "pixels", onboard.GetOutputPort("pixels"))
    servo.connect(builder, "valid", onboard.GetOutputPort("valid"))
    servo.connect(builder, "p_star", recorder.GetOutputPort("p_star"))
    servo.connect(builder, "recorded", recorder.GetOutputPort("recorded"))
    if use_vp:
        builder.Connect(teacher.GetOutputPort("vanishing_points"),
                        recorder.GetInputPort("vanishing_points"))
        servo.connect(builder, "vanishing_points", onboard.GetOutputPort("vanishing_points"))
        servo.connect(builder, "q_star", recorder.GetOutputPort("q_star"))

    control_plant = make_control_plant()
    arm_ports = add_twist_to_arm(
        builder, control_plant=control_plant, frame_E=control_plant.GetFrameByName(FLANGE),
        w_E=servo.outputs["w_E"], v_E=servo.outputs["v_E"], q0=s.q0,
        control_rate_hz=s.control_rate_hz, time_step=s.time_step)
    arm_ports.connect_arm(builder, plant.get_state_output_port(arm),
                          plant.get_actuation_input_port(arm))
    if "X_WE" in servo.inputs:
        servo.connect(builder, "X_WE", arm_ports.mapper.GetOutputPort("X_WE"))

    out = servo.outputs
    logged = [("e_w", out["e_w"]), ("w_E", out["w_E"]), ("e_v", out["e_v"]),
              ("v_E", out["v_E"]), ("pixels", onboard.GetOutputPort("pixels")),
              ("p_star", recorder.GetOutputPort("p_star")), ("status", out["status"]),
              ("state", plant.get_state_output_port(arm))]
    for name in ("stage", "z1_star_hat", "caution", "features_in_use"):
        if name in out:
            logged.append((name, out[name]))
    logger, log_slices = _add_logger(builder, logged, 1.0 / s.camera_rate_hz)
    visualizer = None if meshcat is None else _add_meshcat(builder, scene, meshcat)
    diagram = builder.Build()
    diagram.set_name("teach_by_zooming" if s.mode == "tbz" else "teach_by_showing")
    return TbzDiagram(diagram, plant, arm, logger, log_slices, visualizer)
