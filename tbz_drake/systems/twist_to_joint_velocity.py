"""End-effector twist to joint velocity: Jacobian, damped least squares, limits."""

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import LeafSystem

from tbz_drake.control.joints import limit_joint_velocity, redundant_joint_velocity, saturate_twist


class EndEffectorTwistToJointVelocity(LeafSystem):
    """Maps ``[w_E, v_E]`` (the twist of E in W, expressed in E) to joint velocities.

    .. pydrake_system::

        name: EndEffectorTwistToJointVelocity
        input_ports:
        - w_E
        - v_E
        - state
        output_ports:
        - qdot
        - X_WE

    The twist is saturated (``max_angular`` [rad/s], ``max_linear`` [m/s]), mapped through the
    Jacobian ``CalcJacobianSpatialVelocity(kV, E, 0, W, E)`` (rows ``[w; v]``) with damped least
    squares; the arm's redundancy keeps its joints away from their limits (joint centering in
    the Jacobian's null space, gain ``null_gain`` [rad/s]; 0 turns it off), which leaves the
    twist unchanged; then joints near a position limit stop moving towards it and the vector is
    scaled to the speed limits. A non-finite twist gives zero joint velocity. ``state`` is the arm's
    ``[q, v]``; ``plant`` holds only the arm. ``X_WE`` is E's pose in W at the measured ``q``
    (16, row-major), for the adaptive depth (:class:`~tbz_drake.systems.DepthEstimator`).
    """

    def __init__(self, *, plant, frame_E, damping=0.02, max_angular=0.6, max_linear=0.3,
                 margin=0.02, null_gain=0.2):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._E = frame_E
        self._nq = plant.num_positions()
        self._damping = float(damping)
        self._max_w, self._max_v = float(max_angular), float(max_linear)
        self._margin = float(margin)
        self._null_gain = float(null_gain)
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()
        self._v_max = plant.GetVelocityUpperLimits()
        self._w_in = self.DeclareVectorInputPort("w_E", 3)
        self._v_in = self.DeclareVectorInputPort("v_E", 3)
        self._state_in = self.DeclareVectorInputPort("state", 2 * self._nq)
        self.DeclareVectorOutputPort(
            "qdot", self._nq, self._calc,
            prerequisites_of_calc={self._w_in.ticket(), self._v_in.ticket(),
                                   self._state_in.ticket()})
        self._pose_context = plant.CreateDefaultContext()
        self.DeclareVectorOutputPort("X_WE", 16, self._calc_pose,
                                     prerequisites_of_calc={self._state_in.ticket()})

    def _calc_pose(self, context, output):
        self._plant.SetPositions(self._pose_context, self._state_in.Eval(context)[: self._nq])
        X_WE = self._plant.CalcRelativeTransform(self._pose_context, self._plant.world_frame(),
                                                 self._E)
        output.SetFromVector(X_WE.GetAsMatrix4().ravel())

    def joint_velocity(self, q, w_E, v_E):
        """``qdot`` for configuration ``q`` and twist ``(w_E, v_E)`` in E; zero if the twist is
        not finite, so nothing NaN ever reaches the arm."""
        if not (np.all(np.isfinite(w_E)) and np.all(np.isfinite(v_E))):
            return np.zeros(self._nq)
        w_E, v_E = saturate_twist(w_E, v_E, self._max_w, self._max_v)
        self._plant.SetPositions(self._plant_context, q)
        world = self._plant.world_frame()
        J = self._plant.CalcJacobianSpatialVelocity(
            self._plant_context, JacobianWrtVariable.kV, self._E, np.zeros(3), world, self._E)
        qdot = redundant_joint_velocity(J, np.concatenate([w_E, v_E]), q, self._lower,
                                        self._upper, self._damping, self._null_gain)
        return limit_joint_velocity(qdot, q, self._lower, self._upper, self._v_max,
                                    self._margin)[0]

    def _calc(self, context, output):
        q = self._state_in.Eval(context)[: self._nq]
        output.SetFromVector(self.joint_velocity(q, self._w_in.Eval(context),
                                                 self._v_in.Eval(context)))
