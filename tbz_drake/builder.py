"""Assemble the teach-by-zooming Diagram from a :class:`~tbz_drake.scenario.Scenario`.

teacher's camera -> desired-image recorder; on-board camera -> controller (one Diagram with the
socket's ports, :mod:`tbz_drake.controllers.socket`) -> the arm's twist-to-torque chain -> arm
(MultibodyPlant) -> body poses back to the cameras (docs/design.md section 6).

Each choice of the scenario is a config type with its own factory: the camera model makes the
cameras (:mod:`tbz_drake.cameras`), the teacher places the teaching camera
(:mod:`tbz_drake.teachers`), the controller builds its Diagram (:mod:`tbz_drake.controllers`)
and the arm drives the plant (:mod:`tbz_drake.arms`). This module only wires them.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import MeshcatVisualizer
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from tbz_drake.controllers.base import Calibration
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.recovery import add_recovery
from tbz_drake.scene import check_geometry
from tbz_drake.signals import is_yes
from tbz_drake.systems import DesiredImageRecorder, MeshcatOverlay


@dataclass
class TbzDiagram:
    """The built diagram and handles to what a caller needs to read."""

    diagram: object
    scene: object
    """The :class:`~tbz_drake.scene.Scene` the arm made (its ``plant`` is None for an arm
    behind a link)."""
    socket: object
    """The arm's :class:`~tbz_drake.arms.base.ArmSocket`."""
    logger: object
    """One VectorLogSink of every logged signal, side by side (one sink is much cheaper than
    one per signal); :meth:`logs` splits it."""
    log_slices: dict
    """Name -> slice of the logged vector: the controller's socket outputs (``e_w, w_E, e_v,
    v_E, status, features_in_use`` and its optional ones), ``pixels``, ``p_star``, ``state``
    (the arm's ``[q, v]``), ``mapper_bound`` and, with ``recovery: !BackOut``,
    ``backing_out``."""
    controller: object = None
    """The controller's :class:`~tbz_drake.controllers.socket.ControllerSocket`."""
    visualizer: object = None
    """The ``MeshcatVisualizer`` when built with ``meshcat``."""
    frames: dict = field(default_factory=dict)
    """Camera name -> its ``[received, missed, bad]`` output, for the cameras whose images come
    over a link."""

    @property
    def plant(self):
        """The scene's plant (None for an arm behind a link)."""
        return self.scene.plant

    @property
    def link(self):
        """The arm's link-health output where it is behind a link, else None."""
        return self.socket.link

    def _eval(self, port, root_context):
        return port.Eval(port.get_system().GetMyContextFromRoot(root_context))

    def positions(self, root_context):
        """The arm's measured positions now (the plant's positions)."""
        n = self.scene.scenario.arm.kinematics().num_positions
        return np.asarray(self._eval(self.socket.state, root_context))[:n]

    def link_report(self, root_context):
        """What crossed the link (None without one): for each camera, its frames received,
        missed and bad; the status messages seen; whether the commands ended held."""
        if self.link is None:
            return None
        report = {}
        for name, port in self.frames.items():
            frames = self._eval(port, root_context)
            report[name] = {"received": int(frames[0]), "missed": int(frames[1]),
                            "bad": int(frames[2])}
        held, silent, count = self._eval(self.link, root_context)
        report["status_messages"] = int(count)
        report["held"] = bool(is_yes(held))
        report["silent_s"] = float(silent)
        return report

    def logs(self, root_context):
        """``(t, {name: (T, k) array})`` of the logged signals, sampled once a camera frame."""
        log = self.logger.FindLog(root_context)
        data = log.data().T
        return log.sample_times(), {name: data[:, sl] for name, sl in self.log_slices.items()}


def _add_logger(builder, logged, period):
    sizes = [port.size() for _, port in logged]
    mux = builder.AddNamedSystem("log_signals", Multiplexer(sizes))
    log_slices, start = {}, 0
    for k, ((name, port), size) in enumerate(zip(logged, sizes, strict=False)):
        builder.Connect(port, mux.get_input_port(k))
        log_slices[name] = slice(start, start + size)
        start += size
    logger = LogVectorOutput(mux.get_output_port(), builder, period)
    logger.set_name("log")
    return logger, log_slices


def _add_meshcat(builder, scene, meshcat):
    s = scene.scenario
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene.scene_graph, meshcat)
    schedule, X_WF = s.teacher.overlay_camera()
    overlay = builder.AddNamedSystem("meshcat_overlay", MeshcatOverlay(
        meshcat, A=s.A.matrix(), X_PC=scene.mount(s.X_EC.transform()), parent_body=scene.flange,
        marker_body=scene.plate, p_BM=s.target.markers_T, width=s.image_width,
        height=s.image_height, schedule=schedule, X_WF=X_WF, rate_hz=s.camera_rate_hz))
    builder.Connect(scene.body_poses, overlay.get_input_port())
    return visualizer


def build_diagram(scenario, meshcat=None, lcm=None, start=None, offline=False):
    """The named teach-by-zooming Diagram for ``scenario``; optional ``meshcat`` visualisation.

    The arm makes the scene (``scenario.arm.make_scene``) and adds its systems
    (``scenario.arm.add_to``), which return its socket; the builder wires the socket and asks
    nothing else of the arm. ``lcm``, ``start`` and ``offline`` are for an arm behind a link
    (``arm: !LcmIiwa``): its diagram holds no plant and talks to the arm and the cameras over
    ``lcm`` (default a ``DrakeLcm`` on ``arm.lcm_url``), from the measured joints ``start``
    (default: wait for the first status and check it against ``arm.q0``); ``offline`` builds
    it on a bus of this process (``memq://``) from ``arm.q0``, waiting for nothing, to draw or
    inspect the diagram. Such a diagram has no scene to show in ``meshcat``.

    Returns a :class:`TbzDiagram`. Every subsystem is named: ``onboard_camera``, the teacher's
    camera (``fixed_camera`` in teach by zooming; ``teach_camera`` in teach by showing),
    ``desired_image``, ``controller`` (a Diagram: for ``!Tbz`` ``homography_estimator``,
    ``rotation_controller``, ``translation_controller`` and its stages), the arm's systems
    (for a jointed arm ``twist_to_joint_velocity``, ``joint_velocity_integrator``,
    ``arm_controller``, ``plant``; for ``!FreeFlying`` ``free_flying_body``), ``scene_graph``;
    ``meshcat_overlay`` with ``meshcat``. The arm starts at its ``q0`` in every context the
    diagram creates.

    Raises ``ValueError`` (see :func:`~tbz_drake.scene.check_geometry`) for a scenario that
    cannot start, and :class:`~tbz_drake.systems.RendererUnavailable` where a rendered camera's
    renderer cannot start.
    """
    s = scenario.check()
    check_geometry(s)
    builder = DiagramBuilder()
    scene = s.arm.make_scene(builder, s, lcm=lcm, start=start, offline=offline)
    s.camera.prepare(scene.scene_graph)

    onboard = s.camera.add_onboard(builder, scene)
    teacher = s.teacher.add_to(builder, scene)
    rate = s.camera_rate_hz
    recorder = builder.AddNamedSystem("desired_image", DesiredImageRecorder(
        num_markers=len(s.target.markers_T), record_time=teacher.record_time, rate_hz=rate,
        offset=phase_offset(Phase.RECORD, rate), frames=teacher.frames,
        num_directions=0 if scene.rig is None else len(scene.rig.directions_B),
        frame_time=teacher.frame_time is not None))
    if teacher.frame_time is not None:
        builder.Connect(teacher.frame_time, recorder.GetInputPort("frame_time"))
    builder.Connect(teacher.pixels, recorder.GetInputPort("pixels"))
    builder.Connect(teacher.valid, recorder.GetInputPort("valid"))
    if teacher.vanishing_points is not None:
        builder.Connect(teacher.vanishing_points, recorder.GetInputPort("vanishing_points"))
    if teacher.recorded is not None:
        builder.Connect(recorder.GetOutputPort("recorded"), teacher.recorded)

    controller = s.controller.build(Calibration.of(s))
    builder.AddSystem(controller.diagram)
    arm = s.arm.add_to(builder, scene)
    w_E, v_E, backing_out = add_recovery(builder, s.recovery, controller.output("w_E"),
                                         controller.output("v_E"), controller.output("status"),
                                         onboard.pixels, onboard.valid, arm.X_WE, s)
    builder.Connect(w_E, arm.w_E)
    builder.Connect(v_E, arm.v_E)
    sources = {"pixels": lambda: onboard.pixels, "valid": lambda: onboard.valid,
               "p_star": lambda: recorder.GetOutputPort("p_star"),
               "recorded": lambda: recorder.GetOutputPort("recorded"),
               "X_WE": lambda: arm.X_WE,
               "vanishing_points": lambda: onboard.vanishing_points,
               "q_star": lambda: recorder.GetOutputPort("q_star"),
               "frame_time": lambda: onboard.frame_time}
    for name in controller.inputs:
        builder.Connect(sources[name](), controller.input(name))
    if "stage" in controller.outputs:  # a controller with a precision stage
        sources["stage"] = lambda: controller.output("stage")
    for name, port in arm.inputs.items():  # e.g. the QP mapper's view of the features
        if name == "stage" and name not in sources:
            continue  # without it the mapper stops a joint at its limit: nothing to connect
        builder.Connect(sources[name](), port)

    logged = [(name, controller.output(name)) for name in controller.outputs]
    logged += [("pixels", onboard.pixels), ("p_star", recorder.GetOutputPort("p_star")),
               ("state", arm.state), ("mapper_bound", arm.bound)]
    if backing_out is not None:
        logged.append(("backing_out", backing_out))
    logger, log_slices = _add_logger(builder, logged, 1.0 / rate)
    visualizer = None
    if meshcat is not None and scene.scene_graph is not None:
        visualizer = _add_meshcat(builder, scene, meshcat)
    frames = {}
    for camera in (onboard, teacher.camera):
        if camera is not None and camera.frames is not None:
            frames[camera.system.get_name()] = camera.frames
    diagram = builder.Build()
    diagram.set_name(s.teacher.diagram_name + ("_over_lcm" if arm.link is not None else ""))
    return TbzDiagram(diagram, scene, arm, logger, log_slices, controller, visualizer, frames)
