"""Integrates the joint-velocity command into the desired state of an inverse-dynamics
controller."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar


class JointVelocityIntegrator(LeafSystem):
    """Samples ``qdot`` at ``rate_hz`` and outputs ``[q_d(t), qdot]`` with ``q_d`` integrated
    exactly between samples and kept inside ``[q_lower + margin, q_upper - margin]``.

    .. pydrake_system::

        name: JointVelocityIntegrator
        input_ports:
        - qdot
        output_ports:
        - desired_state

    Feed ``desired_state`` to Drake's ``InverseDynamicsController`` (which compensates gravity).
    """

    def __init__(self, *, q0, q_lower, q_upper, rate_hz=100.0, margin=0.02):
        super().__init__()
        q0 = np.asarray(q0, dtype=float)
        n = len(q0)
        self._lower = np.asarray(q_lower, dtype=float) + margin
        self._upper = np.asarray(q_upper, dtype=float) - margin
        self._period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._qdot_in = self.DeclareVectorInputPort("qdot", n)
        self._q = self.DeclareDiscreteState(q0)
        self._v = self.DeclareDiscreteState(n)
        self._t = self.DeclareDiscreteState(1)
        self.DeclareVectorOutputPort(
            "desired_state", 2 * n, self._calc,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

    def _q_at(self, context, t):
        q = context.get_discrete_state(self._q).get_value()
        v = context.get_discrete_state(self._v).get_value()
        t_k = context.get_discrete_state(self._t).get_value()[0]
        return np.clip(q + v * (t - t_k), self._lower, self._upper), v

    def _update(self, context, discrete_state):
        t = context.get_time()
        q, _ = self._q_at(context, t)
        v = np.array(self._qdot_in.Eval(context))
        # Stop a joint at its clamp rather than let the desired velocity fight it.
        v[((q >= self._upper) & (v > 0)) | ((q <= self._lower) & (v < 0))] = 0.0
        discrete_state.get_mutable_vector(self._q).SetFromVector(q)
        discrete_state.get_mutable_vector(self._v).SetFromVector(v)
        discrete_state.get_mutable_vector(self._t).SetFromVector([t])

    def _calc(self, context, output):
        q, v = self._q_at(context, context.get_time())
        output.SetFromVector(np.concatenate([q, v]))
