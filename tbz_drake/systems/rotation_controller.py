"""The rotation controller, eq. (42)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar, rotation_matrix
from tbz_drake.control.controller import rotation_tick


class RotationController(LeafSystem):
    """``e_w = u theta`` of ``R_hat_d`` (eqs. 38-39) and ``w_E = lambda_w R_EC_hat e_w``
    (eq. 42), in the end-effector frame E [rad/s]; zero unless ``status`` is 0 (ok).

    .. pydrake_system::

        name: RotationController
        input_ports:
        - R_hat_d
        - status
        output_ports:
        - e_w
        - w_E

    Sample and hold at ``rate_hz`` (the camera's), an ``offset`` after the estimator's update so
    it sees the same frame.
    """

    def __init__(self, *, R_EC_hat, lambda_w, rate_hz=30.0, offset=0.0):
        super().__init__()
        self._R_rows = rotation_matrix(R_EC_hat, "R_EC_hat").tolist()
        self._lambda_w = positive_scalar(lambda_w, "lambda_w")
        self._R_in = self.DeclareVectorInputPort("R_hat_d", 9)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        self._e_w = self.DeclareDiscreteState(3)
        self._w_E = self.DeclareDiscreteState(3)
        self.DeclareStateOutputPort("e_w", self._e_w)
        self.DeclareStateOutputPort("w_E", self._w_E)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        if self._status_in.Eval(context)[0] != 0.0:
            e_w = w_E = np.zeros(3)
        else:
            R = self._R_in.Eval(context).tolist()
            e_w, w_E = rotation_tick([R[0:3], R[3:6], R[6:9]], self._R_rows, self._lambda_w)
        discrete_state.get_mutable_vector(self._e_w).SetFromVector(e_w)
        discrete_state.get_mutable_vector(self._w_E).SetFromVector(w_E)
