"""End-effector twist to joint velocity: Jacobian, then damped least squares with limits, or one
QP per tick on Drake's solvers."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions
from pydrake.systems.framework import LeafSystem, ValueProducer

from tbz_drake.control.joint_qp import CONSTRAINTS, binding, joint_bounds, qp_terms
from tbz_drake.control.joints import (
    damped_least_squares,
    null_space_motion,
    saturate_twist,
    scale_to_limits,
    stop_at_limits,
)

#: ``solver`` names of :class:`JointVelocityQp` -> Drake's solver classes.
SOLVERS = {"clarabel": ClarabelSolver, "osqp": OsqpSolver}


class JointVelocityQp:
    """The QP of :mod:`tbz_drake.control.joint_qp`, built with Drake's ``MathematicalProgram`` and
    solved by Clarabel (interior point; the default: it meets its bounds to about 1e-8) or OSQP.
    Where the unconstrained minimiser (damped least squares) is inside the bounds it is the
    answer, and no solver runs."""

    def __init__(self, *, max_acceleration, control_period, solver="clarabel"):
        self.max_acceleration = float(max_acceleration)
        self.dt = float(control_period)
        self._solver = SOLVERS[solver]()
        self._options = SolverOptions()

    def solve(self, J, V, q, v, q_lower, q_upper, v_max, x_null, *, damping, margin):
        """``(x, flags)``: the joint velocity, and which of ``CONSTRAINTS`` bound it; ``damping``
        and ``margin`` [rad] are the mapper's own (those of damped least squares)."""
        lb, ub, lb_from, ub_from = joint_bounds(q, v, q_lower, q_upper, v_max,
                                                self.max_acceleration, self.dt, margin)
        x = damped_least_squares(J, V, damping) + x_null
        if np.all(x >= lb) and np.all(x <= ub):
            return x, np.zeros(len(CONSTRAINTS), dtype=bool)
        H, g = qp_terms(J, V, damping, x_null)
        prog = MathematicalProgram()
        var = prog.NewContinuousVariables(len(q), "qdot")
        prog.AddQuadraticCost(H, g, var, is_convex=True)
        prog.AddBoundingBoxConstraint(lb, ub, var)
        result = self._solver.Solve(prog, np.clip(v, lb, ub), self._options)
        if not result.is_success():  # never expected for a box QP; stay inside the box
            x = np.clip(x, lb, ub)
        else:
            x = np.clip(result.GetSolution(var), lb, ub)
        return x, binding(x, lb, ub, lb_from, ub_from, tol=1e-6)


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
        - bound

    The twist is saturated (``max_angular`` [rad/s], ``max_linear`` [m/s]) and mapped through
    the Jacobian ``CalcJacobianSpatialVelocity(kV, E, 0, W, E)`` (rows ``[w; v]``). With no
    ``qp`` (``mapper: !Dls``): damped least squares; the arm's redundancy keeps its joints away
    from their limits (joint centering in the Jacobian's null space, gain ``null_gain``
    [rad/s]; 0 turns it off), which leaves the twist unchanged; then joints near a position
    limit stop moving towards it and the vector is scaled to the speed limits. With ``qp`` (a
    :class:`JointVelocityQp`, ``mapper: !Qp``): the same objective as one QP, the position,
    velocity and acceleration limits as bounds, so that a limit takes out only what it must.
    ``bound`` holds one flag per constraint of ``tbz_drake.control.joint_qp.CONSTRAINTS``
    (position, velocity, acceleration): 1 where it held some joint this tick (the DLS mapper
    flags position for a stopped joint and velocity for the scaling). A non-finite twist
    gives zero joint velocity. ``state`` is the arm's ``[q, v]``; ``plant`` holds only the arm.
    ``X_WE`` is E's pose in W at the measured ``q`` (16, row-major), for the adaptive depth
    (:class:`~tbz_drake.systems.DepthEstimator`).
    """

    def __init__(self, *, plant, frame_E, damping=0.02, max_angular=0.6, max_linear=0.3,
                 margin=0.02, null_gain=0.2, qp=None):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._E = frame_E
        self._nq = plant.num_positions()
        self._damping = float(damping)
        self._max_w, self._max_v = float(max_angular), float(max_linear)
        self._margin = float(margin)
        self._null_gain = float(null_gain)
        self._qp = qp
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()
        self._v_max = plant.GetVelocityUpperLimits()
        self._w_in = self.DeclareVectorInputPort("w_E", 3)
        self._v_in = self.DeclareVectorInputPort("v_E", 3)
        self._state_in = self.DeclareVectorInputPort("state", 2 * self._nq)
        inputs = {self._w_in.ticket(), self._v_in.ticket(), self._state_in.ticket()}
        self._solution = self.DeclareCacheEntry(
            "joint velocity and bound flags",
            ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._solve),
            inputs)
        self.DeclareVectorOutputPort("qdot", self._nq, self._calc, {self._solution.ticket()})
        self._pose_context = plant.CreateDefaultContext()
        self.DeclareVectorOutputPort("X_WE", 16, self._calc_pose,
                                     prerequisites_of_calc={self._state_in.ticket()})
        self.DeclareVectorOutputPort("bound", len(CONSTRAINTS), self._calc_bound,
                                     {self._solution.ticket()})

    def _calc_pose(self, context, output):
        self._plant.SetPositions(self._pose_context, self._state_in.Eval(context)[: self._nq])
        X_WE = self._plant.CalcRelativeTransform(self._pose_context, self._plant.world_frame(),
                                                 self._E)
        output.SetFromVector(X_WE.GetAsMatrix4().ravel())

    def joint_velocity(self, q, w_E, v_E, v=None):
        """``qdot`` for configuration ``q`` (and measured joint velocity ``v``, which the QP's
        acceleration limits start from; default zero) and twist ``(w_E, v_E)`` in E; zero if
        the twist is not finite, so nothing NaN ever reaches the arm."""
        return self.solve(q, w_E, v_E, v)[0]

    def solve(self, q, w_E, v_E, v=None):
        """``(qdot, bound flags)``; see :meth:`joint_velocity`."""
        flags = np.zeros(len(CONSTRAINTS), dtype=bool)
        if not (np.all(np.isfinite(w_E)) and np.all(np.isfinite(v_E))):
            return np.zeros(self._nq), flags
        w_E, v_E = saturate_twist(w_E, v_E, self._max_w, self._max_v)
        self._plant.SetPositions(self._plant_context, q)
        world = self._plant.world_frame()
        J = self._plant.CalcJacobianSpatialVelocity(
            self._plant_context, JacobianWrtVariable.kV, self._E, np.zeros(3), world, self._E)
        V = np.concatenate([w_E, v_E])
        x_null = null_space_motion(J, V, q, self._lower, self._upper, self._null_gain)
        if self._qp is not None:
            v = np.zeros(self._nq) if v is None else np.asarray(v, dtype=float)
            return self._qp.solve(J, V, q, v, self._lower, self._upper, self._v_max, x_null,
                                  damping=self._damping, margin=self._margin)
        qdot = damped_least_squares(J, V, self._damping) + x_null
        qdot, blocked = stop_at_limits(qdot, q, self._lower, self._upper, self._margin)
        qdot, scaled = scale_to_limits(qdot, self._v_max)
        flags[0], flags[1] = bool(blocked.any()), scaled
        return qdot, flags

    def _solve(self, context, value):
        state = self._state_in.Eval(context)
        value.set_value(self.solve(state[: self._nq], self._w_in.Eval(context),
                                   self._v_in.Eval(context), state[self._nq:]))

    def _calc(self, context, output):
        output.SetFromVector(self._solution.Eval(context)[0])

    def _calc_bound(self, context, output):
        output.SetFromVector(self._solution.Eval(context)[1].astype(float))
