"""The composite translation controller, eqs. (53), (58)-(61)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake.control.translation import translation_error, translation_law


class TranslationController(LeafSystem):
    """``e_v`` of eq. (53) from point 1 (row 0) and ``v_E`` of eq. (60) in E [m/s]; zero unless
    ``status`` is 0 (ok).

    .. pydrake_system::

        name: TranslationController
        input_ports:
        - pixels
        - p_star
        - alpha_1
        - status
        output_ports:
        - e_v
        - v_E

    ``m1_hat = A_hat^-1 p_1`` and ``m1d_hat = A_hat^-1 p*_1`` (eqs. 11, 13);
    ``Z1_hat = Z1_star_hat / alpha_1`` (eq. 59).
    """

    def __init__(self, *, num_markers, A_hat, R_EC_hat, Z1_star_hat, gains):
        super().__init__()
        n = int(num_markers)
        self._A_hat_inv = np.linalg.inv(np.asarray(A_hat, dtype=float))
        self._R_EC_hat = np.asarray(R_EC_hat, dtype=float)
        self._Z1_star_hat = float(Z1_star_hat)
        self._gains = dict(gains)
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._p_star_in = self.DeclareVectorInputPort("p_star", 2 * n)
        self._alpha_in = self.DeclareVectorInputPort("alpha_1", 1)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        deps = {port.ticket() for port in (self._pixels_in, self._p_star_in, self._alpha_in,
                                           self._status_in)}
        self.DeclareVectorOutputPort("e_v", 3, self._calc_e_v, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("v_E", 3, self._calc_v_E, prerequisites_of_calc=deps)

    def _errors(self, context):
        """``(e_v, m1_hat, alpha_1)`` or None when the status is not ok."""
        if self._status_in.Eval(context)[0] != 0.0:
            return None
        alpha_1 = self._alpha_in.Eval(context)[0]
        m1 = self._A_hat_inv @ np.append(self._pixels_in.Eval(context)[:2], 1.0)
        m1d = self._A_hat_inv @ np.append(self._p_star_in.Eval(context)[:2], 1.0)
        return translation_error(m1, m1d, alpha_1), m1, alpha_1

    def _calc_e_v(self, context, output):
        errors = self._errors(context)
        output.SetFromVector(np.zeros(3) if errors is None else errors[0])

    def _calc_v_E(self, context, output):
        errors = self._errors(context)
        if errors is None:
            output.SetFromVector(np.zeros(3))
            return
        e_v, m1, alpha_1 = errors
        g = self._gains
        output.SetFromVector(translation_law(e_v, m1, self._Z1_star_hat / alpha_1,
                                             self._R_EC_hat, g["k_n0"], g["k_n1"], g["k_n2"]))
