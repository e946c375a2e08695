"""Assemble the teach-by-zooming Diagram from a :class:`~tbz_drake.scenario.Scenario`.

fixed (zooming) camera -> desired-image recorder; on-board camera -> homography estimator ->
rotation and translation controllers -> twist to joint velocity -> joint-velocity integrator ->
InverseDynamicsController -> arm (MultibodyPlant) -> body poses back to the cameras
(DESIGN.md section 4).
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import MeshcatVisualizer
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import (
    ConstantValueSource,
    ConstantVectorSource,
    LogVectorOutput,
    Multiplexer,
)

from tbz_drake.replay import MeshcatOverlay
from tbz_drake.scenario import VP_DIRECTIONS
from tbz_drake.systems import (
    DesiredImageRecorder,
    BaselineServoController,
    EndEffectorTwistToJointVelocity,
    HomographyEstimator,
    IdealPointCamera,
    JointVelocityIntegrator,
    KltFeatureTracker,
    MarkerFeatureExtractor,
    RotationController,
    TranslationController,
    ZoomSchedule,
    add_renderer,
    make_fixed_camera,
    make_onboard_camera,
)
from tbz_drake.vision.markers import plane_layout

def _models_dir():
    """``models/`` of a source checkout, else the installed ``tbz_drake_models`` package."""
    checkout = Path(__file__).resolve().parents[1] / "models"
    if (checkout / "package.xml").is_file():
        return checkout
    import tbz_drake_models

    return Path(tbz_drake_models.__file__).resolve().parent


MODELS = _models_dir()
ARM_URL = "package://tbz_drake_models/iiwa_like.urdf"
FLANGE = "iiwa_link_ee"
#: InverseDynamicsController gains (per joint): stiff enough to track the integrated command.
KP, KI, KD = 400.0, 0.0, 40.0
#: Within a camera frame the systems update in order: camera, then recorder and estimator, then
#: the controllers, each this fraction of the frame period after the one before.
STAGE = 1e-3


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


def add_parser(plant):
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(MODELS / "package.xml"))
    return parser


def add_arm(plant):
    """The iiwa-like arm, base welded to the world; returns its model instance."""
    arm = add_parser(plant).AddModels(url=ARM_URL)[0]
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0", arm))
    return arm


def make_control_plant():
    """An arm-only plant for the controllers (Jacobians, inverse dynamics)."""
    plant = MultibodyPlant(0.0)
    add_arm(plant)
    plant.Finalize()
    return plant


def body_poses_at(plant, q):
    """The plant's body poses (world frame) with the arm at ``q``."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    return [plant.EvalBodyPoseInWorld(context, plant.get_body(BodyIndex(index)))
            for index in range(plant.num_bodies())]


def add_scene(builder, scenario):
    """The plant and scene graph of ``scenario``: the arm, the target on its stand and, with
    ``rotation_estimate: vanishing_points``, the rig. Returns ``(plant, scene_graph, arm)``."""
    s = scenario
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, s.time_step)
    arm = add_arm(plant)
    parser = add_parser(plant)
    target = parser.AddModels(url="package://tbz_drake_models/target.sdf")[0]
    stand = parser.AddModels(url="package://tbz_drake_models/stand.sdf")[0]
    X_WT = s.X_WT.transform()
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("plate", target), X_WT)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", stand),
                     X_WT @ RigidTransform([0.0, 0.0, -0.01]))
    if s.rotation_estimate == "vanishing_points":
        rig = parser.AddModels(url="package://tbz_drake_models/vp_rig.sdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("rig", rig),
                         s.X_WV.transform())
    plant.Finalize()
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    return plant, scene_graph, arm


def check_geometry(scenario, plant, arm):
    """Raise ``ValueError`` naming the field when ``scenario`` cannot start: a joint angle
    outside the arm's limits, or the target behind or outside the image of a camera that must
    see it (the on-board camera at ``q0``; the teach pose in TBS; the fixed camera after its
    zoom in TBZ)."""
    s = scenario
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    for name in ("q0", "q_teach"):
        q = np.asarray(getattr(s, name), dtype=float)
        bad = np.flatnonzero((q < lower - 1e-9) | (q > upper + 1e-9))
        if bad.size:
            k = bad[0]
            raise ValueError(f"{name}: joint {k + 1} is {q[k]:.3f} rad, outside its limits "
                             f"[{lower[k]:.3f}, {upper[k]:.3f}]")
    flange = plant.GetBodyByName(FLANGE, arm).index()
    X_WT = s.X_WT.matrix()
    p_WM = np.asarray(s.markers_T, dtype=float) @ X_WT[:3, :3].T + X_WT[:3, 3]

    def onboard(q):
        return body_poses_at(plant, q)[flange].GetAsMatrix4() @ s.X_EC.matrix()

    views = [("q0", onboard(s.q0), s.A.matrix(), "the on-board camera")]
    if s.mode == "tbs":
        views.append(("q_teach", onboard(s.q_teach), s.A.matrix(),
                      "the on-board camera at the teach pose"))
    else:
        views.append(("X_WF", s.X_WF.matrix(), s.A_star.matrix(),
                      "the fixed camera after its zoom"))
    for name, X_WC, A, what in views:
        X_CW = np.linalg.inv(X_WC)
        p_CM = p_WM @ X_CW[:3, :3].T + X_CW[:3, 3]
        depth = p_CM[:, 2]
        if depth.min() <= 1e-6:
            k = int(depth.argmin())
            raise ValueError(f"{name}: the target is behind {what} (marker {k + 1} at depth "
                             f"{depth[k]:.3f} m)")
        uv = (p_CM / depth[:, None]) @ A.T
        outside = ((uv[:, 0] < 0) | (uv[:, 0] > s.image_width) | (uv[:, 1] < 0)
                   | (uv[:, 1] > s.image_height))
        if outside.any():
            k = int(np.flatnonzero(outside)[0])
            raise ValueError(f"{name}: marker {k + 1} is outside the {s.image_width}x"
                             f"{s.image_height} image of {what} (u = {uv[k, 0]:.1f}, "
                             f"v = {uv[k, 1]:.1f} px)")


def marker_extractor(scenario):
    """The feature extractor of ``scenario``'s rendered cameras (the target's 4 markers,
    perspective-corrected with their layout)."""
    layout = plane_layout(scenario.markers_T)
    if scenario.features == "klt":
        return KltFeatureTracker(layout=layout, rate_hz=scenario.camera_rate_hz,
                                 offset=STAGE / (2.0 * scenario.camera_rate_hz))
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
        extractor=MarkerFeatureExtractor(layout=plane_layout(scenario.markers_T)))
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


@dataclass
class ArmPorts:
    """What :func:`add_twist_to_arm` added, and the ports to wire to the arm."""

    mapper: object
    integrator: object
    arm_controller: object
    arm_state: tuple
    """Inputs (two) that need the arm's ``[q, v]``: the Jacobian's and the inverse dynamics'."""
    actuation: object
    """Output: joint torques for ``plant.get_actuation_input_port(arm)``."""

    def connect_arm(self, builder, state_output, actuation_input):
        """Connect the arm's state output to both ``arm_state`` inputs, and ``actuation`` to
        its actuation input."""
        for port in self.arm_state:
            builder.Connect(state_output, port)
        builder.Connect(self.actuation, actuation_input)


@dataclass
class TbzControllerPorts(ArmPorts):
    """What :func:`add_tbz_controller` added, and the ports to wire."""

    estimator: object
    rotation: object
    translation: object
    pixels: object
    """Input: the on-board camera's pixels (2N)."""
    valid: object
    """Input: their validity flags (N)."""
    p_star: object
    """Input: the desired pixels (2N)."""
    recorded: object
    """Input: 1 once ``p_star`` holds the desired image."""


def add_tbz_controller(builder, *, control_plant, frame_E, num_markers, A_hat, R_EC_hat,
                       Z1_star_hat, gains, q0, camera_rate_hz=30.0, control_rate_hz=30.0,
                       time_step=2e-3, num_directions=0, kp=KP, kd=KD):
    """Add the teach-by-zooming controller to ``builder``, for any arm.

    The chain is :class:`~tbz_drake.systems.HomographyEstimator` (eqs. 18-28) ->
    :class:`~tbz_drake.systems.RotationController` (eq. 42) and
    :class:`~tbz_drake.systems.TranslationController` (eq. 60) ->
    :class:`~tbz_drake.systems.EndEffectorTwistToJointVelocity` (Jacobian of ``frame_E`` in
    ``control_plant``, an arm-only plant) -> :class:`~tbz_drake.systems.JointVelocityIntegrator`
    (from ``q0``, clamped to the joint limits) -> ``InverseDynamicsController`` (gains ``kp``,
    ``kd``). ``A_hat`` and ``R_EC_hat`` are the estimates of the camera's intrinsics and its
    rotation in ``frame_E``; ``gains`` has ``lambda_w, k_n0, k_n1, k_n2``.

    Returns :class:`TbzControllerPorts`: connect the camera to ``pixels`` and ``valid``, a
    desired image to ``p_star`` and ``recorded``, and the arm with
    :meth:`TbzControllerPorts.connect_arm`.
    """
    frame = 1.0 / camera_rate_hz
    R_EC_hat = np.asarray(R_EC_hat, dtype=float)
    estimator = builder.AddNamedSystem("homography_estimator", HomographyEstimator(
        num_markers=num_markers, A_hat=A_hat, rate_hz=camera_rate_hz, offset=2 * STAGE * frame,
        num_directions=num_directions))
    rotation = builder.AddNamedSystem("rotation_controller", RotationController(
        R_EC_hat=R_EC_hat, lambda_w=gains["lambda_w"], rate_hz=camera_rate_hz,
        offset=3 * STAGE * frame))
    builder.Connect(estimator.GetOutputPort("R_hat_d"), rotation.GetInputPort("R_hat_d"))
    builder.Connect(estimator.GetOutputPort("status"), rotation.GetInputPort("status"))
    translation = builder.AddNamedSystem("translation_controller", TranslationController(
        R_EC_hat=R_EC_hat, Z1_star_hat=Z1_star_hat, gains=dict(gains), rate_hz=camera_rate_hz,
        offset=3 * STAGE * frame))
    for name in ("m1_hat", "m1d_hat", "alpha_1", "status"):
        builder.Connect(estimator.GetOutputPort(name), translation.GetInputPort(name))
    arm = add_twist_to_arm(builder, control_plant=control_plant, frame_E=frame_E,
                           w_E=rotation.GetOutputPort("w_E"), v_E=translation.GetOutputPort("v_E"),
                           q0=q0, control_rate_hz=control_rate_hz, time_step=time_step, kp=kp,
                           kd=kd)
    return TbzControllerPorts(
        **vars(arm), estimator=estimator, rotation=rotation, translation=translation,
        pixels=estimator.GetInputPort("pixels"), valid=estimator.GetInputPort("valid"),
        p_star=estimator.GetInputPort("p_star"), recorded=estimator.GetInputPort("recorded"))


def add_twist_to_arm(builder, *, control_plant, frame_E, w_E, v_E, q0, control_rate_hz=30.0,
                     time_step=2e-3, kp=KP, kd=KD):
    """From an end-effector twist (output ports ``w_E``, ``v_E``) to arm torques:
    :class:`~tbz_drake.systems.EndEffectorTwistToJointVelocity` ->
    :class:`~tbz_drake.systems.JointVelocityIntegrator` -> ``InverseDynamicsController``.
    Returns :class:`ArmPorts`."""
    mapper = builder.AddNamedSystem("twist_to_joint_velocity", EndEffectorTwistToJointVelocity(
        plant=control_plant, frame_E=frame_E))
    builder.Connect(w_E, mapper.GetInputPort("w_E"))
    builder.Connect(v_E, mapper.GetInputPort("v_E"))
    integrator = builder.AddNamedSystem("joint_velocity_integrator", JointVelocityIntegrator(
        q0=q0, q_lower=control_plant.GetPositionLowerLimits(),
        q_upper=control_plant.GetPositionUpperLimits(), rate_hz=control_rate_hz,
        time_step=time_step))
    builder.Connect(mapper.get_output_port(), integrator.get_input_port())
    nq = control_plant.num_positions()
    arm_controller = builder.AddNamedSystem("arm_controller", InverseDynamicsController(
        control_plant, np.full(nq, kp), np.full(nq, KI), np.full(nq, kd), False))
    builder.Connect(integrator.get_output_port(), arm_controller.get_input_port_desired_state())
    return ArmPorts(mapper=mapper, integrator=integrator, arm_controller=arm_controller,
                    arm_state=(mapper.GetInputPort("state"),
                               arm_controller.get_input_port_estimated_state()),
                    actuation=arm_controller.get_output_port_control())


def build_diagram(scenario, meshcat=None):
    """The named teach-by-zooming Diagram for ``scenario``; optional ``meshcat`` visualisation.

    Returns a :class:`TbzDiagram`. Every subsystem is named (``fixed_camera``,
    ``onboard_camera``, ``desired_image``, ``homography_estimator``, ``rotation_controller``,
    ``translation_controller``, ``twist_to_joint_velocity``, ``joint_velocity_integrator``,
    ``arm_controller``, ``plant``, ``scene_graph``; ``teach_camera`` in teach by showing;
    ``meshcat_overlay`` with ``meshcat``).
    Raises ``ValueError`` (see :func:`check_geometry`) for a scenario that cannot start.
    With ``camera: rendered`` the cameras are the Diagrams of
    :mod:`tbz_drake.systems.rendered_camera`, with the same ``pixels``, ``valid`` and
    ``intrinsics`` outputs; raises :class:`~tbz_drake.systems.RendererUnavailable` if the
    renderer cannot start.
    """
    scenario.check()
    s = scenario
    builder = DiagramBuilder()
    plant, scene_graph, arm = add_scene(builder, s)
    check_geometry(s, plant, arm)
    use_vp = s.rotation_estimate == "vanishing_points"
    rendered = s.camera == "rendered"
    if rendered:
        add_renderer(scene_graph, s.render_backend)

    control_plant = make_control_plant()
    n = len(s.markers_T)
    plate = plant.GetBodyByName("plate").index()
    flange = plant.GetBodyByName(FLANGE, arm).index()
    A, A_hat = s.A.matrix(), s.A_hat.matrix()
    X_EC_hat = s.X_EC_hat.matrix()
    camera_args = dict(marker_body=plate, p_BM=s.markers_T, width=s.image_width,
                       height=s.image_height, rate_hz=s.camera_rate_hz, noise_px=s.noise_px,
                       quantize=s.quantize)
    onboard_args = dict(camera_args)
    n_vp = len(VP_DIRECTIONS) if use_vp else 0
    if use_vp:
        onboard_args.update(rig_body=plant.GetBodyByName("rig").index(),
                            directions_B=VP_DIRECTIONS)
    if rendered:
        onboard = add_rendered_onboard_camera(builder, s, plant, scene_graph, arm,
                                              "onboard_camera")
    else:
        faults = [(f.marker - 1, f.start, f.end, f.kind) for f in s.feature_faults]
        onboard = builder.AddNamedSystem("onboard_camera", IdealPointCamera(
            schedule=ZoomSchedule(A, A), X_PC=s.X_EC.transform(), parent_body=flange,
            seed=s.seed, faults=faults, **onboard_args))
        builder.Connect(plant.get_body_poses_output_port(), onboard.get_input_port())

    zoom = ZoomSchedule(s.A_f.matrix(), s.A_star.matrix(), s.zoom_start, s.zoom_end)
    if s.mode == "tbz" and rendered:
        teacher = builder.AddNamedSystem("fixed_camera", make_fixed_camera(
            schedule=zoom, X_PC=s.X_WF.transform(), width=s.image_width,
            height=s.image_height, rate_hz=s.camera_rate_hz, supersample=s.render_supersample,
            extractor=marker_extractor(s)))
        builder.Connect(scene_graph.get_query_output_port(), teacher.GetInputPort("query_object"))
        record_time = s.zoom_end
    elif s.mode == "tbz":
        teacher = builder.AddNamedSystem("fixed_camera", IdealPointCamera(
            schedule=zoom, X_PC=s.X_WF.transform(), seed=s.seed + 1, **camera_args))
        builder.Connect(plant.get_body_poses_output_port(), teacher.get_input_port())
        record_time = s.zoom_end
    elif rendered:
        pixels, valid, _ = render_teach_image(s)
        teacher = builder.AddNamedSystem("teach_camera", _teach_image_source(pixels, valid))
        record_time = 0.0
    else:
        # Teach by showing: the on-board camera's model, with the arm at the teach pose.
        teacher = builder.AddNamedSystem("teach_camera", IdealPointCamera(
            schedule=ZoomSchedule(A, A), X_PC=s.X_EC.transform(), parent_body=flange,
            seed=s.seed + 1, **onboard_args))
        poses = builder.AddNamedSystem("teach_pose", ConstantValueSource(
            AbstractValue.Make(body_poses_at(plant, s.q_teach))))
        builder.Connect(poses.get_output_port(), teacher.get_input_port())
        record_time = 0.0
    frame = 1.0 / s.camera_rate_hz
    recorder = builder.AddNamedSystem("desired_image", DesiredImageRecorder(
        num_markers=n, record_time=record_time, rate_hz=s.camera_rate_hz, offset=STAGE * frame,
        num_directions=n_vp))
    builder.Connect(teacher.GetOutputPort("pixels"), recorder.GetInputPort("pixels"))
    builder.Connect(teacher.GetOutputPort("valid"), recorder.GetInputPort("valid"))
    if s.mode == "tbz" and rendered:
        builder.Connect(recorder.GetOutputPort("recorded"), teacher.GetInputPort("recorded"))

    if s.controller == "tbz":
        controller = add_tbz_controller(
            builder, control_plant=control_plant, frame_E=control_plant.GetFrameByName(FLANGE),
            num_markers=n, A_hat=A_hat, R_EC_hat=X_EC_hat[:3, :3], Z1_star_hat=s.Z1_star_hat,
            gains=s.gains.as_dict(), q0=s.q0, camera_rate_hz=s.camera_rate_hz,
            control_rate_hz=s.control_rate_hz, time_step=s.time_step, num_directions=n_vp)
        estimator = controller.estimator
        rotation, translation = controller.rotation, controller.translation
        status_port = estimator.GetOutputPort("status")
        ports = dict(pixels=controller.pixels, valid=controller.valid, p_star=controller.p_star,
                     recorded=controller.recorded)
    else:
        baseline = builder.AddNamedSystem(f"{s.controller}_controller", BaselineServoController(
            kind=s.controller, num_markers=n, A_hat=A_hat, R_EC_hat=X_EC_hat[:3, :3],
            Z1_star_hat=s.Z1_star_hat, gain=s.baseline_gain, interaction=s.ibvs_interaction,
            rate_hz=s.camera_rate_hz, offset=2 * STAGE * frame))
        controller = add_twist_to_arm(
            builder, control_plant=control_plant, frame_E=control_plant.GetFrameByName(FLANGE),
            w_E=baseline.GetOutputPort("w_E"), v_E=baseline.GetOutputPort("v_E"), q0=s.q0,
            control_rate_hz=s.control_rate_hz, time_step=s.time_step)
        rotation = translation = baseline
        status_port = baseline.GetOutputPort("status")
        ports = {name: baseline.GetInputPort(name)
                 for name in ("pixels", "valid", "p_star", "recorded")}
    builder.Connect(onboard.GetOutputPort("pixels"), ports["pixels"])
    builder.Connect(onboard.GetOutputPort("valid"), ports["valid"])
    builder.Connect(recorder.GetOutputPort("p_star"), ports["p_star"])
    builder.Connect(recorder.GetOutputPort("recorded"), ports["recorded"])
    controller.connect_arm(builder, plant.get_state_output_port(arm),
                           plant.get_actuation_input_port(arm))
    if use_vp:
        builder.Connect(teacher.GetOutputPort("vanishing_points"),
                        recorder.GetInputPort("vanishing_points"))
        builder.Connect(onboard.GetOutputPort("vanishing_points"),
                        controller.estimator.GetInputPort("vanishing_points"))
        builder.Connect(recorder.GetOutputPort("q_star"),
                        controller.estimator.GetInputPort("q_star"))

    logged = [("e_w", rotation.GetOutputPort("e_w")), ("w_E", rotation.GetOutputPort("w_E")),
              ("e_v", translation.GetOutputPort("e_v")), ("v_E", translation.GetOutputPort("v_E")),
              ("pixels", onboard.GetOutputPort("pixels")),
              ("p_star", recorder.GetOutputPort("p_star")),
              ("status", status_port),
              ("state", plant.get_state_output_port(arm))]
    sizes = [port.size() for _, port in logged]
    mux = builder.AddNamedSystem("log_signals", Multiplexer(sizes))
    log_slices, start = {}, 0
    for k, ((name, port), size) in enumerate(zip(logged, sizes)):
        builder.Connect(port, mux.get_input_port(k))
        log_slices[name] = slice(start, start + size)
        start += size
    logger = LogVectorOutput(mux.get_output_port(), builder, frame)
    logger.set_name("log")
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
        overlay = builder.AddNamedSystem("meshcat_overlay", MeshcatOverlay(
            meshcat, A=A, X_PC=s.X_EC.transform(), parent_body=flange, marker_body=plate,
            p_BM=s.markers_T, width=s.image_width, height=s.image_height,
            schedule=zoom if s.mode == "tbz" else None, X_WF=s.X_WF.transform(),
            rate_hz=s.camera_rate_hz))
        builder.Connect(plant.get_body_poses_output_port(), overlay.get_input_port())
    diagram = builder.Build()
    diagram.set_name("teach_by_zooming" if s.mode == "tbz" else "teach_by_showing")
    return TbzDiagram(diagram, plant, arm, logger, log_slices, visualizer)
