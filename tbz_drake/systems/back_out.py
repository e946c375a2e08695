"""The controller's twist, or, after a feature has left the image, its recent path played back
(:mod:`tbz_drake.control.back_out`)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from tbz_drake._checks import positive_scalar
from tbz_drake.control import back_out
from tbz_drake.signals import STATUS


class BackingOut(LeafSystem):
    """Between a controller and the arm: passes the controller's twist through and, when the
    controller reports ``features_lost`` because a feature left the image (its last seen
    pixel within ``border`` [px] of the ``width`` x ``height`` image's edge; the on-board
    camera's ``pixels`` and ``valid``), leads the flange back through its measured poses
    ``X_WE`` of the last ``frames`` frames, newest first, ``speed`` poses a frame, until every
    feature is seen again (at most ``max_recoveries`` times a run). A feature hidden further
    inside the image leaves the arm at rest, as before.

    .. pydrake_system::

        name: BackingOut
        input_ports:
        - w_E
        - v_E
        - status
        - pixels
        - valid
        - X_WE
        output_ports:
        - w_E
        - v_E
        - backing_out

    ``backing_out`` is 1 in the frames that play the path back. The update runs once a frame
    at ``offset``, after the controller's own (it reads the twist and the status of the same
    frame); the outputs pass the controller's twist through unchanged while nothing is played
    back, so a run that never loses a feature is the same to the bit.
    """

    def __init__(self, *, frames, max_recoveries, num_markers, width, height, border=30.0,
                 speed=0.5, rate_hz=30.0, offset=0.0):
        super().__init__()
        self._max = int(max_recoveries)
        self._size = (float(width), float(height), float(border))
        self._speed = float(speed)
        self._period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        n = int(num_markers)
        self._w_in = self.DeclareVectorInputPort("w_E", 3)
        self._v_in = self.DeclareVectorInputPort("v_E", 3)
        self._status_in = self.DeclareVectorInputPort("status", 1)
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._X_WE_in = self.DeclareVectorInputPort("X_WE", 16)
        self._memory = self.DeclareDiscreteState(back_out.initial_memory(int(frames)))
        # The last frame's pixels and flags, to tell a feature that left through the edge.
        self._last = self.DeclareDiscreteState(3 * n)
        self._n = n
        # The twist to send, [w_E, v_E], once for both outputs.
        self._twist = self.DeclareCacheEntry(
            "twist", ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(6)),
                                   calc=self._calc_twist),
            {self.xd_ticket(), self._w_in.ticket(), self._v_in.ticket(),
             self._X_WE_in.ticket()})
        self.DeclareVectorOutputPort("w_E", 3, lambda context, output: output.SetFromVector(
            self._twist.Eval(context)[:3]), {self._twist.ticket()})
        self.DeclareVectorOutputPort("v_E", 3, lambda context, output: output.SetFromVector(
            self._twist.Eval(context)[3:]), {self._twist.ticket()})
        self.DeclareVectorOutputPort("backing_out", 1, self._calc_flag,
                                     {self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, offset, self._update)

    def _memory_of(self, context):
        return context.get_discrete_state(self._memory).get_value()

    def _calc_twist(self, context, value):
        memory = self._memory_of(context)
        if back_out.is_backing(memory):
            value.set_value(back_out.command(
                memory, None, self._X_WE_in.Eval(context).reshape(4, 4), self._period,
                self._speed))
        else:  # the controller's twist, to the bit
            value.set_value(np.concatenate([self._w_in.Eval(context),
                                            self._v_in.Eval(context)]))

    def _calc_flag(self, context, output):
        output.SetAtIndex(0, float(back_out.is_backing(self._memory_of(context))))

    def _update(self, context, discrete_state):
        status = float(self._status_in.Eval(context)[0])
        pixels, valid = self._pixels_in.Eval(context), self._valid_in.Eval(context)
        last = context.get_discrete_state(self._last).get_value()
        memory = self._memory_of(context)
        left = False
        if status == STATUS["features_lost"] and not back_out.is_backing(memory):
            width, height, border = self._size
            left = back_out.left_the_image(last[:2 * self._n].reshape(-1, 2),
                                           last[2 * self._n:], valid, width, height, border)
        memory = back_out.step(memory, self._X_WE_in.Eval(context).reshape(4, 4), status,
                               self._max, left, self._speed)
        discrete_state.get_mutable_vector(self._memory).SetFromVector(memory)
        discrete_state.get_mutable_vector(self._last).SetFromVector(
            np.concatenate([pixels, valid]))
