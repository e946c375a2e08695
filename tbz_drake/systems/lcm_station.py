"""The LeafSystems of the station's end of the LCM link (docs/hardware.md): the command reader
(Drake's ``IiwaCommandReceiver`` stops the simulation at a command of the wrong size; a station
must count it and go on), the status publisher (Drake's ``IiwaStatusSender`` and
``LcmPublisherSystem``, :func:`add_status_publisher`) and the image publisher. The controller's
end is :mod:`tbz_drake.systems.lcm_link`.
"""

from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.common.value import AbstractValue
from pydrake.manipulation import IiwaStatusSender
from pydrake.systems.framework import LeafSystem
from pydrake.systems.lcm import LcmPublisherSystem
from pydrake.systems.primitives import Demultiplexer

from tbz_drake._checks import finite_array, positive_scalar
from tbz_drake.messages import (
    command_positions,
    frame_index,
    utime,
)


class IiwaCommandReader(LeafSystem):
    """The station's side of the command: the commanded positions of the last valid
    ``lcmt_iiwa_command``.

    .. pydrake_system::

        name: IiwaCommandReader
        input_ports:
        - lcmt_iiwa_command
        output_ports:
        - position
        - commands

    Every ``period`` it reads the message; one that commands ``len(q_start)`` finite positions
    becomes ``position``, any other is counted and ignored. Until the first valid command the
    arm holds ``q_start``. ``commands`` is ``[valid, ignored]``. All of it is this system's
    state.
    """

    def __init__(self, *, q_start, period):
        super().__init__()
        q_start = finite_array(q_start, "q_start", (None,))
        self._n = len(q_start)
        self._message = self.DeclareAbstractInputPort("lcmt_iiwa_command",
                                                      AbstractValue.Make(lcmt_iiwa_command()))
        self._q = self.DeclareDiscreteState(q_start)
        self._counts = self.DeclareDiscreteState([-1.0, 0.0, 0.0])  # [last utime, valid, ignored]
        self.DeclareStateOutputPort("position", self._q)
        self.DeclareVectorOutputPort("commands", 2, self._calc_counts,
                                     {self.discrete_state_ticket(self._counts)})
        self.DeclarePeriodicDiscreteUpdateEvent(positive_scalar(period, "period"), 0.0,
                                                self._update)

    def _update(self, context, discrete_state):
        message = self._message.Eval(context)
        last, valid, ignored = context.get_discrete_state(self._counts).get_value()
        if message.utime == last or (message.num_joints == 0 and message.utime == 0):
            return
        q = command_positions(message, self._n)
        if q is None:
            ignored += 1
        else:
            valid += 1
            discrete_state.get_mutable_vector(self._q).SetFromVector(q)
        discrete_state.get_mutable_vector(self._counts).SetFromVector(
            [message.utime, valid, ignored])

    def _calc_counts(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._counts).get_value()[1:])


def add_status_publisher(builder, *, lcm, channel, num_joints, period, state,
                         position_commanded, torque_commanded):
    """The station's ``lcmt_iiwa_status`` on ``channel`` of ``lcm`` every ``period``: Drake's
    ``IiwaStatusSender`` (named ``iiwa_status``) and ``LcmPublisherSystem``, fed the arm's
    measured ``state`` ``[q, v]`` (an output port), the ``position_commanded`` and the
    ``torque_commanded`` (the measured torque reads the commanded one, the external zero)."""
    n = int(num_joints)
    split = builder.AddNamedSystem("iiwa_status_state", Demultiplexer([n, n]))
    builder.Connect(state, split.get_input_port())
    sender = builder.AddNamedSystem("iiwa_status", IiwaStatusSender(n))
    builder.Connect(split.get_output_port(0), sender.get_position_measured_input_port())
    builder.Connect(split.get_output_port(1), sender.get_velocity_estimated_input_port())
    builder.Connect(position_commanded, sender.get_position_commanded_input_port())
    builder.Connect(torque_commanded, sender.get_torque_commanded_input_port())
    publisher = builder.AddNamedSystem("iiwa_status_publisher", LcmPublisherSystem.Make(
        channel, lcmt_iiwa_status, lcm, publish_period=positive_scalar(period, "period"),
        use_cpp_serializer=True))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    return sender


class CameraTrigger(LeafSystem):
    """Triggers a camera device once a frame with the arm's joints, and publishes what it
    delivers.

    .. pydrake_system::

        name: CameraTrigger
        input_ports:
        - arm_state

    Once a frame (``rate_hz``, ``offset``) a publish event hands ``device.frame(index, t, q)``
    the frame's index, its time and the arm's positions (the first ``num_positions`` of
    ``arm_state``) and publishes on ``lcm`` the ``(channel, bytes)`` messages it returns. The
    device (:class:`~tbz_drake.cameras.station_cameras.StationCameras`: a process that renders
    the cameras) is hardware to this system, as a camera on a trigger line is: whatever it
    counts is its own; this system holds nothing that changes.
    """

    def __init__(self, *, device, lcm, num_positions, num_velocities=None, rate_hz, offset=0.0):
        super().__init__()
        self._device, self._lcm = device, lcm
        self._nq = int(num_positions)
        nv = self._nq if num_velocities is None else int(num_velocities)
        self._rate = positive_scalar(rate_hz, "rate_hz")
        self._state = self.DeclareVectorInputPort("arm_state", self._nq + nv)
        self.DeclarePeriodicPublishEvent(1.0 / self._rate, float(offset), self._trigger)

    def _trigger(self, context):
        t = context.get_time()
        q = self._state.Eval(context)[:self._nq]
        for channel, data in self._device.frame(frame_index(utime(t), self._rate), t, q):
            self._lcm.Publish(channel, data)
