"""A classic visual servo law (IBVS, PBVS, HBVS, ...) as a diagram controller, in place of the
TBZ estimator and laws."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.visibility import features_for_tick
from tbz_drake.signals import STATUS, is_yes, yes_flags


class BaselineServoController(LeafSystem):
    """Any law with the step of :class:`~tbz_drake.control.baselines.LawController`, once a
    frame, on the same inputs as the TBZ chain.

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

    ``controller`` has ``step(p, p_star, rows) -> (w_E, v_E, tick)``, the tick with ``e_w``,
    ``e_v`` and ``status``. Once a frame (sample and hold at ``rate_hz``, ``offset`` after the
    camera) this system outputs the end-effector twist, and, for comparison, the TBZ errors
    ``e_w`` and ``e_v`` of the same estimate. ``status`` uses the estimator's codes
    (:data:`~tbz_drake.signals.STATUS`); the twist is zero unless it is ``ok``. With more than
    4 markers it uses the visible ones (:func:`~tbz_drake.control.visibility.features_for_tick`);
    ``features_in_use`` is how many.
    """

    def __init__(self, *, controller, num_markers, rate_hz=30.0, offset=0.0):
        super().__init__()
        n = int(num_markers)
        self._ctrl = controller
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
        if not is_yes(self._recorded_in.Eval(context)[0]):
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
                in_use = int(np.sum(yes_flags(valid))) if tick.status == "ok" else 0
        for index, value in ((self._w, w_E), (self._v, v_E), (self._e_w, e_w),
                             (self._e_v, e_v), (self._status, [status]),
                             (self._in_use, [in_use])):
            discrete_state.get_mutable_vector(index).SetFromVector(value)
