"""IBVS, PBVS and HBVS as diagram controllers, in place of the TBZ estimator and laws."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.baselines import BaselineController
from tbz_drake.systems.homography_estimator import STATUS


class BaselineServoController(LeafSystem):
    """A classic visual servo on the same inputs as the TBZ chain
    (:class:`~tbz_drake.control.baselines.BaselineController`).

    .. pydrake_system::

        name: BaselineServoController
        input_ports:
        - pixels
        - valid
        - p_star
        - recorded
        output_ports:
        - w_E
        - v_E
        - e_w
        - e_v
        - status

    Once a frame (sample and hold at ``rate_hz``, ``offset`` after the camera) it outputs the
    end-effector twist, and, for comparison, the TBZ errors ``e_w`` and ``e_v`` of the same
    estimate. ``status`` uses the estimator's codes (:data:`~tbz_drake.systems.STATUS`); the
    twist is zero unless it is ``ok``.
    """

    def __init__(self, *, kind, num_markers, A_hat, R_EC_hat, Z1_star_hat, gain=1.0,
                 interaction="mean", rate_hz=30.0, offset=0.0, layout=None):
        super().__init__()
        n = int(num_markers)
        self._ctrl = BaselineController(kind, A_hat=A_hat, R_EC_hat=R_EC_hat,
                                        Z1_star_hat=Z1_star_hat, lam=gain, lambda_v=gain,
                                        lambda_w=gain, interaction=interaction,
                                        layout=layout)
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._p_star_in = self.DeclareVectorInputPort("p_star", 2 * n)
        self._recorded_in = self.DeclareVectorInputPort("recorded", 1)
        self._w = self.DeclareDiscreteState(3)
        self._v = self.DeclareDiscreteState(3)
        self._e_w = self.DeclareDiscreteState(3)
        self._e_v = self.DeclareDiscreteState(3)
        self._status = self.DeclareDiscreteState([STATUS["waiting_for_desired_image"]])
        for name, index in (("w_E", self._w), ("v_E", self._v), ("e_w", self._e_w),
                            ("e_v", self._e_v), ("status", self._status)):
            self.DeclareStateOutputPort(name, index)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        zero = np.zeros(3)
        w_E = v_E = e_w = e_v = zero
        if self._recorded_in.Eval(context)[0] < 0.5:
            status = STATUS["waiting_for_desired_image"]
        elif not np.all(self._valid_in.Eval(context) > 0.5):
            status = STATUS["features_lost"]
        else:
            w_E, v_E, tick = self._ctrl.step(self._pixels_in.Eval(context).reshape(-1, 2),
                                             self._p_star_in.Eval(context).reshape(-1, 2))
            status = STATUS["ok" if tick.status == "ok" else "degenerate"]
            e_w, e_v = (tick.e_w, tick.e_v) if tick.status == "ok" else (zero, zero)
        for index, value in ((self._w, w_E), (self._v, v_E), (self._e_w, e_w),
                             (self._e_v, e_v), (self._status, [status])):
            discrete_state.get_mutable_vector(index).SetFromVector(value)
