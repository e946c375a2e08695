"""Integrates the joint-velocity command into the desired state of an inverse-dynamics
controller, in C++ primitives so nothing in Python runs at the plant's rate."""

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    DiscreteTimeIntegrator,
    Multiplexer,
    Saturation,
    ZeroOrderHold,
)

from tbz_drake._checks import positive_scalar


class JointVelocityIntegrator(Diagram):
    """Samples ``qdot`` at ``rate_hz``, integrates it every ``time_step`` and outputs
    ``[q_d, qdot]`` with ``q_d`` kept inside ``[q_lower + margin, q_upper - margin]``.

    .. pydrake_system::

        name: JointVelocityIntegrator
        input_ports:
        - qdot
        output_ports:
        - desired_state

    Feed ``desired_state`` to Drake's ``InverseDynamicsController`` (which compensates gravity).
    Inside: ``ZeroOrderHold`` (the sample) -> ``DiscreteTimeIntegrator`` (one ``time_step``
    behind the sample) -> ``Adder`` with the constant ``q0`` -> ``Saturation`` (the limits), and
    a ``Multiplexer`` joining ``q_d`` and the held ``qdot``. The mapper upstream stops joints at
    their limits, so the integral cannot wind up far past the clamp.
    """

    def __init__(self, *, q0, q_lower, q_upper, rate_hz=100.0, time_step=1e-3, margin=0.02):
        super().__init__()
        q0 = np.asarray(q0, dtype=float)
        n = len(q0)
        builder = DiagramBuilder()
        hold = builder.AddNamedSystem(
            "sample", ZeroOrderHold(1.0 / positive_scalar(rate_hz, "rate_hz"), n))
        integral = builder.AddNamedSystem(
            "integral", DiscreteTimeIntegrator(n, positive_scalar(time_step, "time_step")))
        start = builder.AddNamedSystem("q0", ConstantVectorSource(q0))
        add = builder.AddNamedSystem("q0_plus_integral", Adder(2, n))
        clamp = builder.AddNamedSystem("limits", Saturation(
            np.asarray(q_lower, dtype=float) + margin, np.asarray(q_upper, dtype=float) - margin))
        mux = builder.AddNamedSystem("state", Multiplexer([n, n]))
        builder.Connect(hold.get_output_port(), integral.get_input_port())
        builder.Connect(start.get_output_port(), add.get_input_port(0))
        builder.Connect(integral.get_output_port(), add.get_input_port(1))
        builder.Connect(add.get_output_port(), clamp.get_input_port())
        builder.Connect(clamp.get_output_port(), mux.get_input_port(0))
        builder.Connect(hold.get_output_port(), mux.get_input_port(1))
        builder.ExportInput(hold.get_input_port(), "qdot")
        builder.ExportOutput(mux.get_output_port(), "desired_state")
        builder.BuildInto(self)
