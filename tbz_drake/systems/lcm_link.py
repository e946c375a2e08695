"""The LeafSystems of the controller's end of the LCM link to the arm and the cameras
(docs/hardware.md): the status reader, the command writer (its watchdog and its velocity bound;
Drake's ``IiwaCommandSender`` and ``LcmPublisherSystem`` send what it commands,
:func:`add_command_writer`) and the image reader; and :class:`LcmDrain`, which both ends use. The
station's end is :mod:`tbz_drake.systems.lcm_station`. The messages are Drake's
(:mod:`tbz_drake.messages`). The status goes through Drake's own ``IiwaStatusReceiver``; the
image subscribers are Drake's ``LcmSubscriberSystem`` with the Python message types, so their
input ports carry Python message objects.
"""

import numpy as np
from drake import lcmt_iiwa_command, lcmt_image_array
from pydrake.common.value import AbstractValue
from pydrake.manipulation import IiwaCommandSender, IiwaControlMode
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.lcm import LcmPublisherSystem
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import finite_array, positive_scalar
from tbz_drake.messages import (
    BadMessage,
    frame_index,
    image_from_message,
    rgba_shape,
    utime,
)
from tbz_drake.signals import NO, YES, is_yes

#: [s] a publisher sends what its update at the same period computed this long after it: Drake
#: handles the publish events of an instant at the end of the step that reaches it, before
#: that instant's updates, so a publish at the update's own time would send the previous one.
AFTER_UPDATE = 1e-6


class LcmDrain(LeafSystem):
    """Hands every message waiting on the bus ``lcm`` to its subscribers, every ``period``.

    .. pydrake_system::

        name: LcmDrain

    ``DrakeLcm.HandleSubscriptions`` handles one message a call, and a process on the bus
    receives its own messages too: handled once a simulator step, as ``LcmInterfaceSystem``
    does, the status, the commands and the images arrive faster than they are handled, and the
    newest status waits behind the rest. This system handles them all each time (at most
    ``limit``), so no message waits longer than ``period``. Drake's subscriber systems
    built on the same ``lcm`` then take them at the next step.
    """

    def __init__(self, lcm, period, limit=10000):
        super().__init__()
        self._lcm, self._limit = lcm, int(limit)
        self.DeclarePeriodicPublishEvent(positive_scalar(period, "period"), 0.0, self._drain)
        self.DeclareInitializationPublishEvent(self._drain)

    def _drain(self, context):
        for _ in range(self._limit):
            if self._lcm.HandleSubscriptions(0) <= 0:
                break


class IiwaStatusReader(LeafSystem):
    """The measured joints, from Drake's ``IiwaStatusReceiver``, with the start until the
    first status.

    .. pydrake_system::

        name: IiwaStatusReader
        input_ports:
        - position_measured
        - velocity_estimated
        - time_measured
        output_ports:
        - state
        - utime

    ``state`` is ``[q, v]`` (measured positions, estimated velocities). ``IiwaStatusReceiver``
    reads all zeros until a message arrives, so while ``position_measured`` is all zeros this
    system reads ``[q_start, 0]`` instead (no iiwa pose the start check accepts has every
    joint at exactly zero). ``utime`` is the status's time [us], -1 before the first. The
    message itself stays in C++: a Python message would be deep-copied at every update of its
    subscriber, 200 times a second.
    """

    def __init__(self, q_start):
        super().__init__()
        self._q_start = finite_array(q_start, "q_start", (None,))
        self._n = n = len(self._q_start)
        self._q = self.DeclareVectorInputPort("position_measured", n)
        self._v = self.DeclareVectorInputPort("velocity_estimated", n)
        self._t = self.DeclareVectorInputPort("time_measured", 1)
        self.DeclareVectorOutputPort("state", 2 * n, self._calc_state)
        self.DeclareVectorOutputPort("utime", 1, self._calc_utime)

    def _received(self, context):
        q = self._q.Eval(context)
        return q if np.any(q != 0.0) else None

    def _calc_state(self, context, output):
        q = self._received(context)
        if q is None:
            output.SetFromVector(np.r_[self._q_start, np.zeros(self._n)])
        else:
            output.SetFromVector(np.r_[q, self._v.Eval(context)])

    def _calc_utime(self, context, output):
        received = self._received(context) is not None
        output.SetFromVector([utime(self._t.Eval(context)[0]) if received else -1.0])


class IiwaCommandWriter(LeafSystem):
    """Joint-position commands for the driver (its position mode), bounded, with a watchdog.

    .. pydrake_system::

        name: IiwaCommandWriter
        input_ports:
        - desired_state
        - state
        - status_utime
        output_ports:
        - q_commanded
        - link

    Every ``period`` it moves the commanded positions ``q_commanded`` toward the first half of
    ``desired_state`` (the integrated joint velocities), each joint by at most ``v_max``
    times ``period``: a command never jumps, whatever its input does. Drake's
    ``IiwaCommandSender`` and ``LcmPublisherSystem`` send them :data:`AFTER_UPDATE` later
    (:func:`add_command_writer`); Drake's driver parts have no bound and no watchdog.

    The watchdog: ``status_utime`` (the status reader's) must change at least every
    ``watchdog_s``. When it has not, the writer holds -- it commands the last measured
    positions (the first half of ``state``) -- and once it has published the hold twice it ends
    the simulation (``EventStatus.ReachedTermination``) with one line naming
    ``status_channel`` and how long it was silent. ``link`` is ``[held (yes/no), silent [s],
    status messages seen]``. All of it is this system's state.
    """

    def __init__(self, *, status_channel, q_start, v_max, period, watchdog_s):
        super().__init__()
        q_start = finite_array(q_start, "q_start", (None,))
        self._n = n = len(q_start)
        self._status_channel = status_channel
        self._step = finite_array(v_max, "v_max", (n,)) * positive_scalar(period, "period")
        self._watchdog = positive_scalar(watchdog_s, "watchdog_s")
        self._desired = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self._utime = self.DeclareVectorInputPort("status_utime", 1)
        self._q = self.DeclareDiscreteState(q_start)
        # [last status utime, time it was first seen, held, hold commands sent, statuses seen]
        self._link = self.DeclareDiscreteState([-1.0, 0.0, NO, 0.0, 0.0])
        self.DeclareStateOutputPort("q_commanded", self._q)
        self.DeclareVectorOutputPort("link", 3, self._calc_link,
                                     {self.discrete_state_ticket(self._link),
                                      self.time_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def _update(self, context, discrete_state):
        t = context.get_time()
        last, seen_at, held, holds, count = context.get_discrete_state(self._link).get_value()
        stamp = self._utime.Eval(context)[0]
        if stamp >= 0 and stamp != last:
            last, seen_at, count = stamp, t, count + 1
        silent = t - seen_at
        if is_yes(held) or silent >= self._watchdog:
            if holds >= 2:
                return EventStatus.ReachedTermination(
                    self, f"no {self._status_channel} for {silent:.2f} s (watchdog "
                          f"{self._watchdog:g} s): holding the last measured joints")
            held, holds = YES, holds + 1
            target = self._state.Eval(context)[:self._n]
        else:
            target = self._desired.Eval(context)[:self._n]
        q = context.get_discrete_state(self._q).get_value()
        q = q + np.clip(target - q, -self._step, self._step)
        discrete_state.get_mutable_vector(self._q).SetFromVector(q)
        discrete_state.get_mutable_vector(self._link).SetFromVector(
            [last, seen_at, held, holds, count])
        return EventStatus.Succeeded()

    def _calc_link(self, context, output):
        _last, seen_at, held, _, count = context.get_discrete_state(self._link).get_value()
        output.SetFromVector([held, context.get_time() - seen_at, count])


def add_command_writer(builder, *, lcm, channel, status_channel, q_start, v_max, period,
                       watchdog_s):
    """An :class:`IiwaCommandWriter` (named ``iiwa_command``) whose ``q_commanded`` Drake's
    ``IiwaCommandSender`` (position mode) turns into an ``lcmt_iiwa_command`` and
    ``LcmPublisherSystem`` sends on ``channel`` of ``lcm`` every ``period``,
    :data:`AFTER_UPDATE` after the writer's update. Returns the writer."""
    writer = builder.AddNamedSystem("iiwa_command", IiwaCommandWriter(
        status_channel=status_channel, q_start=q_start, v_max=v_max, period=period,
        watchdog_s=watchdog_s))
    sender = builder.AddNamedSystem("iiwa_command_sender", IiwaCommandSender(
        len(q_start), IiwaControlMode.kPositionOnly))
    publisher = builder.AddNamedSystem("iiwa_command_publisher", LcmPublisherSystem.Make(
        channel, lcmt_iiwa_command, lcm, publish_period=period, publish_offset=AFTER_UPDATE,
        use_cpp_serializer=True))
    builder.Connect(writer.GetOutputPort("q_commanded"), sender.get_position_input_port())
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    return writer


class LcmImageReader(LeafSystem):
    """A camera's image from its ``lcmt_image_array`` channel, and a count of its frames.

    .. pydrake_system::

        name: LcmImageReader
        input_ports:
        - lcmt_image_array
        output_ports:
        - color_image
        - frames
        - frame_time

    ``color_image`` is the message's RGBA image (``width`` x ``height``), decoded when it is
    asked for, once per new message; before the first, or for a message that is not such an
    image, it is blank (every feature then reads missing). Once a frame (``rate_hz``,
    ``offset``) it looks at the message's time: a new frame adds one to the received count (or
    to the bad count when its header is not a ``width`` x ``height`` RGBA image), and the
    frames skipped since the last (their index from the time at ``rate_hz``) to the missed
    count. The count reads the header only, so a camera whose image nothing asks for any more
    (the teacher's, once the desired image is held) costs no decompression. ``frames`` is
    ``[received, missed, bad]``, this system's state. ``frame_time`` is the time the image was
    taken [s], by the sender's clock (the message's ``utime``; -1 before the first).
    """

    def __init__(self, *, width, height, rate_hz, offset=0.0):
        super().__init__()
        self._width, self._height = int(width), int(height)
        self._rate = positive_scalar(rate_hz, "rate_hz")
        self._message = self.DeclareAbstractInputPort("lcmt_image_array",
                                                      AbstractValue.Make(lcmt_image_array()))
        self.DeclareAbstractOutputPort(
            "color_image", lambda: AbstractValue.Make(ImageRgba8U(self._width, self._height)),
            self._calc_image, {self._message.ticket()})
        # [last frame index, received, missed, bad]
        self._frames = self.DeclareDiscreteState([-1.0, 0.0, 0.0, 0.0])
        self.DeclareVectorOutputPort("frames", 3, self._calc_frames,
                                     {self.discrete_state_ticket(self._frames)})
        self.DeclareVectorOutputPort("frame_time", 1, self._calc_time, {self._message.ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / self._rate, float(offset), self._update)

    def _calc_time(self, context, output):
        message = self._message.Eval(context)
        output.SetFromVector([message.header.utime * 1e-6 if message.num_images else -1.0])

    def _decode(self, message):
        """The image, or None (no message yet, or not a ``width`` x ``height`` RGBA image)."""
        if message.num_images == 0:
            return None
        try:
            image = image_from_message(message)
        except BadMessage:
            return None
        return image if image.shape[:2] == (self._height, self._width) else None

    def _calc_image(self, context, output):
        image = self._decode(self._message.Eval(context))
        data = output.get_mutable_value().mutable_data
        if image is None:
            data[:] = 0
        else:
            data[:] = image

    def _update(self, context, discrete_state):
        message = self._message.Eval(context)
        last, received, missed, bad = context.get_discrete_state(self._frames).get_value()
        if message.num_images == 0:
            return
        index = frame_index(message.header.utime, self._rate)
        if index == last:
            return
        if rgba_shape(message) != (self._height, self._width):  # the header alone: cheap
            bad += 1
        else:
            received += 1
        if last >= 0:
            missed += max(index - last - 1, 0)
        discrete_state.get_mutable_vector(self._frames).SetFromVector(
            [index, received, missed, bad])

    def _calc_frames(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._frames).get_value()[1:])


