"""Assemble the teach-by-zooming Diagram from a :class:`~tbz_drake.scenario.Scenario`.

teacher's camera -> desired-image recorder; on-board camera -> controller (one Diagram with the
socket's ports, :mod:`tbz_drake.controllers.socket`) -> the arm's twist-to-torque chain -> arm
(MultibodyPlant) -> body poses back to the cameras (docs/design.md section 6).

Each choice of the scenario is a config type with its own factory: the camera model makes the
cameras (:mod:`tbz_drake.cameras`), the teacher places the teaching camera
(:mod:`tbz_drake.teachers`), the controller builds its Diagram (:mod:`tbz_drake.controllers`)
and the arm drives the plant (:mod:`tbz_drake.arms`). This module only wires them.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import MeshcatVisualizer
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer

from tbz_drake.controllers.base import Calibration
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.scene import FLANGE, add_scene, check_geometry, make_control_plant
from tbz_drake.signals import is_yes
from tbz_drake.systems import DesiredImageRecorder, MeshcatOverlay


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
    """Name -> slice of the logged vector: the controller's socket outputs (``e_w, w_E, e_v,
    v_E, status, features_in_use`` and its optional ones), ``pixels``, ``p_star`` and ``state``
    (the arm's ``[q, v]``)."""
    controller: object = None
    """The controller's :class:`~tbz_drake.controllers.socket.ControllerSocket`."""
    visualizer: object = None
    """The ``MeshcatVisualizer`` when built with ``meshcat``."""
    link: object = None
    """The :class:`~tbz_drake.hardware.arm.RemoteLink` when the arm is behind LCM (then
    ``plant`` is an arm-only plant outside the diagram, for the kinematics), else None."""

    def positions(self, root_context):
        """The arm's joint positions now: the plant's, or the last measured over the link."""
        if self.link is None:
            return self.plant.GetPositions(self.plant.GetMyContextFromRoot(root_context),
                                           self.arm)
        reader = self.diagram.GetSubsystemByName("iiwa_status")
        state = reader.GetOutputPort("state").Eval(reader.GetMyContextFromRoot(root_context))
        return np.asarray(state)[:self.plant.num_positions(self.arm)]

    def link_report(self, root_context):
        """What crossed the link (None without one): for each camera, its frames received,
        missed and bad; the status messages seen; whether the commands ended held."""
        if self.link is None:
            return None
        report = {}
        for name in ("onboard_camera", "fixed_camera", "teach_camera"):
            if self.diagram.HasSubsystemNamed(f"{name}_images"):
                reader = self.diagram.GetSubsystemByName(f"{name}_images")
                frames = reader.GetOutputPort("frames").Eval(reader.GetMyContextFromRoot(
                    root_context))
                report[name] = {"received": int(frames[0]), "missed": int(frames[1]),
                                "bad": int(frames[2])}
        writer = self.diagram.GetSubsystemByName("iiwa_command")
        held, silent, count = writer.GetOutputPort("link").Eval(
            writer.GetMyContextFromRoot(root_context))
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
    schedule, X_WF = s.teacher.overlay_camera()
    overlay = builder.AddNamedSystem("meshcat_overlay", MeshcatOverlay(
        meshcat, A=s.A.matrix(), X_PC=s.X_EC.transform(), parent_body=scene.flange,
        marker_body=scene.plate, p_BM=s.target.markers_T, width=s.image_width,
        height=s.image_height, schedule=schedule, X_WF=X_WF, rate_hz=s.camera_rate_hz))
    builder.Connect(scene.plant.get_body_poses_output_port(), overlay.get_input_port())
    return visualizer


def build_diagram(scenario, meshcat=None, lcm=None, start=None, offline=False):
    """The named teach-by-zooming Diagram for ``scenario``; optional ``meshcat`` visualisation.

    With the arm behind LCM (``arm: !LcmIiwa``) the diagram holds no plant: it talks to the
    arm and the cameras over ``lcm`` (default a ``DrakeLcm`` on ``arm.lcm_url``), from the
    measured joints ``start`` (default: wait for the first status and check it against
    ``arm.q0``, :func:`tbz_drake.hardware.arm.wait_for_start`); ``meshcat`` is not used.
    ``offline`` builds it on a bus of this process (``memq://``) from ``arm.q0``, waiting for
    nothing: to draw or inspect the diagram.

    Returns a :class:`TbzDiagram`. Every subsystem is named: ``onboard_camera``, the teacher's
    camera (``fixed_camera`` in teach by zooming; ``teach_camera`` in teach by showing),
    ``desired_image``, ``controller`` (a Diagram: for ``!Tbz`` ``homography_estimator``,
    ``rotation_controller``, ``translation_controller`` and its stages),
    ``twist_to_joint_velocity``, ``joint_velocity_integrator``, ``arm_controller``, ``plant``,
    ``scene_graph``; ``meshcat_overlay`` with ``meshcat``. The arm starts at ``arm.q0`` in
    every context the diagram creates.

    Raises ``ValueError`` (see :func:`~tbz_drake.scene.check_geometry`) for a scenario that
    cannot start, and :class:`~tbz_drake.systems.RendererUnavailable` where a rendered camera's
    renderer cannot start.
    """
    s = scenario.check()
    builder = DiagramBuilder()
    link = None
    if s.arm.remote:
        control_plant = make_control_plant()
        arm_instance = control_plant.GetBodyByName(FLANGE).model_instance()
        check_geometry(s, control_plant, arm_instance)
        if offline:
            lcm, start = DrakeLcm("memq://"), s.arm.q0
        scene = link = s.arm.open_link(s, lcm=lcm, start=start)
        link.add_drain(builder)
        rig = None
    else:
        scene = add_scene(builder, s)
        check_geometry(s, scene.plant, scene.arm)
        s.camera.prepare(scene.scene_graph)
        rig = scene.rig

    onboard = s.camera.add_onboard(builder, scene)
    teacher = s.teacher.add_to(builder, scene)
    rate = s.camera_rate_hz
    recorder = builder.AddNamedSystem("desired_image", DesiredImageRecorder(
        num_markers=len(s.target.markers_T), record_time=teacher.record_time, rate_hz=rate,
        offset=phase_offset(Phase.RECORD, rate), frames=teacher.frames,
        num_directions=0 if rig is None else len(rig.directions_B),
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
    arm = s.arm.add_to(builder, scene, controller.output("w_E"), controller.output("v_E"))
    sources = {"pixels": lambda: onboard.pixels, "valid": lambda: onboard.valid,
               "p_star": lambda: recorder.GetOutputPort("p_star"),
               "recorded": lambda: recorder.GetOutputPort("recorded"),
               "X_WE": lambda: arm.X_WE,
               "vanishing_points": lambda: onboard.vanishing_points,
               "q_star": lambda: recorder.GetOutputPort("q_star")}
    for name in controller.inputs:
        builder.Connect(sources[name](), controller.input(name))
    for name, port in arm.inputs.items():  # the QP mapper's view of the features
        builder.Connect(sources[name](), port)

    logged = [(name, controller.output(name)) for name in controller.outputs]
    state = (arm.state if link is not None
             else scene.plant.get_state_output_port(scene.arm))
    logged += [("pixels", onboard.pixels), ("p_star", recorder.GetOutputPort("p_star")),
               ("state", state), ("mapper_bound", arm.bound)]
    logger, log_slices = _add_logger(builder, logged, 1.0 / rate)
    visualizer = None
    if meshcat is not None and link is None:
        visualizer = _add_meshcat(builder, scene, meshcat)
    diagram = builder.Build()
    diagram.set_name(s.teacher.diagram_name + ("_over_lcm" if link is not None else ""))
    if link is None:
        control_plant, arm_instance = scene.plant, scene.arm
    return TbzDiagram(diagram, control_plant, arm_instance, logger, log_slices, controller,
                      visualizer, link)
