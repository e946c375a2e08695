"""The station: a diagram that stands in for the hardware behind ``arm: !LcmIiwa`` and
``camera: !LcmImages``, as Drake's ``hardware_sim.py`` stands in for a robot
(docs/hardware.md).

It simulates the arm, the target and both cameras (rendered), takes joint-position commands
from ``lcmt_iiwa_command`` (the driver's position mode: Drake's
``StateInterpolatorWithDiscreteDerivative`` and ``InverseDynamicsController``, as its
simulated iiwa driver does), publishes ``lcmt_iiwa_status`` at the driver's rate and each
camera's images as ``lcmt_image_array`` at the camera's rate, and can drop a fraction of the
image messages.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from drake import lcmt_iiwa_command
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmSubscriberSystem
from pydrake.systems.primitives import (
    ConstantValueSource,
    ConstantVectorSource,
    StateInterpolatorWithDiscreteDerivative,
    TrajectorySource,
)
from pydrake.systems.sensors import ImageRgba8U
from pydrake.trajectories import PiecewisePolynomial

from tbz_drake.arms import KD, KI, KP
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.scene import add_scene, check_geometry, make_control_plant
from tbz_drake.signals import NO, YES
from tbz_drake.systems.lcm_link import (
    IiwaCommandReader,
    IiwaStatusPublisher,
    LcmDrain,
    LcmImagePublisher,
)
from tbz_drake.systems.rendered_camera import OnboardRenderedCamera, ZoomingRenderedCamera
from tbz_drake.teachers import Zooming


def station_scenario(scenario):
    """The scenario the station simulates: ``scenario``'s with the arm ``!Simulated`` (at
    ``arm.q0``, with ``arm.time_step``) and the cameras ``!Rendered``. Raises ``ValueError``
    unless ``scenario`` has ``arm: !LcmIiwa`` and ``camera: !LcmImages``."""
    s = scenario.check()
    if not getattr(s.arm, "remote", False):
        raise ValueError(f"arm: the station stands in for an arm over LCM; use arm: "
                         f"!LcmIiwa {{}} (and camera: !LcmImages {{}}), got "
                         f"!{type(s.arm).__name__}")
    return dataclasses.replace(s, arm=s.arm.simulated(), camera=s.camera.rendered())


@dataclass
class StationDiagram:
    """The built station and handles to what its command line reports."""

    diagram: object
    plant: object
    arm: object
    lcm: object
    scenario: object
    """The scenario it simulates (:func:`station_scenario`)."""

    def counts(self, root_context):
        """``{"commands": [valid, ignored], "<camera>": [published, dropped], ...}``."""
        out = {}
        for name in ("iiwa_command", "onboard_camera_publisher", "teacher_camera_publisher"):
            system = self.diagram.GetSubsystemByName(name)
            port = system.GetOutputPort("commands" if name == "iiwa_command" else "frames")
            out[name] = [int(x) for x in port.Eval(system.GetMyContextFromRoot(root_context))]
        return out


def build_station(scenario, lcm=None, drop_fraction=0.0, seed=0):
    """The station's Diagram for ``scenario`` (``arm: !LcmIiwa``, ``camera: !LcmImages``), on
    ``lcm`` (default a ``DrakeLcm`` on ``arm.lcm_url``), dropping ``drop_fraction`` of the
    image messages of each camera (the same frames for the same ``seed``). Returns a
    :class:`StationDiagram`. Raises ``ValueError`` for a scenario it cannot serve, and
    :class:`~tbz_drake.systems.RendererUnavailable` where the renderer cannot start."""
    link_arm, link_camera = scenario.arm, scenario.camera
    s = station_scenario(scenario)
    if not 0.0 <= drop_fraction < 1.0:
        raise ValueError(f"drop_fraction: must be from 0 to below 1, got {drop_fraction:g}")
    lcm = lcm if lcm is not None else DrakeLcm(link_arm.lcm_url)
    builder = DiagramBuilder()
    scene = add_scene(builder, s)
    check_geometry(s, scene.plant, scene.arm)
    s.camera.prepare(scene.scene_graph)
    plant, arm = scene.plant, scene.arm
    builder.AddNamedSystem("lcm", LcmDrain(lcm, s.arm.time_step))
    n = plant.num_positions(arm)
    status_period = 1.0 / link_arm.status_rate_hz

    # The driver's position mode: the commanded positions, differentiated, tracked.
    subscriber = builder.AddNamedSystem("iiwa_command_subscriber", LcmSubscriberSystem.Make(
        link_arm.command_channel, lcmt_iiwa_command, lcm))
    command = builder.AddNamedSystem("iiwa_command", IiwaCommandReader(
        q_start=s.arm.q0, period=s.arm.time_step))
    builder.Connect(subscriber.get_output_port(), command.get_input_port())
    # The commands' velocity, over one camera frame: the render holds the station for most of
    # a frame, so commands arrive in bursts, and a derivative over one plant step would turn
    # each burst into a kick.
    interpolator = builder.AddNamedSystem("desired_state", StateInterpolatorWithDiscreteDerivative(
        n, 1.0 / s.camera_rate_hz, suppress_initial_transient=True))
    builder.Connect(command.GetOutputPort("position"), interpolator.get_input_port())
    control_plant = make_control_plant()
    arm_controller = builder.AddNamedSystem("arm_controller", InverseDynamicsController(
        control_plant, np.full(n, KP), np.full(n, KI), np.full(n, KD), False))
    builder.Connect(interpolator.get_output_port(), arm_controller.get_input_port_desired_state())
    builder.Connect(plant.get_state_output_port(arm),
                    arm_controller.get_input_port_estimated_state())
    builder.Connect(arm_controller.get_output_port_control(), plant.get_actuation_input_port(arm))
    status = builder.AddNamedSystem("iiwa_status", IiwaStatusPublisher(
        lcm=lcm, channel=link_arm.status_channel, num_joints=n, period=status_period))
    builder.Connect(plant.get_state_output_port(arm), status.GetInputPort("state"))
    builder.Connect(command.GetOutputPort("position"), status.GetInputPort("position_commanded"))

    # The cameras, rendered, and their images published.
    rate = s.camera_rate_hz
    publish = dict(lcm=lcm, rate_hz=rate, offset=phase_offset(Phase.TRACK, rate),
                   drop_fraction=drop_fraction)
    onboard = builder.AddNamedSystem("onboard_camera", OnboardRenderedCamera(
        parent_frame_id=plant.GetBodyFrameIdOrThrow(scene.flange), X_PC=s.X_EC.transform(),
        A=s.A.matrix(), width=s.image_width, height=s.image_height, rate_hz=rate,
        supersample=s.camera.supersample))
    builder.Connect(scene.scene_graph.get_query_output_port(),
                    onboard.GetInputPort("query_object"))
    onboard_out = builder.AddNamedSystem("onboard_camera_publisher", LcmImagePublisher(
        channel=link_camera.onboard_channel, frame_name="onboard_camera", seed=seed,
        **publish))
    builder.Connect(onboard.GetOutputPort("color_image"), onboard_out.GetInputPort("color_image"))
    builder.Connect(onboard.GetOutputPort("frames_rendered"),
                    onboard_out.GetInputPort("frames_rendered"))
    teacher_out = builder.AddNamedSystem("teacher_camera_publisher", LcmImagePublisher(
        channel=link_camera.teacher_channel, frame_name="teacher_camera", seed=seed + 1,
        **publish))
    if isinstance(s.teacher, Zooming):
        # The fixed camera zooms, then holds its last image (rendered no more), which the
        # publisher keeps sending (compressed once).
        fixed = builder.AddNamedSystem("fixed_camera", ZoomingRenderedCamera(
            schedule=s.teacher.schedule(), X_PC=s.teacher.X_WF.transform(),
            width=s.image_width, height=s.image_height, rate_hz=rate,
            supersample=s.camera.supersample))
        builder.Connect(scene.scene_graph.get_query_output_port(),
                        fixed.GetInputPort("query_object"))
        stop = s.teacher.zoom_end + HOLD_AFTER_ZOOM
        stops = builder.AddNamedSystem("fixed_camera_stops", TrajectorySource(
            PiecewisePolynomial.ZeroOrderHold([0.0, stop, stop + 1.0], [[NO, YES, YES]])))
        builder.Connect(stops.get_output_port(), fixed.GetInputPort("recorded"))
        image, rendered = fixed.GetOutputPort("color_image"), fixed.GetOutputPort(
            "frames_rendered")
    else:
        # Teach by showing: the on-board camera's image at the teach pose, rendered once.
        rgba = s.camera.render_at_pose(s, s.teacher.q_teach)[2]
        still = ImageRgba8U(s.image_width, s.image_height)
        still.mutable_data[:] = rgba
        image = builder.AddNamedSystem("teach_image", ConstantValueSource(
            AbstractValue.Make(still))).get_output_port()
        rendered = builder.AddNamedSystem("teach_image_count", ConstantVectorSource(
            [1.0])).get_output_port()
    builder.Connect(image, teacher_out.GetInputPort("color_image"))
    builder.Connect(rendered, teacher_out.GetInputPort("frames_rendered"))
    diagram = builder.Build()
    diagram.set_name("station")
    return StationDiagram(diagram, plant, arm, lcm, s)


#: [s] the fixed camera renders this long after its zoom ends, then holds its image.
HOLD_AFTER_ZOOM = 1.0
