"""End-effector twist to joint velocity: Jacobian, then damped least squares with limits, or one
QP per tick on Drake's solvers."""

import threading
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions
from pydrake.systems.framework import LeafSystem, ValueProducer

from tbz_drake.control.joint_qp import (
    CONSTRAINTS,
    VisibilityRows,
    binding,
    joint_bounds,
    qp_terms,
    rows_binding,
)
from tbz_drake.control.joints import (
    clamped_least_squares,
    damped_least_squares,
    null_space_motion,
    saturate_twist,
    scale_to_limits,
    stop_at_limits,
)


@dataclass
class Clarabel:
    """Drake's Clarabel (interior point; the default: it meets its bounds to about 1e-8)."""

    def make(self):
        """A new Drake solver."""
        return ClarabelSolver()


@dataclass
class Osqp:
    """Drake's OSQP (operator splitting)."""

    def make(self):
        return OsqpSolver()


#: The QP's solver: ``!Clarabel {}`` or ``!Osqp {}``.
Solver = Clarabel | Osqp


class ImageBounds(NamedTuple):
    """What the QP's visibility rows need (:func:`tbz_drake.control.joint_qp.visibility_rows`):
    the controller's calibration, never the truth."""

    A_hat: np.ndarray
    """(3, 3) the on-board camera's estimated intrinsics."""
    X_EC_hat: np.ndarray
    """(4, 4) the camera's estimated pose in E."""
    width: int
    height: int
    margin: float
    """[px] how far inside the image each predicted pixel stays."""
    horizon: float
    """[s] the time the prediction looks ahead (at least one control period)."""
    layout: np.ndarray
    """(N, 2) the features' coordinates in the target's plane [m], for their depths."""
    Z1: float
    """Point 1's depth [m] where the layout gives none: the paper's guess ``Z1_star_hat``."""


class JointVelocityQp:
    """The QP of :mod:`tbz_drake.control.joint_qp`, built with Drake's ``MathematicalProgram`` and
    solved by Clarabel (interior point; the default: it meets its bounds to about 1e-8) or OSQP.
    Where the unconstrained minimiser (damped least squares) meets every constraint it is the
    answer, and no solver runs. With ``image`` (:class:`ImageBounds`) and the features' pixels,
    each visible feature's predicted pixel stays inside the image less the margin."""

    def __init__(self, *, max_acceleration, control_period, solver=None, image=None):
        self.max_acceleration = float(max_acceleration)
        self.dt = float(control_period)
        self.image = image
        self._rows = None if image is None else VisibilityRows(
            A_hat=image.A_hat, X_EC=image.X_EC_hat, layout=image.layout, Z1=image.Z1,
            width=image.width, height=image.height, margin=image.margin,
            horizon=max(image.horizon, self.dt))
        solver = Clarabel() if solver is None else solver
        if not isinstance(solver, (Clarabel, Osqp)):
            raise ValueError(f"solver: must be !Clarabel {{}} or !Osqp {{}}, got {solver!r}")
        self._solver = solver.make()
        self._options = SolverOptions()

    def image_rows(self, J, pixels, valid):
        """``(G, h)`` of the visibility rows for the features that ``valid`` marks, or
        ``(None, None)`` without ``image`` or pixels."""
        if self._rows is None or pixels is None:
            return None, None
        p = np.asarray(pixels, float).reshape(-1, 2)
        seen = np.ones(len(p), bool) if valid is None else np.asarray(valid) > 0.5
        seen &= np.all(np.isfinite(p), axis=1)
        if not seen.any():
            return None, None
        return self._rows(J, p, seen)

    def solve(self, J, V, q, v, q_lower, q_upper, v_max, x_null, *, damping, margin,
              pixels=None, valid=None):
        """``(x, flags)``: the joint velocity, and which of ``CONSTRAINTS`` bound it; ``damping``
        and ``margin`` [rad] are the mapper's own (those of damped least squares); ``pixels``
        (2N) and ``valid`` (N) the features now, for the visibility rows."""
        lb, ub, lb_from, ub_from = joint_bounds(q, v, q_lower, q_upper, v_max,
                                                self.max_acceleration, self.dt, margin)
        G, h = self.image_rows(J, pixels, valid)
        x = damped_least_squares(J, V, damping) + x_null
        inside = np.all(x >= lb) and np.all(x <= ub)
        if inside and (G is None or np.all(G @ x <= h)):
            return x, np.zeros(len(CONSTRAINTS), dtype=bool)
        H, g = qp_terms(J, V, damping, x_null)
        guess = np.clip(v, lb, ub)
        solution = self._solve(H, g, lb, ub, G, h, guess)
        if solution is None and G is not None:  # the image rows and the box cannot all hold:
            h = np.maximum(h, 0.0)  # first, features past the margin only go no further out
            solution = self._solve(H, g, lb, ub, G, h, guess)
        if solution is None and G is not None:  # then the box alone
            solution, G = self._solve(H, g, lb, ub, None, None, guess), None
        x = np.clip(x if solution is None else solution, lb, ub)
        flags = binding(x, lb, ub, lb_from, ub_from, tol=1e-6)
        flags[CONSTRAINTS.index("visibility")] = rows_binding(x, G, h)
        return x, flags

    def _solve(self, H, g, lb, ub, G, h, guess):
        prog = MathematicalProgram()
        var = prog.NewContinuousVariables(len(lb), "qdot")
        prog.AddQuadraticCost(H, g, var, is_convex=True)
        prog.AddBoundingBoxConstraint(lb, ub, var)
        if G is not None:
            prog.AddLinearConstraint(G, np.full(len(h), -np.inf), h, var)
        result = self._solver.Solve(prog, guess, self._options)
        return result.GetSolution(var) if result.is_success() else None


class _PlantScratch:
    """A plant context to compute kinematics in: one per system Context (a cache entry's value,
    deep-copied with it), so that two simulations of one diagram never share it."""

    def __init__(self, plant):
        self.context = plant.CreateDefaultContext()


class EndEffectorTwistToJointVelocity(LeafSystem):
    """Maps ``[w_E, v_E]`` (the twist of E in W, expressed in E) to joint velocities.

    .. pydrake_system::

        name: EndEffectorTwistToJointVelocity
        input_ports:
        - w_E
        - v_E
        - state
        - pixels (optional)
        - valid (optional)
        - stage (optional)
        output_ports:
        - qdot
        - X_WE
        - bound

    The twist is saturated (``max_angular`` [rad/s], ``max_linear`` [m/s]) and mapped through
    the Jacobian ``CalcJacobianSpatialVelocity(kV, E, 0, W, E)`` (rows ``[w; v]``). With no
    ``qp`` (``mapper: !Dls``): damped least squares; the arm's redundancy keeps its joints away
    from their limits (joint centering in the Jacobian's null space, gain ``null_gain``
    [rad/s]; 0 turns it off), which leaves the twist unchanged. A joint within ``margin`` of a
    position limit that would move towards it is stopped; with ``reroute`` the others then
    solve for the twist without it, taking up its share by at most ``max_change`` [rad/s] a
    tick from the measured velocity, where they give the twist to within ``max_miss`` of its
    size (:func:`~tbz_drake.control.joints.clamped_least_squares`); without, its share is
    lost. With ``reroute_in_stage`` it reroutes only while its ``stage`` input (the
    controller's precision stage) is 1, and stops the joint otherwise or when the input is
    unconnected. Then the vector is scaled to the speed limits. With ``qp`` (a
    :class:`JointVelocityQp`, ``mapper: !Qp``): the same objective as one QP, the position,
    velocity and acceleration limits as bounds, so that a limit takes out only what it must,
    and, when the QP has :class:`ImageBounds`, rows that keep the features' predicted pixels
    inside the image (from the ``pixels`` and ``valid`` inputs; left unconnected, no rows).
    ``bound`` holds one flag per constraint of ``tbz_drake.control.joint_qp.CONSTRAINTS``
    (position, velocity, acceleration, visibility): 1 where it held some joint (or, for
    visibility, some feature) this tick (the DLS mapper flags position for a stopped joint and
    velocity for the scaling). A non-finite twist
    gives zero joint velocity. ``state`` is the arm's ``[q, v]``; ``plant`` holds only the arm.
    ``X_WE`` is E's pose in W at the measured ``q`` (16, row-major), for the adaptive depth
    (:class:`~tbz_drake.systems.DepthEstimator`).
    """

    def __init__(self, *, plant, frame_E, damping=0.02, max_angular=0.6, max_linear=0.3,
                 margin=0.02, null_gain=0.2, qp=None, reroute=True, reroute_in_stage=False,
                 max_change=1.0, max_miss=None):
        super().__init__()
        self._plant = plant
        self._outside = threading.local()  # a plant context per thread, for calls from outside
        self._E = frame_E
        self._nq = plant.num_positions()
        self._damping = float(damping)
        self._max_w, self._max_v = float(max_angular), float(max_linear)
        self._margin = float(margin)
        self._null_gain = float(null_gain)
        self._qp = qp
        self._reroute = bool(reroute)
        self._max_change = float(max_change)
        self._max_miss = None if max_miss is None else float(max_miss)
        self._lower = plant.GetPositionLowerLimits()
        self._upper = plant.GetPositionUpperLimits()
        self._v_max = plant.GetVelocityUpperLimits()
        self._w_in = self.DeclareVectorInputPort("w_E", 3)
        self._v_in = self.DeclareVectorInputPort("v_E", 3)
        self._state_in = self.DeclareVectorInputPort("state", 2 * self._nq)
        inputs = {self._w_in.ticket(), self._v_in.ticket(), self._state_in.ticket()}
        self._pixels_in = self._valid_in = None
        self._stage_in = None
        if qp is None and reroute and reroute_in_stage:
            self._stage_in = self.DeclareVectorInputPort("stage", 1)
            inputs.add(self._stage_in.ticket())
        if qp is not None and qp.image is not None:
            n = len(qp.image.layout)
            self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
            self._valid_in = self.DeclareVectorInputPort("valid", n)
            inputs |= {self._pixels_in.ticket(), self._valid_in.ticket()}
        # The plant context this system's calculations use, one per Context: allocated with
        # it and never recomputed (it depends on nothing).
        self._scratch = self.DeclareCacheEntry(
            "plant scratch context",
            ValueProducer(allocate=lambda: AbstractValue.Make(_PlantScratch(plant)),
                          calc=lambda context, value: None),
            {self.nothing_ticket()})
        self._solution = self.DeclareCacheEntry(
            "joint velocity and bound flags",
            ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._solve),
            inputs)
        self.DeclareVectorOutputPort("qdot", self._nq, self._calc, {self._solution.ticket()})
        self.DeclareVectorOutputPort("X_WE", 16, self._calc_pose,
                                     prerequisites_of_calc={self._state_in.ticket()})
        self.DeclareVectorOutputPort("bound", len(CONSTRAINTS), self._calc_bound,
                                     {self._solution.ticket()})

    def _calc_pose(self, context, output):
        plant_context = self._scratch.Eval(context).context
        self._plant.SetPositions(plant_context, self._state_in.Eval(context)[: self._nq])
        X_WE = self._plant.CalcRelativeTransform(plant_context, self._plant.world_frame(),
                                                 self._E)
        output.SetFromVector(X_WE.GetAsMatrix4().ravel())

    def joint_velocity(self, q, w_E, v_E, v=None):
        """``qdot`` for configuration ``q`` (and measured joint velocity ``v``, which the QP's
        acceleration limits start from; default zero) and twist ``(w_E, v_E)`` in E; zero if
        the twist is not finite, so nothing NaN ever reaches the arm."""
        return self.solve(q, w_E, v_E, v)[0]

    def solve(self, q, w_E, v_E, v=None, pixels=None, valid=None, plant_context=None,
              reroute=None):
        """``(qdot, bound flags)``; see :meth:`joint_velocity`; ``pixels`` (2N) and ``valid`` (N)
        are the features now, for the QP's visibility rows. ``plant_context`` is the plant
        context to compute the Jacobian in (the system's own, per Context, in a simulation; by
        default one per calling thread). ``reroute`` overrides the system's own choice for a
        joint at its limit (what its ``stage`` input says, in a simulation)."""
        if plant_context is None:
            plant_context = getattr(self._outside, "context", None)
            if plant_context is None:
                plant_context = self._outside.context = self._plant.CreateDefaultContext()
        flags = np.zeros(len(CONSTRAINTS), dtype=bool)
        if not (np.all(np.isfinite(w_E)) and np.all(np.isfinite(v_E))):
            return np.zeros(self._nq), flags
        w_E, v_E = saturate_twist(w_E, v_E, self._max_w, self._max_v)
        self._plant.SetPositions(plant_context, q)
        world = self._plant.world_frame()
        J = self._plant.CalcJacobianSpatialVelocity(
            plant_context, JacobianWrtVariable.kV, self._E, np.zeros(3), world, self._E)
        V = np.concatenate([w_E, v_E])
        JJt = J @ J.T
        x_null = null_space_motion(J, V, q, self._lower, self._upper, self._null_gain, JJt=JJt)
        if self._qp is not None:
            v = np.zeros(self._nq) if v is None else np.asarray(v, dtype=float)
            return self._qp.solve(J, V, q, v, self._lower, self._upper, self._v_max, x_null,
                                  damping=self._damping, margin=self._margin, pixels=pixels,
                                  valid=valid)
        if self._reroute if reroute is None else reroute:
            qdot, blocked = clamped_least_squares(
                J, V, q, self._lower, self._upper, self._damping, self._margin, x_null, JJt,
                v=np.zeros(self._nq) if v is None else v, max_change=self._max_change,
                max_miss=self._max_miss)
        else:
            qdot = damped_least_squares(J, V, self._damping, JJt) + x_null
            qdot, blocked = stop_at_limits(qdot, q, self._lower, self._upper, self._margin)
        qdot, scaled = scale_to_limits(qdot, self._v_max)
        flags[0], flags[1] = bool(blocked.any()), scaled
        return qdot, flags

    def _solve(self, context, value):
        state = self._state_in.Eval(context)
        pixels = valid = None
        if self._pixels_in is not None and self._pixels_in.HasValue(context):
            pixels = self._pixels_in.Eval(context)
            valid = self._valid_in.Eval(context) if self._valid_in.HasValue(context) else None
        reroute = None
        if self._stage_in is not None:  # reroute only while the image law runs
            reroute = (self._stage_in.HasValue(context)
                       and self._stage_in.Eval(context)[0] >= 0.5)
        value.set_value(self.solve(state[: self._nq], self._w_in.Eval(context),
                                   self._v_in.Eval(context), state[self._nq:], pixels, valid,
                                   plant_context=self._scratch.Eval(context).context,
                                   reroute=reroute))

    def _calc(self, context, output):
        output.SetFromVector(self._solution.Eval(context)[0])

    def _calc_bound(self, context, output):
        output.SetFromVector(self._solution.Eval(context)[1].astype(float))
