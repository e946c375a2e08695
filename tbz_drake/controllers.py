"""The controller socket: every visual servo, added to a builder by one function, with the same
ports.

A controller factory takes ``(builder, scenario)`` and returns a :class:`ServoPorts`: inputs
``pixels``, ``valid``, ``p_star``, ``recorded``; outputs ``w_E``, ``v_E`` (the end-effector twist,
in E), ``e_w``, ``e_v`` (the paper's errors of the same frame, for comparison) and ``status``
(a :data:`~tbz_drake.systems.STATUS` code). :data:`CONTROLLERS` maps the scenario's
``controller`` field to its factory, so a new controller is one function and one entry
(docs/design.md section 7). The arm side is apart: :func:`add_twist_to_arm` turns any twist into
joint torques, and :func:`add_tbz_controller` is the whole chain for any arm.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.controllers import InverseDynamicsController

from tbz_drake.systems import (
    BaselineServoController,
    DepthEstimator,
    EndEffectorTwistToJointVelocity,
    HomographyEstimator,
    JointVelocityIntegrator,
    PrecisionStageSystem,
    RotationController,
    TranslationController,
)
from tbz_drake.scenario import VP_DIRECTIONS
from tbz_drake.vision.markers import plane_layout

#: InverseDynamicsController gains (per joint): stiff enough to track the integrated command.
KP, KI, KD = 400.0, 0.0, 40.0
#: Within a camera frame the systems update in order: camera, then recorder and estimator, then
#: the controllers, each this fraction of the frame period after the one before.
STAGE = 1e-3

#: Port names of the socket.
SOCKET_INPUTS = ("pixels", "valid", "p_star", "recorded")
SOCKET_OUTPUTS = ("w_E", "v_E", "e_w", "e_v", "status")


@dataclass
class ServoPorts:
    """What a controller factory added: its systems, and the socket's ports."""

    systems: dict
    """Name -> system added to the builder."""
    inputs: dict
    """:data:`SOCKET_INPUTS` -> the list of input ports that take that signal (plus
    ``vanishing_points`` and ``q_star`` for the vanishing-point estimate)."""
    outputs: dict
    """:data:`SOCKET_OUTPUTS` -> output port (a controller may add more, e.g. ``stage``)."""

    def connect(self, builder, name, output_port):
        """Connect ``output_port`` to every input of the socket's ``name``."""
        for port in self.inputs[name]:
            builder.Connect(output_port, port)


def add_tbz_servo(builder, *, num_markers, A_hat, R_EC_hat, Z1_star_hat, gains,
                  camera_rate_hz=30.0, num_directions=0, refine=None, depth=None,
                  p_EC_hat=None):
    """The paper's controller: :class:`~tbz_drake.systems.HomographyEstimator` (eqs. 18-28) ->
    :class:`~tbz_drake.systems.RotationController` (eq. 42) and
    :class:`~tbz_drake.systems.TranslationController` (eq. 60). ``gains`` has ``lambda_w,
    k_n0, k_n1, k_n2``.

    With ``refine`` (a dict: ``layout`` (N, 2) the features' planar layout, ``p_EC_hat`` the
    camera's estimated position in E, ``params`` a :class:`~tbz_drake.control.refine.RefineParams`)
    a :class:`~tbz_drake.systems.PrecisionStageSystem` follows the laws (docs/design.md section
    10); its twist and status are the socket's, and it adds the output ``stage``.

    With ``depth`` (a :class:`~tbz_drake.control.depth.DepthParams`) a
    :class:`~tbz_drake.systems.DepthEstimator` estimates ``Z1*`` online from the measured
    motion (the socket adds the input ``X_WE``, E's pose from the arm's joint angles, as
    :func:`add_twist_to_arm`'s mapper gives it), with ``Z1_star_hat`` its initial value and
    ``p_EC_hat`` the camera's estimated position in E; the translation controller and the precision stage use the estimate (the
    translation controller scaled by its ``caution``), and the socket adds the outputs
    ``z1_star_hat`` and ``caution`` (docs/design.md section 12). Returns :class:`ServoPorts`."""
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
        offset=3 * STAGE * frame, depth_input=depth is not None))
    for name in ("m1_hat", "m1d_hat", "alpha_1", "status"):
        builder.Connect(estimator.GetOutputPort(name), translation.GetInputPort(name))
    inputs = {name: [estimator.GetInputPort(name)] for name in SOCKET_INPUTS}
    if num_directions:
        inputs.update({name: [estimator.GetInputPort(name)]
                       for name in ("vanishing_points", "q_star")})
    systems = {"estimator": estimator, "rotation": rotation, "translation": translation}
    outputs = {"w_E": rotation.GetOutputPort("w_E"), "v_E": translation.GetOutputPort("v_E"),
               "e_w": rotation.GetOutputPort("e_w"), "e_v": translation.GetOutputPort("e_v"),
               "status": estimator.GetOutputPort("status"),
               "features_in_use": estimator.GetOutputPort("features_in_use")}
    if refine is not None:
        stage = builder.AddNamedSystem("precision_stage", PrecisionStageSystem(
            num_markers=num_markers, A_hat=A_hat, R_EC_hat=R_EC_hat,
            p_EC_hat=refine["p_EC_hat"], layout=refine["layout"], Z1_star_hat=Z1_star_hat,
            params=refine.get("params"), rate_hz=camera_rate_hz, offset=4 * STAGE * frame,
            depth_input=depth is not None))
        for source, sink in ((outputs["w_E"], "w_tbz"), (outputs["v_E"], "v_tbz"),
                             (estimator.GetOutputPort("alpha_1"), "alpha_1"),
                             (outputs["status"], "tbz_status")):
            builder.Connect(source, stage.GetInputPort(sink))
        inputs["pixels"].append(stage.GetInputPort("pixels"))
        inputs["valid"].append(stage.GetInputPort("valid"))
        inputs["p_star"].append(stage.GetInputPort("p_star"))
        systems["precision_stage"] = stage
        outputs.update({name: stage.GetOutputPort(name)
                        for name in ("w_E", "v_E", "status", "stage")})
    if depth is not None:
        if p_EC_hat is None:
            raise ValueError("p_EC_hat: the adaptive depth needs the camera's estimated "
                             "position in E")
        adapt = builder.AddNamedSystem("depth_estimator", DepthEstimator(
            R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat, Z1_star_hat=Z1_star_hat, params=depth,
            rate_hz=camera_rate_hz, offset=2.5 * STAGE * frame))
        for name in ("m1_hat", "alpha_1", "status"):
            builder.Connect(estimator.GetOutputPort(name), adapt.GetInputPort(name))
        inputs["X_WE"] = [adapt.GetInputPort("X_WE")]
        z_hat = adapt.GetOutputPort("z1_star_hat")
        builder.Connect(z_hat, translation.GetInputPort("z1_star_hat"))
        builder.Connect(adapt.GetOutputPort("caution"), translation.GetInputPort("caution"))
        if "precision_stage" in systems:
            builder.Connect(z_hat, systems["precision_stage"].GetInputPort("z1_star_hat"))
        systems["depth_estimator"] = adapt
        outputs.update({name: adapt.GetOutputPort(name) for name in ("z1_star_hat", "caution")})
    return ServoPorts(systems=systems, inputs=inputs, outputs=outputs)


def add_baseline_servo(builder, *, kind, num_markers, A_hat, R_EC_hat, Z1_star_hat, gain=1.0,
                       interaction="mean", camera_rate_hz=30.0, layout=None):
    """IBVS, PBVS or HBVS (``kind``) as one :class:`~tbz_drake.systems.BaselineServoController`.
    Returns :class:`ServoPorts`."""
    frame = 1.0 / camera_rate_hz
    system = builder.AddNamedSystem(f"{kind}_controller", BaselineServoController(
        kind=kind, num_markers=num_markers, A_hat=A_hat, R_EC_hat=R_EC_hat,
        Z1_star_hat=Z1_star_hat, gain=gain, interaction=interaction, rate_hz=camera_rate_hz,
        offset=2 * STAGE * frame, layout=layout))
    return ServoPorts(systems={"controller": system},
                      inputs={name: [system.GetInputPort(name)] for name in SOCKET_INPUTS},
                      outputs={name: system.GetOutputPort(name)
                               for name in (*SOCKET_OUTPUTS, "features_in_use")})


def _calibration(scenario):
    s = scenario
    return dict(num_markers=len(s.markers_T), A_hat=s.A_hat.matrix(),
                R_EC_hat=s.X_EC_hat.matrix()[:3, :3], Z1_star_hat=s.Z1_star_hat,
                camera_rate_hz=s.camera_rate_hz)


def tbz_from_scenario(builder, scenario):
    """``controller: tbz``: :func:`add_tbz_servo` with the scenario's estimates and gains, and
    with ``refine: image`` the precision stage on the target's layout."""
    n_vp = len(VP_DIRECTIONS) if scenario.rotation_estimate == "vanishing_points" else 0
    refine = None
    if scenario.refine == "image":
        refine = {"layout": plane_layout(scenario.markers_T),
                  "p_EC_hat": scenario.X_EC_hat.matrix()[:3, 3],
                  "params": scenario.refinement}
    adaptive = scenario.depth_estimate == "adaptive"
    return add_tbz_servo(builder, gains=scenario.gains.as_dict(), num_directions=n_vp,
                         refine=refine, depth=scenario.depth_adaptation if adaptive else None,
                         p_EC_hat=scenario.X_EC_hat.matrix()[:3, 3], **_calibration(scenario))


def baseline_from_scenario(builder, scenario):
    """``controller: ibvs | pbvs | hbvs``: :func:`add_baseline_servo` on the same
    calibration."""
    layout = plane_layout(scenario.markers_T) if scenario.ibvs_depths == "layout" else None
    return add_baseline_servo(builder, kind=scenario.controller, gain=scenario.baseline_gain,
                              interaction=scenario.ibvs_interaction, layout=layout,
                              **_calibration(scenario))


#: ``Scenario.controller`` -> factory ``(builder, scenario) -> ServoPorts``.
CONTROLLERS = {"tbz": tbz_from_scenario, "ibvs": baseline_from_scenario,
               "pbvs": baseline_from_scenario, "hbvs": baseline_from_scenario}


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
    builder.Connect(mapper.GetOutputPort("qdot"), integrator.get_input_port())
    nq = control_plant.num_positions()
    arm_controller = builder.AddNamedSystem("arm_controller", InverseDynamicsController(
        control_plant, np.full(nq, kp), np.full(nq, KI), np.full(nq, kd), False))
    builder.Connect(integrator.get_output_port(), arm_controller.get_input_port_desired_state())
    return ArmPorts(mapper=mapper, integrator=integrator, arm_controller=arm_controller,
                    arm_state=(mapper.GetInputPort("state"),
                               arm_controller.get_input_port_estimated_state()),
                    actuation=arm_controller.get_output_port_control())


@dataclass
class TbzControllerPorts(ArmPorts):
    """What :func:`add_tbz_controller` added, and the ports to wire."""

    servo: ServoPorts = field(default=None)
    pixels: object = None
    """Input: the on-board camera's pixels (2N)."""
    valid: object = None
    """Input: their validity flags (N)."""
    p_star: object = None
    """Input: the desired pixels (2N)."""
    recorded: object = None
    """Input: 1 once ``p_star`` holds the desired image."""


def add_tbz_controller(builder, *, control_plant, frame_E, num_markers, A_hat, R_EC_hat,
                       Z1_star_hat, gains, q0, camera_rate_hz=30.0, control_rate_hz=30.0,
                       time_step=2e-3, num_directions=0, kp=KP, kd=KD, refine=None):
    """Add the teach-by-zooming controller to ``builder``, for any arm: :func:`add_tbz_servo`
    then :func:`add_twist_to_arm` (Jacobian of ``frame_E`` in ``control_plant``, an arm-only
    plant; the joint-velocity integrator starts at ``q0``; inverse-dynamics gains ``kp``,
    ``kd``). ``A_hat`` and ``R_EC_hat`` are the estimates of the camera's intrinsics and its
    rotation in ``frame_E``; ``gains`` has ``lambda_w, k_n0, k_n1, k_n2``. ``refine`` adds the
    precision stage, as in :func:`add_tbz_servo` (default: the paper's controller alone).

    Returns :class:`TbzControllerPorts`: connect the camera to ``pixels`` and ``valid``, a
    desired image to ``p_star`` and ``recorded``, and the arm with
    :meth:`TbzControllerPorts.connect_arm`.
    """
    servo = add_tbz_servo(builder, num_markers=num_markers, A_hat=A_hat, R_EC_hat=R_EC_hat,
                          Z1_star_hat=Z1_star_hat, gains=gains, camera_rate_hz=camera_rate_hz,
                          num_directions=num_directions, refine=refine)
    arm = add_twist_to_arm(builder, control_plant=control_plant, frame_E=frame_E,
                           w_E=servo.outputs["w_E"], v_E=servo.outputs["v_E"], q0=q0,
                           control_rate_hz=control_rate_hz, time_step=time_step, kp=kp, kd=kd)
    return TbzControllerPorts(**vars(arm), servo=servo,
                              **{name: servo.inputs[name][0] for name in SOCKET_INPUTS})
