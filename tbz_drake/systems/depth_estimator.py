"""The online estimate of the desired depth ``Z1*`` (``depth_estimate: adaptive``; the paper's
Remark 2, docs/design.md section 12)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import finite_array, positive_scalar, rotation_matrix
from tbz_drake.control.depth import (
    DepthEstimate,
    DepthParams,
    camera_twist_from_poses,
    caution_factor,
    depth_measurement,
    depth_update,
    initial_estimate,
)
from tbz_drake.signals import STATUS, YES, is_yes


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
        self._X_EC = np.eye(4)
        self._X_EC[:3, :3] = rotation_matrix(R_EC_hat, "R_EC_hat")
        self._X_EC[:3, 3] = finite_array(p_EC_hat, "p_EC_hat", shape=(3,))
        self._params = (params or DepthParams()).check()
        self._dt = 1.0 / positive_scalar(rate_hz, "rate_hz")
        est = initial_estimate(Z1_star_hat, self._params)
        self._band = (est.theta_min, est.theta_max)
        self._m1_in = self.DeclareVectorInputPort("m1_hat", 3)
        self._alpha_in = self.DeclareVectorInputPort("alpha_1", 1)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        self._pose_in = self.DeclareVectorInputPort("X_WE", 16)
        # [theta, P], and the last frame: [m1 (3), alpha_1, YES if it was ok, X_WE (16)].
        self._estimate = self.DeclareDiscreteState([est.theta, est.P])
        self._last = self.DeclareDiscreteState(np.zeros(21))
        self._z_hat = self.DeclareDiscreteState([est.z1_star_hat])
        self._caution = self.DeclareDiscreteState([caution_factor(est, self._params)])
        self.DeclareStateOutputPort("z1_star_hat", self._z_hat)
        self.DeclareStateOutputPort("caution", self._caution)
        self.DeclarePeriodicDiscreteUpdateEvent(self._dt, offset, self._update)

    def _update(self, context, discrete_state):
        theta, P = context.get_discrete_state(self._estimate).get_value()
        est = DepthEstimate(theta, P, *self._band)
        last = context.get_discrete_state(self._last).get_value()
        ok = self._status_in.Eval(context)[0] == STATUS["ok"]
        m1 = self._m1_in.Eval(context)
        alpha = self._alpha_in.Eval(context)[0]
        ok = ok and np.all(np.isfinite(m1)) and np.isfinite(alpha) and alpha > 0.0
        X_WE = self._pose_in.Eval(context)
        if ok and is_yes(last[4]):
            twist = camera_twist_from_poses(last[5:].reshape(4, 4), X_WE.reshape(4, 4),
                                            self._X_EC, self._dt)
            if twist is not None:
                e_prev = np.array([last[0], last[1], -np.log(last[3])])
                e_now = np.array([m1[0], m1[1], -np.log(alpha)])
                y, phi = depth_measurement(e_prev, e_now, last[:3], m1, last[3], alpha,
                                           *twist, self._dt)
                est = depth_update(est, y, phi, self._params)
        discrete_state.get_mutable_vector(self._estimate).SetFromVector([est.theta, est.P])
        discrete_state.get_mutable_vector(self._last).SetFromVector(
            np.r_[m1, alpha, YES, X_WE] if ok else np.zeros(21))
        discrete_state.get_mutable_vector(self._z_hat).SetFromVector([est.z1_star_hat])
        discrete_state.get_mutable_vector(self._caution).SetFromVector(
            [caution_factor(est, self._params)])
