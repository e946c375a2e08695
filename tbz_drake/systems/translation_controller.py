"""The composite translation controller, eqs. (53), (58)-(61)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar, rotation_matrix
from tbz_drake.control.controller import translation_tick


class TranslationController(LeafSystem):
    """``e_v`` of eq. (53) from point 1 and ``v_E`` of eq. (60) in E [m/s]; zero unless
    ``status`` is 0 (ok).

    .. pydrake_system::

        name: TranslationController
        input_ports:
        - m1_hat
        - m1d_hat
        - alpha_1
        - status
        output_ports:
        - e_v
        - v_E

    ``m1_hat = A_hat^-1 p_1`` and ``m1d_hat = A_hat^-1 p*_1`` (eqs. 11, 13) come from the
    estimator, for the same frame as ``alpha_1``; ``Z1_hat = Z1_star_hat / alpha_1`` (eq. 59).
    Sample and hold at ``rate_hz``, an ``offset`` after the estimator's update.

    With ``depth_input=True`` it has two more inputs from
    :class:`~tbz_drake.systems.DepthEstimator` (docs/design.md section 12): ``z1_star_hat``
    (1), the depth to use in place of the constant ``Z1_star_hat``, and ``caution`` (1), a
    scale in (0, 1] on ``v_E``.
    """

    def __init__(self, *, R_EC_hat, Z1_star_hat, gains, rate_hz=30.0, offset=0.0,
                 depth_input=False):
        super().__init__()
        self._R_rows = rotation_matrix(R_EC_hat, "R_EC_hat").tolist()
        self._Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self._gains = dict(gains)
        self._m1_in = self.DeclareVectorInputPort("m1_hat", 3)
        self._m1d_in = self.DeclareVectorInputPort("m1d_hat", 3)
        self._alpha_in = self.DeclareVectorInputPort("alpha_1", 1)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        self._depth_in = self._caution_in = None
        if depth_input:
            self._depth_in = self.DeclareVectorInputPort("z1_star_hat", 1)
            self._caution_in = self.DeclareVectorInputPort("caution", 1)
        self._e_v = self.DeclareDiscreteState(3)
        self._v_E = self.DeclareDiscreteState(3)
        self.DeclareStateOutputPort("e_v", self._e_v)
        self.DeclareStateOutputPort("v_E", self._v_E)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        if self._status_in.Eval(context)[0] != 0.0:
            e_v = v_E = np.zeros(3)
        else:
            Z1_star, scale = self._Z1_star_hat, 1.0
            if self._depth_in is not None:
                Z1_star = self._depth_in.Eval(context)[0]
                scale = self._caution_in.Eval(context)[0]
            e_v, v_E = translation_tick(
                self._m1_in.Eval(context).tolist(), self._m1d_in.Eval(context).tolist(),
                float(self._alpha_in.Eval(context)[0]), float(Z1_star), self._R_rows,
                self._gains, float(scale))
        discrete_state.get_mutable_vector(self._e_v).SetFromVector(e_v)
        discrete_state.get_mutable_vector(self._v_E).SetFromVector(v_E)
