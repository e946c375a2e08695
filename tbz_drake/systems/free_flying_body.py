"""A body moved kinematically by a commanded twist: the free-flying camera's flange."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import finite_array, positive_scalar
from tbz_drake.control.joint_qp import CONSTRAINTS
from tbz_drake.control.joints import saturate_twist
from tbz_drake.geometry import screw_motion

# The state: the pose at the last frame (the top 3 rows of X_WE, [R_WE | p_WE], row-major), the
# pose at the next frame (the same), the held twist [w_E (3), v_E (3)], the next frame's time,
# and whether the speed limits scaled the twist.
_X, _X_NEXT = slice(0, 12), slice(12, 24)
_W, _V, _T_NEXT, _LIMITED = slice(24, 27), slice(27, 30), 30, 31
_SIZE = 32
#: [s] how early a time counts as the next frame's (events fall a rounding error apart).
_EARLY = 1e-9
_LAST_ROW = (0.0, 0.0, 0.0, 1.0)
_VELOCITY = CONSTRAINTS.index("velocity")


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

    Once a control period (``rate_hz``, ``offset``: just after the controller's update of the
    same frame) it samples the twist ``[w_E, v_E]`` (of E in W, expressed in E), scaled down to
    ``max_angular`` [rad/s] and ``max_linear`` [m/s] where it is faster (each keeping its
    direction; a twist that is not finite reads as zero), and holds it over the frame: at the
    next frame the body is where that screw motion takes it,
    ``X_WE(t_k+1) = X_WE(t_k) exp(T_k / rate_hz)`` (:func:`~tbz_drake.geometry.screw_motion`),
    Euler's method on the group of poses. Between frames the outputs hold the last frame's
    pose: the cameras see the body at the frames only.

    ``positions`` are the free body's in the scene's plant (a unit quaternion ``w, x, y, z``,
    then ``p_WE``), for ``MultibodyPositionToGeometryPose``; ``state`` is ``[positions, w_W,
    v_W]`` (the held twist in W); ``X_WE`` is the pose (16, row-major). ``body_poses`` is every
    body's pose of ``plant`` (the scene, posed by this system), in the plant's body order: the
    others are welded to the world, so they are those of its default context. ``bound`` holds
    one flag per :data:`~tbz_drake.control.joint_qp.CONSTRAINTS`: ``velocity`` where the
    speed limits scaled the twist. Everything that changes is this system's state.
    """

    def __init__(self, *, X_WE0, rate_hz, offset=0.0, max_angular=np.inf, max_linear=np.inf,
                 plant=None, body_index=None):
        super().__init__()
        X = np.asarray(X_WE0.GetAsMatrix4() if isinstance(X_WE0, RigidTransform) else X_WE0,
                       dtype=float)
        finite_array(X, "X_WE0", (4, 4))
        self._period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._offset = float(offset)
        self._max_w, self._max_v = float(max_angular), float(max_linear)
        if not (self._max_w > 0 and self._max_v > 0):
            raise ValueError("max_angular and max_linear: must be positive (inf for no limit)")
        initial = np.zeros(_SIZE)
        initial[_X] = initial[_X_NEXT] = X[:3].ravel()
        self._w = self.DeclareVectorInputPort("w_E", 3)
        self._v = self.DeclareVectorInputPort("v_E", 3)
        self._state = self.DeclareDiscreteState(initial)
        moving = {self.discrete_state_ticket(self._state), self.time_ticket()}
        self.DeclareVectorOutputPort("positions", 7, self._calc_positions, moving)
        self.DeclareVectorOutputPort("state", 13, self._calc_state, moving)
        self.DeclareVectorOutputPort("X_WE", 16, self._calc_pose, moving)
        self.DeclareVectorOutputPort("bound", len(CONSTRAINTS), self._calc_bound,
                                     {self.discrete_state_ticket(self._state)})
        if plant is not None:
            context = plant.CreateDefaultContext()
            self._welded = [plant.EvalBodyPoseInWorld(context, plant.get_body(BodyIndex(k)))
                            for k in range(plant.num_bodies())]
            self._body = int(body_index)
            self.DeclareAbstractOutputPort(
                "body_poses", lambda: AbstractValue.Make(list(self._welded)),
                self._calc_body_poses, moving)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, self._offset, self._update)

    def set_pose(self, context, X_WE):
        """Put the body at ``X_WE`` (4x4), at rest, in this system's ``context``."""
        X = np.asarray(X_WE, dtype=float)
        value = np.zeros(_SIZE)
        value[_X] = value[_X_NEXT] = X[:3].ravel()
        value[_T_NEXT] = context.get_time()
        context.get_mutable_discrete_state(self._state).SetFromVector(value)

    def _top(self, context, x=None):
        """The top 3 rows of the pose now (3, 4): the next frame's once it has come, else the
        last one's (``x``: the state, when the caller has it)."""
        if x is None:
            x = context.get_discrete_state(self._state).get_value()
        rows = _X_NEXT if context.get_time() >= x[_T_NEXT] - _EARLY else _X
        return x[rows].reshape(3, 4)

    def _now(self, context, x=None):
        """The pose now (4, 4): :meth:`_top` with ``[0, 0, 0, 1]`` below."""
        X = np.empty((4, 4))
        X[:3], X[3] = self._top(context, x), _LAST_ROW
        return X

    def _update(self, context, discrete_state):
        t_k = round((context.get_time() - self._offset) / self._period) * self._period
        X = self._now(context)  # the pose at this frame, t_k
        w = self._w.Eval(context) if self._w.HasValue(context) else np.zeros(3)
        v = self._v.Eval(context) if self._v.HasValue(context) else np.zeros(3)
        if not (np.isfinite(w).all() and np.isfinite(v).all()):
            w, v = np.zeros(3), np.zeros(3)
        w_held, v_held = saturate_twist(w, v, self._max_w, self._max_v)
        limited = w_held is not w or v_held is not v  # saturate_twist scales a new array
        X_next = X @ screw_motion(w_held, v_held, self._period)
        new = np.empty(_SIZE)
        new[_X], new[_X_NEXT] = X[:3].ravel(), X_next[:3].ravel()
        new[_W], new[_V] = w_held, v_held
        new[_T_NEXT], new[_LIMITED] = t_k + self._period, float(limited)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)

    def _calc_positions(self, context, output):
        output.SetFromVector(_positions(self._top(context)))

    def _calc_state(self, context, output):
        x = context.get_discrete_state(self._state).get_value()
        top = self._top(context, x)
        R = top[:, :3]
        output.SetFromVector(np.concatenate([_positions(top), R @ x[_W], R @ x[_V]]))

    def _calc_pose(self, context, output):
        output.SetFromVector(self._now(context).ravel())

    def _calc_bound(self, context, output):
        flags = np.zeros(len(CONSTRAINTS))
        flags[_VELOCITY] = context.get_discrete_state(self._state).get_value()[_LIMITED]
        output.SetFromVector(flags)

    def _calc_body_poses(self, context, output):
        poses = list(self._welded)
        poses[self._body] = RigidTransform.MakeUnchecked(self._top(context))  # a rotation
        output.set_value(poses)


def _positions(top):
    """A free body's positions in a plant, from the top 3 rows of its pose: its quaternion
    ``w, x, y, z``, then ``p``."""
    q = RotationMatrix.MakeUnchecked(top[:, :3]).ToQuaternion()  # a rotation, by construction
    return np.concatenate([q.wxyz(), top[:, 3]])

