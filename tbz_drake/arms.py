"""The arm: ``arm: !Simulated {...}``, the iiwa-like arm as a Drake multibody plant, driven by an
end-effector twist.

From the controller's twist to joint torques:
:class:`~tbz_drake.systems.EndEffectorTwistToJointVelocity` ->
:class:`~tbz_drake.systems.JointVelocityIntegrator` -> Drake's ``InverseDynamicsController``
(:func:`add_twist_to_arm`, for any arm). :func:`add_tbz_controller` is the whole chain from
pixels to torques, for any arm.
"""

from dataclasses import dataclass, field
from typing import Union

import numpy as np
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.primitives import ZeroOrderHold

from tbz_drake.config import check_joints
from tbz_drake.control.joint_qp import CONSTRAINTS
from tbz_drake.controllers.base import Calibration
from tbz_drake.controllers.tbz import Tbz
from tbz_drake.scene import FLANGE, make_control_plant
from tbz_drake.systems import EndEffectorTwistToJointVelocity, JointVelocityIntegrator
from tbz_drake.systems.twist_to_joint_velocity import SOLVERS, ImageBounds, JointVelocityQp
from tbz_drake.vision.markers import plane_layout

#: InverseDynamicsController gains (per joint): stiff enough to track the integrated command.
KP, KI, KD = 400.0, 0.0, 40.0


@dataclass
class ArmPorts:
    """What :func:`add_twist_to_arm` added, and the ports to wire to the arm."""

    mapper: object
    integrator: object
    arm_controller: object
    """The ``InverseDynamicsController`` (None for an arm that takes positions)."""
    arm_state: tuple
    """Inputs that need the arm's ``[q, v]``: the Jacobian's and the inverse dynamics'."""
    actuation: object
    """Output: joint torques for ``plant.get_actuation_input_port(arm)`` (None for an arm
    that takes positions)."""
    X_WE: object
    """Output: E's pose in W at the measured joint angles (16, row-major)."""
    bound: object
    """Output: the mapper's ``bound`` flags, sampled when the integrator samples its joint
    velocity, so that they are those of the velocity the arm was given (and a logger reading
    them never solves the mapper again)."""
    inputs: dict = field(default_factory=dict)
    """The mapper's inputs beyond the twist and the state, by name (``pixels`` and ``valid``
    when the QP keeps the features in view): connect them to the on-board camera's."""
    desired_state: object = None
    """Output: the integrator's ``[q_d, qdot]``."""
    state: object = None
    """Output: the arm's measured ``[q, v]`` where no plant of the diagram holds it (an arm
    behind LCM); None when the scene's plant does."""
    link: object = None
    """Output: the link's health where the arm is behind LCM (``[held, silent s, status
    messages]``), else None."""

    def connect_arm(self, builder, state_output, actuation_input):
        """Connect the arm's state output to both ``arm_state`` inputs, and ``actuation`` to
        its actuation input."""
        for port in self.arm_state:
            builder.Connect(state_output, port)
        builder.Connect(self.actuation, actuation_input)


@dataclass
class Dls:
    """The hand-written mapper (the default): damped least squares with joint centering in the
    null space, then a hard stop for a joint near its limit and a uniform scaling to the
    velocity limits."""


@dataclass
class Qp:
    """The mapper as one QP per control tick on Drake's solvers (docs/design.md section 15):
    the damped-least-squares objective, with the joint position limits over the next step, the
    velocity limits and the acceleration limits as bounds. Where nothing binds it gives the
    same joint velocities as ``!Dls``."""

    max_acceleration: float = 10.0
    """Each joint's acceleration limit [rad/s^2], from the measured joint velocity over one
    control period."""
    solver: str = "clarabel"
    """``clarabel`` (interior point, the default) or ``osqp``."""
    keep_in_view: bool = True
    """Keep each feature's pixel, predicted over ``view_horizon``, inside the image less
    ``image_margin`` (linearised through the estimated intrinsics and camera pose, at the
    depths that the target's metric layout gives; the guess ``Z1_star_hat`` where it gives
    none)."""
    image_margin: float = 30.0
    """[px] how far inside the image border the features stay with ``keep_in_view``."""
    view_horizon: float = 0.1
    """[s] the time over which a feature's predicted motion must keep it inside, at least one
    control period: a feature may approach the margin no faster than its distance over this
    time, so the arm, which cannot stop within one period, slows in time."""

    def check(self, name):
        """Raise ``ValueError`` naming the first invalid field."""
        if not np.isfinite(self.max_acceleration) or self.max_acceleration <= 0:
            raise ValueError(f"{name}.max_acceleration: must be a positive finite number, got "
                             f"{self.max_acceleration}")
        if not np.isfinite(self.image_margin) or not 0 <= self.image_margin < 100:
            raise ValueError(f"{name}.image_margin: must be from 0 to below 100 px, got "
                             f"{self.image_margin}")
        if not np.isfinite(self.view_horizon) or not 0 < self.view_horizon <= 5:
            raise ValueError(f"{name}.view_horizon: must be above 0 and at most 5 s, got "
                             f"{self.view_horizon}")
        if not isinstance(self.keep_in_view, bool):
            raise ValueError(f"{name}.keep_in_view: must be true or false, got "
                             f"{self.keep_in_view!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"{name}.solver: must be one of {', '.join(SOLVERS)}, got "
                             f"{self.solver!r}")


def add_twist_to_arm(builder, *, control_plant, frame_E, w_E, v_E, q0, control_rate_hz=30.0,
                     time_step=2e-3, kp=KP, kd=KD, mapper=None, image=None, torques=True):
    """From an end-effector twist (output ports ``w_E``, ``v_E``) to arm torques:
    :class:`~tbz_drake.systems.EndEffectorTwistToJointVelocity` (``mapper``: a :class:`Dls`,
    the default, or a :class:`Qp`) -> :class:`~tbz_drake.systems.JointVelocityIntegrator` ->
    ``InverseDynamicsController`` (gains ``kp``, ``kd``), for the arm-only plant
    ``control_plant`` whose frame ``frame_E`` the twist moves, starting at ``q0``. ``image``
    (:class:`~tbz_drake.systems.twist_to_joint_velocity.ImageBounds`) is what a QP with
    ``keep_in_view`` needs; the mapper then has ``pixels`` and ``valid`` inputs
    (``ArmPorts.inputs``). With ``torques`` false the chain ends at the integrator's
    ``desired_state`` (for an arm that takes joint positions: no inverse dynamics). Returns
    :class:`ArmPorts`."""
    qp = None
    if isinstance(mapper, Qp):
        qp = JointVelocityQp(max_acceleration=mapper.max_acceleration,
                             control_period=1.0 / control_rate_hz, solver=mapper.solver,
                             image=image if mapper.keep_in_view else None)
    mapper = builder.AddNamedSystem("twist_to_joint_velocity", EndEffectorTwistToJointVelocity(
        plant=control_plant, frame_E=frame_E, qp=qp))
    builder.Connect(w_E, mapper.GetInputPort("w_E"))
    builder.Connect(v_E, mapper.GetInputPort("v_E"))
    integrator = builder.AddNamedSystem("joint_velocity_integrator", JointVelocityIntegrator(
        q0=q0, q_lower=control_plant.GetPositionLowerLimits(),
        q_upper=control_plant.GetPositionUpperLimits(), rate_hz=control_rate_hz,
        time_step=time_step))
    builder.Connect(mapper.GetOutputPort("qdot"), integrator.get_input_port())
    bound = builder.AddNamedSystem("mapper_bound", ZeroOrderHold(
        1.0 / control_rate_hz, len(CONSTRAINTS)))
    builder.Connect(mapper.GetOutputPort("bound"), bound.get_input_port())
    inputs = {name: mapper.GetInputPort(name) for name in ("pixels", "valid")
              if mapper.HasInputPort(name)}
    if not torques:
        return ArmPorts(mapper=mapper, integrator=integrator, arm_controller=None,
                        arm_state=(mapper.GetInputPort("state"),), actuation=None,
                        X_WE=mapper.GetOutputPort("X_WE"), bound=bound.get_output_port(),
                        inputs=inputs, desired_state=integrator.get_output_port())
    nq = control_plant.num_positions()
    arm_controller = builder.AddNamedSystem("arm_controller", InverseDynamicsController(
        control_plant, np.full(nq, kp), np.full(nq, KI), np.full(nq, kd), False))
    builder.Connect(integrator.get_output_port(), arm_controller.get_input_port_desired_state())
    return ArmPorts(mapper=mapper, integrator=integrator, arm_controller=arm_controller,
                    arm_state=(mapper.GetInputPort("state"),
                               arm_controller.get_input_port_estimated_state()),
                    actuation=arm_controller.get_output_port_control(),
                    X_WE=mapper.GetOutputPort("X_WE"), bound=bound.get_output_port(),
                    inputs=inputs, desired_state=integrator.get_output_port())


@dataclass
class Simulated:
    """The iiwa-like arm (models/iiwa_like.urdf) simulated as a discrete multibody plant, its
    joints driven by integrating the mapped twist under inverse-dynamics control."""

    q0: list[float] = field(
        default_factory=lambda: [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654])
    """The arm's 7 joint angles at the start [rad] (the default is about 10 cm and 12 deg from
    the pose that best reproduces the default desired image)."""
    time_step: float = 2e-3
    """The multibody plant's discrete time step [s]."""
    control_rate_hz: float = 30.0
    """Rate of the joint-velocity integrator that feeds the arm's controller [Hz]."""
    mapper: Union[Dls, Qp] = field(default_factory=Dls)
    """From the twist to joint velocities: ``!Dls {}`` (damped least squares with a hard stop
    at the limits, the default) or ``!Qp {...}`` (one QP per tick with the limits as bounds)."""

    #: Whether the arm is outside the diagram (behind a link such as LCM).
    remote = False

    def check(self, scenario, name="arm"):
        """Raise ``ValueError`` naming the first invalid field."""
        check_arm_fields(self, scenario, name)

    def add_to(self, builder, scene, w_E, v_E):
        """The twist-to-torque chain on the scene's arm (:func:`add_twist_to_arm`), wired to
        the plant. Returns :class:`ArmPorts`."""
        control_plant = make_control_plant()
        image = mapper_image_bounds(self.mapper, scene.scenario)
        ports = add_twist_to_arm(
            builder, control_plant=control_plant, frame_E=control_plant.GetFrameByName(FLANGE),
            w_E=w_E, v_E=v_E, q0=self.q0, control_rate_hz=self.control_rate_hz,
            time_step=self.time_step, mapper=self.mapper, image=image)
        ports.connect_arm(builder, scene.plant.get_state_output_port(scene.arm),
                          scene.plant.get_actuation_input_port(scene.arm))
        return ports


def check_arm_fields(arm, scenario, name):
    """Check the fields every arm type has (``q0``, ``time_step``, ``control_rate_hz``,
    ``mapper``); raise ``ValueError`` naming the first invalid one."""
    check_joints(arm.q0, f"{name}.q0")
    for part, low, high, unit in (("time_step", 1e-5, 0.01, " s"),
                                  ("control_rate_hz", 1.0, 1000.0, " Hz")):
        value = getattr(arm, part)
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name}.{part}: must be a positive finite number, got {value}")
        if not low <= value <= high:
            raise ValueError(f"{name}.{part}: must be between {low:g} and {high:g}{unit}, "
                             f"got {value:g}")
    if isinstance(arm.mapper, Qp):
        arm.mapper.check(f"{name}.mapper")
    if arm.time_step > 1.0 / scenario.camera_rate_hz:
        raise ValueError(f"{name}.time_step: must not exceed the camera period "
                         f"{1.0 / scenario.camera_rate_hz:g} s, got {arm.time_step:g}")


def mapper_image_bounds(mapper, scenario):
    """What a QP mapper that keeps the features in view needs to know of the image
    (:class:`~tbz_drake.systems.twist_to_joint_velocity.ImageBounds`), or None."""
    if not (isinstance(mapper, Qp) and mapper.keep_in_view):
        return None
    s = scenario
    cal = Calibration.of(s)
    return ImageBounds(A_hat=cal.A_hat, X_EC_hat=cal.X_EC_hat, width=s.image_width,
                       height=s.image_height, margin=mapper.image_margin,
                       horizon=mapper.view_horizon, layout=plane_layout(cal.markers_T),
                       Z1=cal.Z1_star_hat)


@dataclass
class TbzControllerPorts(ArmPorts):
    """What :func:`add_tbz_controller` added, and the ports to wire."""

    controller: object = None
    """The controller's :class:`~tbz_drake.controllers.socket.ControllerSocket`."""

    @property
    def pixels(self):
        """Input: the on-board camera's pixels (2N)."""
        return self.controller.input("pixels")

    @property
    def valid(self):
        """Input: their yes/no flags (N)."""
        return self.controller.input("valid")

    @property
    def p_star(self):
        """Input: the desired pixels (2N)."""
        return self.controller.input("p_star")

    @property
    def recorded(self):
        """Input: yes once ``p_star`` holds the desired image."""
        return self.controller.input("recorded")


def add_tbz_controller(builder, *, control_plant, frame_E, markers_T, A_hat, R_EC_hat,
                       Z1_star_hat, q0, config=None, p_EC_hat=(0.0, 0.0, 0.0),
                       camera_rate_hz=30.0, control_rate_hz=30.0, time_step=2e-3, kp=KP,
                       kd=KD, teach_frames=1):
    """Add the teach-by-zooming controller to ``builder``, for any arm: the controller
    ``config`` (a :class:`~tbz_drake.controllers.tbz.Tbz`, by default with the precision stage)
    for the target layout ``markers_T``, then :func:`add_twist_to_arm` (Jacobian of ``frame_E``
    in ``control_plant``, an arm-only plant; the joint-velocity integrator starts at ``q0``;
    inverse-dynamics gains ``kp``, ``kd``). ``A_hat``, ``R_EC_hat`` and ``p_EC_hat`` are the
    estimates of the camera's intrinsics and its pose in ``frame_E``; ``teach_frames`` how many
    frames the desired image averages (its noise sets the image law's damping).

    Returns :class:`TbzControllerPorts`: connect the camera to ``pixels`` and ``valid``, a
    desired image to ``p_star`` and ``recorded``, and the arm with
    :meth:`TbzControllerPorts.connect_arm`.
    """
    X_EC_hat = np.eye(4)
    X_EC_hat[:3, :3] = np.asarray(R_EC_hat, dtype=float)
    X_EC_hat[:3, 3] = np.asarray(p_EC_hat, dtype=float)
    socket = (config or Tbz()).build(Calibration(
        np.asarray(markers_T, dtype=float), np.asarray(A_hat, dtype=float), X_EC_hat,
        float(Z1_star_hat), float(camera_rate_hz), int(teach_frames)))
    builder.AddSystem(socket.diagram)
    arm = add_twist_to_arm(builder, control_plant=control_plant, frame_E=frame_E,
                           w_E=socket.output("w_E"), v_E=socket.output("v_E"), q0=q0,
                           control_rate_hz=control_rate_hz, time_step=time_step, kp=kp, kd=kd)
    if "X_WE" in socket.inputs:
        builder.Connect(arm.X_WE, socket.input("X_WE"))
    return TbzControllerPorts(**vars(arm), controller=socket)
