"""The rotation controller, eq. (42)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.rotation import rotation_error, rotation_law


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
        self._R_EC_hat = np.asarray(R_EC_hat, dtype=float)
        self._lambda_w = float(lambda_w)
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
            e_w = rotation_error(self._R_in.Eval(context).reshape(3, 3))
            w_E = rotation_law(e_w, self._R_EC_hat, self._lambda_w)
        discrete_state.get_mutable_vector(self._e_w).SetFromVector(e_w)
        discrete_state.get_mutable_vector(self._w_E).SetFromVector(w_E)
