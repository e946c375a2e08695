"""The rotation controller, eq. (42)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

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
    """

    def __init__(self, *, R_EC_hat, lambda_w):
        super().__init__()
        self._R_EC_hat = np.asarray(R_EC_hat, dtype=float)
        self._lambda_w = float(lambda_w)
        self._R_in = self.DeclareVectorInputPort("R_hat_d", 9)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        deps = {self._R_in.ticket(), self._status_in.ticket()}
        self.DeclareVectorOutputPort("e_w", 3, self._calc_e_w, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("w_E", 3, self._calc_w_E, prerequisites_of_calc=deps)

    def _e_w(self, context):
        if self._status_in.Eval(context)[0] != 0.0:
            return np.zeros(3)
        return rotation_error(self._R_in.Eval(context).reshape(3, 3))

    def _calc_e_w(self, context, output):
        output.SetFromVector(self._e_w(context))

    def _calc_w_E(self, context, output):
        output.SetFromVector(rotation_law(self._e_w(context), self._R_EC_hat, self._lambda_w))
