"""The online estimate of the desired depth ``Z1*`` (``depth_estimate: adaptive``; the paper's
Remark 2, docs/design.md section 12)."""

from pydrake.systems.framework import LeafSystem

from tbz_drake.control.depth import DepthTracker
from tbz_drake.signals import STATUS


class DepthEstimator(LeafSystem):
    """:func:`~tbz_drake.control.depth.depth_update` once a frame, from the estimator's point 1
    and depth ratio of this frame and the last, and the end effector's measured motion between
    them.

    .. pydrake_system::

        name: DepthEstimator
        input_ports:
        - m1_hat
        - alpha_1
        - status
        - X_WE
        output_ports:
        - z1_star_hat
        - caution

    ``m1_hat``, ``alpha_1`` and ``status`` are the homography estimator's (eqs. 11, 57);
    ``X_WE`` the end effector's measured pose (16, row-major, e.g.
    :class:`~tbz_drake.systems.EndEffectorTwistToJointVelocity`'s), whose change between the
    frames gives the camera's motion through the estimated ``R_EC_hat`` and ``p_EC_hat``
    (:func:`~tbz_drake.control.depth.camera_twist_from_poses`). ``z1_star_hat`` is the estimate
    ``1 / theta`` [m];
    ``caution`` the scale in (0, 1] for the translation command
    (:func:`~tbz_drake.control.depth.caution_factor`). A frame whose status, or the last
    frame's, is not ``ok`` leaves the estimate as it is. Sample and hold at ``rate_hz``, an
    ``offset`` after the estimator and before the controllers.
    """

    def __init__(self, *, R_EC_hat, p_EC_hat, Z1_star_hat, params=None, rate_hz=30.0,
                 offset=0.0):
        super().__init__()
        self._tracker = DepthTracker(R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
                                     Z1_star_hat=Z1_star_hat, params=params, rate_hz=rate_hz)
        self._m1_in = self.DeclareVectorInputPort("m1_hat", 3)
        self._alpha_in = self.DeclareVectorInputPort("alpha_1", 1)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        self._pose_in = self.DeclareVectorInputPort("X_WE", 16)
        # DepthTracker's memory: [theta, P], and the last frame.
        memory = self._tracker.initial_memory()
        self._memory = self.DeclareDiscreteState(memory)
        z_hat, caution = self._tracker.outputs(memory)
        self._z_hat = self.DeclareDiscreteState([z_hat])
        self._caution = self.DeclareDiscreteState([caution])
        self.DeclareStateOutputPort("z1_star_hat", self._z_hat)
        self.DeclareStateOutputPort("caution", self._caution)
        self.DeclarePeriodicDiscreteUpdateEvent(self._tracker.dt, offset, self._update)

    def _update(self, context, discrete_state):
        memory = self._tracker.frame(
            context.get_discrete_state(self._memory).get_value(),
            self._status_in.Eval(context)[0] == STATUS["ok"], self._m1_in.Eval(context),
            self._alpha_in.Eval(context)[0], self._pose_in.Eval(context))
        z_hat, caution = self._tracker.outputs(memory)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(memory)
        discrete_state.get_mutable_vector(self._z_hat).SetFromVector([z_hat])
        discrete_state.get_mutable_vector(self._caution).SetFromVector([caution])
