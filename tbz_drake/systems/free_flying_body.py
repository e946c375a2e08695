"""A body moved kinematically by a commanded twist: the free-flying camera's flange."""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import finite_array, positive_scalar
from tbz_drake.control.joint_qp import CONSTRAINTS
from tbz_drake.control.joints import saturate_twist
from tbz_drake.geometry import quaternion_wxyz, screw_step

_VELOCITY = CONSTRAINTS.index("velocity")
_ZERO = [0.0, 0.0, 0.0]


class FreeFlyingBody(LeafSystem):
    """The flange E of a free-flying camera, moved by the commanded twist with no dynamics and
    no joints.

    .. pydrake_system::

        name: FreeFlyingBody
        input_ports:
        - w_E
        - v_E
        output_ports:
        - positions
        - state
        - X_WE
        - body_poses
        - bound

    Once a control period (``rate_hz``, ``offset``: at the end of the frame, after the
    controller's update of the frame, :data:`~tbz_drake.phases.Phase.ARM`) it takes the twist
    ``[w_E, v_E]`` (of E in W, expressed in E), scaled down to ``max_angular`` [rad/s] and
    ``max_linear`` [m/s] where it is faster (each keeping its direction; a twist that is not
    finite reads as zero), and moves the body to where that screw motion held over the frame
    takes it, ``X_WE(t_k+1) = X_WE(t_k) exp(T_k / rate_hz)``
    (:func:`~tbz_drake.geometry.screw_step`): Euler's method on the group of poses. The
    outputs are the pose the body reached at its last update, so a camera of the next frame
    sees it there.

    ``positions`` are the free body's in the scene's plant (a unit quaternion ``w, x, y, z``,
    then ``p_WE``), for ``MultibodyPositionToGeometryPose``; ``state`` is ``[positions, w_W,
    v_W]`` (the twist that moved it there, in W); ``X_WE`` is the pose (16, row-major).
    ``body_poses`` is every body's pose of ``plant`` (the scene, posed by this system), in the
    plant's body order: the others are welded to the world, so they are those of its default
    context. ``bound`` holds one flag per :data:`~tbz_drake.control.joint_qp.CONSTRAINTS`:
    ``velocity`` where the speed limits scaled the twist. All but ``body_poses`` are this
    system's state, output as it is, and ``positions`` the first 7 of ``state`` (one Python
    call a frame: the update).
    """

    def __init__(self, *, X_WE0, rate_hz, offset=0.0, max_angular=np.inf, max_linear=np.inf,
                 plant=None, body_index=None):
        super().__init__()
        X = np.asarray(X_WE0.GetAsMatrix4() if isinstance(X_WE0, RigidTransform) else X_WE0,
                       dtype=float)
        finite_array(X, "X_WE0", (4, 4))
        self._period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._max_w, self._max_v = float(max_angular), float(max_linear)
        if not (self._max_w > 0 and self._max_v > 0):
            raise ValueError("max_angular and max_linear: must be positive (inf for no limit)")
        self._limits = math.isfinite(self._max_w) or math.isfinite(self._max_v)
        self._w = self.DeclareVectorInputPort("w_E", 3)
        self._v = self.DeclareVectorInputPort("v_E", 3)
        self._pose = self.DeclareDiscreteState(X.ravel())
        self._state = self.DeclareDiscreteState(_state_of(X.ravel().tolist()))
        self._bound = self.DeclareDiscreteState(len(CONSTRAINTS))
        self.DeclareVectorOutputPort("positions", 7, self._calc_positions,
                                     {self.discrete_state_ticket(self._state)})
        self.DeclareStateOutputPort("state", self._state)
        self.DeclareStateOutputPort("X_WE", self._pose)
        self.DeclareStateOutputPort("bound", self._bound)
        if plant is not None:
            context = plant.CreateDefaultContext()
            self._welded = [plant.EvalBodyPoseInWorld(context, plant.get_body(BodyIndex(k)))
                            for k in range(plant.num_bodies())]
            self._body = int(body_index)
            self.DeclareAbstractOutputPort(
                "body_poses", lambda: AbstractValue.Make(list(self._welded)),
                self._calc_body_poses, {self.discrete_state_ticket(self._pose)})
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, float(offset), self._update)

    def set_pose(self, context, X_WE):
        """Put the body at ``X_WE`` (4x4), at rest, in this system's ``context``."""
        X = np.asarray(X_WE, dtype=float).ravel()
        context.get_mutable_discrete_state(self._pose).SetFromVector(X)
        context.get_mutable_discrete_state(self._state).SetFromVector(_state_of(X.tolist()))
        context.get_mutable_discrete_state(self._bound).SetFromVector(
            np.zeros(len(CONSTRAINTS)))

    def _update(self, context, discrete_state):
        # Scalar arithmetic on lists: numpy's calls on 3-vectors cost more than the arithmetic.
        X = context.get_discrete_state(self._pose).get_value().tolist()
        w = self._w.Eval(context).tolist() if self._w.HasValue(context) else _ZERO
        v = self._v.Eval(context).tolist() if self._v.HasValue(context) else _ZERO
        if not all(map(math.isfinite, w + v)):
            w, v = _ZERO, _ZERO
        if self._limits:
            w_E, v_E = np.array(w), np.array(v)
            w_held, v_held = saturate_twist(w_E, v_E, self._max_w, self._max_v)
            limited = w_held is not w_E or v_held is not v_E  # it scales into a new array
            w, v = w_held.tolist(), v_held.tolist()
            discrete_state.get_mutable_value(self._bound)[_VELOCITY] = float(limited)
        X_next = screw_step(X, w, v, self._period)
        discrete_state.get_mutable_value(self._pose)[:] = X_next
        discrete_state.get_mutable_value(self._state)[:] = _state_of(X_next, w, v)

    def _calc_positions(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).get_value()[:7])

    def _calc_body_poses(self, context, output):
        poses = list(self._welded)
        X = context.get_discrete_state(self._pose).get_value().reshape(4, 4)
        poses[self._body] = RigidTransform.MakeUnchecked(X[:3])  # a rotation, by construction
        output.set_value(poses)


def _state_of(X, w_E=_ZERO, v_E=_ZERO):
    """``[positions, w_W, v_W]`` (13 floats) of the free body at pose ``X`` (16 floats,
    row-major) with the twist ``w_E, v_E`` expressed in E: its positions in a plant (the unit
    quaternion ``w, x, y, z``, then ``p_WE``) and that twist in W, ``R_WE w_E`` and ``R_WE
    v_E``."""
    rows = (X[0:3], X[4:7], X[8:11])
    (a, b, c), (d, e, f) = w_E, v_E
    return [*quaternion_wxyz(X), X[3], X[7], X[11],
            *(r0 * a + r1 * b + r2 * c for r0, r1, r2 in rows),
            *(r0 * d + r1 * e + r2 * f for r0, r1, r2 in rows)]
