"""The chain that drives a jointed arm from the controller's flange twist, for any arm: the
mapper (``mapper: !Dls {}`` or ``!Qp {...}``) ->
:class:`~tbz_drake.systems.JointVelocityIntegrator` -> Drake's ``InverseDynamicsController``
(:func:`add_twist_to_arm`), and the fields every jointed arm shares (:func:`check_chain_fields`).
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.primitives import ZeroOrderHold

from tbz_drake.arms.base import ArmSocket
from tbz_drake.control.joint_qp import CONSTRAINTS
from tbz_drake.systems import EndEffectorTwistToJointVelocity, JointVelocityIntegrator
from tbz_drake.systems.twist_to_joint_velocity import (
    Clarabel,
    ImageBounds,
    JointVelocityQp,
    Solver,
)
from tbz_drake.vision.markers import plane_layout

#: InverseDynamicsController gains (per joint): stiff enough to track the integrated command.
KP, KI, KD = 400.0, 0.0, 40.0


@dataclass
class Stop:
    """At a limit, the hard stop: the joint's velocity is set to zero and the others keep
    theirs, so the flange loses that joint's share of the twist (the only behaviour before
    ``at_limit`` existed)."""


@dataclass
class Rerouting:
    """What the two rerouting choices share: the gate on how well the free joints give the
    twist."""

    max_miss: float = 0.25
    """Reroute only where the free joints give the twist to within this fraction of its size;
    where they cannot (their columns nearly singular along it), stop the joint instead."""

    def check(self, name):
        """Raise ``ValueError`` naming the first invalid field."""
        if not (np.isfinite(self.max_miss) and 0.0 < self.max_miss <= 1.0):
            raise ValueError(f"{name}.max_miss: must be above 0 and at most 1, got "
                             f"{self.max_miss}")


@dataclass
class Reroute(Rerouting):
    """At a limit, the joint is taken out and the others solve for the whole twist without it
    (:func:`~tbz_drake.control.joints.clamped_least_squares`), at every stage."""


@dataclass
class RerouteInImageStage(Rerouting):
    """Reroute while the controller's precision stage runs its image law (its ``stage``
    output is 1), where the twist aims at the desired image itself and a lost share moves the
    image away from it; the hard stop while the paper's laws make the large motion, whose path
    may bend at a limit (and, rerouted there, can pin a joint at its limit for the rest of the
    run), and with a controller that has no precision stage (docs/design.md section 15)."""


#: What ``!Dls`` does with a joint at its limit's margin that would move on towards it.
AtLimit = RerouteInImageStage | Reroute | Stop


@dataclass
class Dls:
    """The hand-written mapper (the default): damped least squares with joint centering in the
    null space; a joint at its limit's margin that would move on towards it is stopped, and
    in the precision stage the others then solve for the twist without it (``at_limit``);
    then a uniform scaling to the velocity limits."""

    at_limit: AtLimit = field(default_factory=RerouteInImageStage)
    """``!RerouteInImageStage {}`` (the default), ``!Reroute {}`` (always) or ``!Stop {}``
    (the hard stop of earlier versions)."""
    max_acceleration: float = 30.0
    """[rad/s^2] how fast the free joints take up a stopped joint's share when rerouting:
    their velocity changes by at most this over a control period from the measured one (a
    re-solve near a singularity can ask for a large velocity at once)."""

    def check(self, name):
        """Raise ``ValueError`` naming the first invalid field."""
        if not isinstance(self.at_limit, (Stop, Reroute, RerouteInImageStage)):
            raise ValueError(f"{name}.at_limit: must be !RerouteInImageStage {{}}, !Reroute {{}} "
                             f"or !Stop {{}}, got {self.at_limit!r}")
        if isinstance(self.at_limit, Rerouting):
            self.at_limit.check(f"{name}.at_limit")
        if not np.isfinite(self.max_acceleration) or self.max_acceleration <= 0:
            raise ValueError(f"{name}.max_acceleration: must be a positive finite number, got "
                             f"{self.max_acceleration}")


@dataclass
class Qp:
    """The mapper as one QP per control tick on Drake's solvers (docs/design.md section 15):
    the damped-least-squares objective, with the joint position limits over the next step, the
    velocity limits and the acceleration limits as bounds. Where nothing binds it gives the
    same joint velocities as ``!Dls``."""

    max_acceleration: float = 10.0
    """Each joint's acceleration limit [rad/s^2], from the measured joint velocity over one
    control period."""
    solver: Solver = field(default_factory=Clarabel)
    """``!Clarabel {}`` (interior point, the default) or ``!Osqp {}``."""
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


#: The ``mapper`` choice of a jointed arm.
MapperChoice = Dls | Qp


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
    """The mapper's inputs beyond the twist and the state, by name: ``pixels`` and ``valid``
    when the QP keeps the features in view (connect them to the on-board camera's), ``stage``
    when ``!Dls`` reroutes in the image stage (connect it to the controller's ``stage``, where
    it has one; left unconnected, the mapper stops a joint at its limit)."""
    desired_state: object = None
    """Output: the integrator's ``[q_d, qdot]``."""
    w_E: object = None
    """Input: the mapper's commanded angular velocity of E (expressed in E)."""
    v_E: object = None
    """Input: the mapper's commanded linear velocity of E."""

    def connect_arm(self, builder, state_output, actuation_input):
        """Connect the arm's state output to both ``arm_state`` inputs, and ``actuation`` to
        its actuation input."""
        for port in self.arm_state:
            builder.Connect(state_output, port)
        builder.Connect(self.actuation, actuation_input)


def add_twist_to_arm(builder, *, control_plant, frame_E, q0, w_E=None, v_E=None,
                     control_rate_hz=30.0, time_step=2e-3, kp=KP, kd=KD, mapper=None,
                     image=None, torques=True):
    """From an end-effector twist to arm torques:
    :class:`~tbz_drake.systems.EndEffectorTwistToJointVelocity` (``mapper``: a :class:`Dls`,
    the default, or a :class:`Qp`) -> :class:`~tbz_drake.systems.JointVelocityIntegrator` ->
    ``InverseDynamicsController`` (gains ``kp``, ``kd``), for the arm-only plant
    ``control_plant`` whose frame ``frame_E`` the twist moves, starting at ``q0``. The twist
    comes from the output ports ``w_E`` and ``v_E`` when given; else connect
    ``ArmPorts.w_E`` and ``ArmPorts.v_E`` later. ``image``
    (:class:`~tbz_drake.systems.twist_to_joint_velocity.ImageBounds`) is what a QP with
    ``keep_in_view`` needs; the mapper then has ``pixels`` and ``valid`` inputs
    (``ArmPorts.inputs``). With ``torques`` false the chain ends at the integrator's
    ``desired_state`` (for an arm that takes joint positions: no inverse dynamics). Returns
    :class:`ArmPorts`."""
    qp, dls = None, mapper if isinstance(mapper, Dls) else Dls()
    if isinstance(mapper, Qp):
        qp = JointVelocityQp(max_acceleration=mapper.max_acceleration,
                             control_period=1.0 / control_rate_hz, solver=mapper.solver,
                             image=image if mapper.keep_in_view else None)
    mapper = builder.AddNamedSystem("twist_to_joint_velocity", EndEffectorTwistToJointVelocity(
        plant=control_plant, frame_E=frame_E, qp=qp,
        reroute=isinstance(dls.at_limit, Rerouting),
        reroute_in_stage=isinstance(dls.at_limit, RerouteInImageStage),
        max_change=dls.max_acceleration / control_rate_hz,
        max_miss=dls.at_limit.max_miss if isinstance(dls.at_limit, Rerouting) else None))
    if w_E is not None:
        builder.Connect(w_E, mapper.GetInputPort("w_E"))
    if v_E is not None:
        builder.Connect(v_E, mapper.GetInputPort("v_E"))
    integrator = builder.AddNamedSystem("joint_velocity_integrator", JointVelocityIntegrator(
        q0=q0, q_lower=control_plant.GetPositionLowerLimits(),
        q_upper=control_plant.GetPositionUpperLimits(), rate_hz=control_rate_hz,
        time_step=time_step))
    builder.Connect(mapper.GetOutputPort("qdot"), integrator.get_input_port())
    bound = builder.AddNamedSystem("mapper_bound", ZeroOrderHold(
        1.0 / control_rate_hz, len(CONSTRAINTS)))
    builder.Connect(mapper.GetOutputPort("bound"), bound.get_input_port())
    inputs = {name: mapper.GetInputPort(name) for name in ("pixels", "valid", "stage")
              if mapper.HasInputPort(name)}
    common = dict(mapper=mapper, integrator=integrator, X_WE=mapper.GetOutputPort("X_WE"),
                  bound=bound.get_output_port(), inputs=inputs,
                  desired_state=integrator.get_output_port(), w_E=mapper.GetInputPort("w_E"),
                  v_E=mapper.GetInputPort("v_E"))
    if not torques:
        return ArmPorts(arm_controller=None, arm_state=(mapper.GetInputPort("state"),),
                        actuation=None, **common)
    nq = control_plant.num_positions()
    arm_controller = builder.AddNamedSystem("arm_controller", InverseDynamicsController(
        control_plant, np.full(nq, kp), np.full(nq, KI), np.full(nq, kd), False))
    builder.Connect(integrator.get_output_port(), arm_controller.get_input_port_desired_state())
    return ArmPorts(arm_controller=arm_controller,
                    arm_state=(mapper.GetInputPort("state"),
                               arm_controller.get_input_port_estimated_state()),
                    actuation=arm_controller.get_output_port_control(), **common)


def check_chain_fields(arm, scenario, name):
    """Check the fields every jointed arm has (``q0``, ``time_step``, ``control_rate_hz``,
    ``mapper``); raise ``ValueError`` naming the first invalid one."""
    arm.positions_of(arm.q0, f"{name}.q0")
    for part, low, high, unit in (("time_step", 1e-5, 0.01, " s"),
                                  ("control_rate_hz", 1.0, 1000.0, " Hz")):
        value = getattr(arm, part)
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name}.{part}: must be a positive finite number, got {value}")
        if not low <= value <= high:
            raise ValueError(f"{name}.{part}: must be between {low:g} and {high:g}{unit}, "
                             f"got {value:g}")
    if isinstance(arm.mapper, (Dls, Qp)):
        arm.mapper.check(f"{name}.mapper")
    if arm.time_step > 1.0 / scenario.camera_rate_hz:
        raise ValueError(f"{name}.time_step: must not exceed the camera period "
                         f"{1.0 / scenario.camera_rate_hz:g} s, got {arm.time_step:g}")


def mapper_image_bounds(mapper, scenario):
    """What a QP mapper that keeps the features in view needs to know of the image
    (:class:`~tbz_drake.systems.twist_to_joint_velocity.ImageBounds`): the controller's
    calibration estimates, never the truth; None for any other mapper."""
    if not (isinstance(mapper, Qp) and mapper.keep_in_view):
        return None
    s = scenario
    return ImageBounds(A_hat=s.A_hat.matrix(), X_EC_hat=s.X_EC_hat.matrix(),
                       width=s.image_width, height=s.image_height, margin=mapper.image_margin,
                       horizon=mapper.view_horizon,
                       layout=plane_layout(np.asarray(s.target.markers_T, dtype=float)),
                       Z1=float(s.Z1_star_hat))


def add_jointed_arm(arm, builder, scene):
    """The twist-to-torque chain (:func:`add_twist_to_arm`) of a jointed ``arm`` config (its
    ``kinematics()``, ``control_rate_hz``, ``time_step`` and ``mapper``) on the arm that
    ``scene``'s plant simulates, wired to the plant. Returns the
    :class:`~tbz_drake.arms.base.ArmSocket`."""
    kinematics = arm.kinematics()
    ports = add_twist_to_arm(
        builder, control_plant=kinematics.plant, frame_E=kinematics.flange,
        q0=arm.start_positions(), control_rate_hz=arm.control_rate_hz,
        time_step=arm.time_step, mapper=arm.mapper,
        image=mapper_image_bounds(arm.mapper, scene.scenario))
    ports.connect_arm(builder, scene.state, scene.plant.get_actuation_input_port(scene.arm))
    return ArmSocket(w_E=ports.w_E, v_E=ports.v_E, X_WE=ports.X_WE, state=scene.state,
                     bound=ports.bound, inputs=ports.inputs,
                     systems={"mapper": ports.mapper, "integrator": ports.integrator,
                              "arm_controller": ports.arm_controller})
