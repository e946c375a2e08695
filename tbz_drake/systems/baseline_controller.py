"""IBVS, PBVS and HBVS as diagram controllers, in place of the TBZ estimator and laws."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.baselines import BaselineController
from tbz_drake.control.visibility import features_for_tick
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
        - features_in_use

    Once a frame (sample and hold at ``rate_hz``, ``offset`` after the camera) it outputs the
    end-effector twist, and, for comparison, the TBZ errors ``e_w`` and ``e_v`` of the same
    estimate. ``status`` uses the estimator's codes (:data:`~tbz_drake.systems.STATUS`); the
    twist is zero unless it is ``ok``. With more than 4 markers it uses the visible ones
    (:func:`~tbz_drake.control.visibility.features_for_tick`); ``features_in_use`` is how many.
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
        self._in_use = self.DeclareDiscreteState([0.0])
        for name, index in (("w_E", self._w), ("v_E", self._v), ("e_w", self._e_w),
                            ("e_v", self._e_v), ("status", self._status),
                            ("features_in_use", self._in_use)):
            self.DeclareStateOutputPort(name, index)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        zero = np.zeros(3)
        w_E = v_E = e_w = e_v = zero
        in_use = 0
        if self._recorded_in.Eval(context)[0] < 0.5:
            status = STATUS["waiting_for_desired_image"]
        else:
            p = self._pixels_in.Eval(context).reshape(-1, 2)
            p_star = self._p_star_in.Eval(context).reshape(-1, 2)
            valid = self._valid_in.Eval(context)
            use = features_for_tick(p, p_star, valid)
            if isinstance(use, str):
                status = STATUS[use]
            else:
                rows, p, p_star = use
                w_E, v_E, tick = self._ctrl.step(p, p_star, rows=rows)
                status = STATUS["ok" if tick.status == "ok" else "degenerate"]
                e_w, e_v = (tick.e_w, tick.e_v) if tick.status == "ok" else (zero, zero)
                in_use = int(np.sum(valid > 0.5)) if tick.status == "ok" else 0
        for index, value in ((self._w, w_E), (self._v, v_E), (self._e_w, e_w),
                             (self._e_v, e_v), (self._status, [status]),
                             (self._in_use, [in_use])):
            discrete_state.get_mutable_vector(index).SetFromVector(value)
