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
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import finite_array, positive_scalar
from tbz_drake.messages import (
    command_positions,
    compress_image,
    dropped,
    frame_index,
    image_message,
    utime,
)
from tbz_drake.systems.lcm_link import AFTER_UPDATE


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


class LcmImagePublisher(LeafSystem):
    """A camera's image on its ``lcmt_image_array`` channel, once a frame, dropping a given
    fraction of the frames.

    .. pydrake_system::

        name: LcmImagePublisher
        input_ports:
        - color_image
        - frames_rendered
        output_ports:
        - frames

    Once a frame (``rate_hz``, ``offset``) an update compresses the image when
    ``frames_rendered`` (the camera's count) has changed -- a held image is compressed once --
    and decides whether this frame is dropped (:func:`~tbz_drake.messages.dropped`:
    ``drop_fraction`` of the frames, the same ones for the same ``seed``). A publish event
    :data:`AFTER_UPDATE` later sends the frame unless it is dropped, stamped with that time.
    ``frames`` is ``[published, dropped]``. All of it is this system's state.
    """

    def __init__(self, *, lcm, channel, frame_name, rate_hz, offset=0.0, drop_fraction=0.0,
                 seed=0):
        super().__init__()
        self._lcm, self._channel, self._frame_name = lcm, channel, frame_name
        self._rate = positive_scalar(rate_hz, "rate_hz")
        if not 0.0 <= drop_fraction < 1.0:
            raise ValueError(f"drop_fraction: must be from 0 to below 1, got {drop_fraction:g}")
        self._drop, self._seed = float(drop_fraction), int(seed)
        self._image = self.DeclareAbstractInputPort("color_image",
                                                    AbstractValue.Make(ImageRgba8U()))
        self._rendered = self.DeclareVectorInputPort("frames_rendered", 1)
        # {"rendered": the count compressed, "data": (width, height, bytes), "send": bool}
        self._held = self.DeclareAbstractState(AbstractValue.Make(
            {"rendered": -1.0, "data": None, "send": False}))
        self._counts = self.DeclareDiscreteState([0.0, 0.0])
        self.DeclareVectorOutputPort("frames", 2, self._calc_counts,
                                     {self.discrete_state_ticket(self._counts)})
        period = 1.0 / self._rate
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, float(offset), self._update)
        self.DeclarePeriodicPublishEvent(period, float(offset) + AFTER_UPDATE, self._publish)

    def _update(self, context, state):
        held = dict(context.get_abstract_state(int(self._held)).get_value())
        rendered = float(self._rendered.Eval(context)[0])
        if rendered != held["rendered"]:
            held["data"] = compress_image(self._image.Eval(context).data)
            held["rendered"] = rendered
        published, lost = context.get_discrete_state(self._counts).get_value()
        index = frame_index(utime(context.get_time()), self._rate)
        held["send"] = held["data"] is not None and not dropped(index, self._drop, self._seed)
        if held["send"]:
            published += 1
        elif held["data"] is not None:
            lost += 1
        state.get_mutable_abstract_state(int(self._held)).set_value(held)
        state.get_mutable_discrete_state(int(self._counts)).SetFromVector([published, lost])

    def _publish(self, context):
        held = context.get_abstract_state(int(self._held)).get_value()
        if held["send"]:
            message = image_message(context.get_time(), held["data"], self._frame_name)
            self._lcm.Publish(self._channel, message.encode())

    def _calc_counts(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._counts).get_value())
