"""The LeafSystems on either side of the LCM link to the arm and the cameras
(docs/hardware.md): the controller's status reader, command writer (with its watchdog and
its velocity bound) and image reader; the station's command reader, status publisher and image
publisher. The messages are Drake's (:mod:`tbz_drake.hardware.messages`). The status goes through
Drake's own ``IiwaStatusReceiver``; the other subscribers are Drake's ``LcmSubscriberSystem``
with the Python message types, so their input ports carry Python message objects.
"""

import numpy as np
from drake import lcmt_iiwa_command, lcmt_image_array
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import finite_array, positive_scalar
from tbz_drake.hardware.messages import (
    BadMessage,
    command_message,
    command_positions,
    compress_image,
    dropped,
    frame_index,
    image_from_message,
    image_message,
    rgba_shape,
    status_message,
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

    Every ``period`` it moves the commanded positions toward the first half of
    ``desired_state`` (the integrated joint velocities), each joint by at most ``v_max``
    times ``period``: a command never jumps, whatever its input does. It then publishes them
    (:data:`AFTER_UPDATE` later) as an ``lcmt_iiwa_command`` on ``channel``.

    The watchdog: ``status_utime`` (the status reader's) must change at least every
    ``watchdog_s``. When it has not, the writer holds -- it commands the last measured
    positions (the first half of ``state``) -- and once it has published the hold twice it ends
    the simulation (``EventStatus.ReachedTermination``) with one line naming
    ``status_channel`` and how long it was silent. ``link`` is ``[held (yes/no), silent [s],
    status messages seen]``. All of it is this system's state.
    """

    def __init__(self, *, lcm, channel, status_channel, q_start, v_max, period, watchdog_s):
        super().__init__()
        q_start = finite_array(q_start, "q_start", (None,))
        self._n = n = len(q_start)
        self._lcm, self._channel, self._status_channel = lcm, channel, status_channel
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
        self.DeclarePeriodicPublishEvent(period, AFTER_UPDATE, self._publish)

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

    def _publish(self, context):
        q = context.get_discrete_state(self._q).get_value()
        self._lcm.Publish(self._channel, command_message(context.get_time(), q).encode())

    def _calc_link(self, context, output):
        last, seen_at, held, _, count = context.get_discrete_state(self._link).get_value()
        output.SetFromVector([held, context.get_time() - seen_at, count])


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


class IiwaStatusPublisher(LeafSystem):
    """The station's ``lcmt_iiwa_status``, every ``period``, on ``channel``: the arm's measured
    ``[q, v]`` (input ``state``) and the commanded positions (input ``position_commanded``).

    .. pydrake_system::

        name: IiwaStatusPublisher
        input_ports:
        - state
        - position_commanded
    """

    def __init__(self, *, lcm, channel, num_joints, period):
        super().__init__()
        self._lcm, self._channel, self._n = lcm, channel, int(num_joints)
        self._state = self.DeclareVectorInputPort("state", 2 * self._n)
        self._commanded = self.DeclareVectorInputPort("position_commanded", self._n)
        self.DeclarePeriodicPublishEvent(positive_scalar(period, "period"), 0.0, self._publish)

    def _publish(self, context):
        x = self._state.Eval(context)
        message = status_message(context.get_time(), x[:self._n], x[self._n:],
                                 self._commanded.Eval(context))
        self._lcm.Publish(self._channel, message.encode())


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
    and decides whether this frame is dropped (:func:`~tbz_drake.hardware.messages.dropped`:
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
