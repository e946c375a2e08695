"""The camera-in-hand rendered in a process of its own, one frame behind the loop
(``camera: !Rendered {render: !RenderProcess {}}``, the default; docs/cameras.md): the system's
side. The process itself is :class:`tbz_drake.cameras.render_worker.RenderWorker`."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import positive_scalar


class ProcessRenderedCamera(LeafSystem):
    """The camera-in-hand's image from a render process
    (:class:`~tbz_drake.cameras.render_worker.RenderWorker`), one frame behind.

    .. pydrake_system::

        name: ProcessRenderedCamera
        input_ports:
        - arm_state
        output_ports:
        - color_image
        - frames_rendered

    ``arm_state`` is the arm's ``[q, v]`` (the plant's state output of its model instance;
    ``num_velocities`` of ``v``, by default as many as the positions).
    Each frame (a periodic update at ``rate_hz``) it takes the image of the joint angles it sent
    a frame before, and sends this frame's: the image of frame k shows the scene of frame
    k - 1 (at the first frame, of frame 0, rendered while the loop waits), as
    ``OnboardRenderedCamera(latency_frames=1)`` does in the loop's own process. The joint angles
    in flight and their request are this system's state, so a second simulation starts afresh;
    a request that another simulation already collected is rendered again from those angles.
    """

    def __init__(self, *, process, num_positions, num_velocities=None, width=640, height=480,
                 rate_hz=30.0):
        super().__init__()
        self._process = process
        self._nq = int(num_positions)
        nv = self._nq if num_velocities is None else int(num_velocities)
        period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._state_in = self.DeclareVectorInputPort("arm_state", self._nq + nv)
        self._image = self.DeclareAbstractState(AbstractValue.Make(ImageRgba8U(width, height)))
        self._count = self.DeclareDiscreteState([0.0])
        # [the request in flight (-1: none), its joint angles (nq)]
        self._flight = self.DeclareDiscreteState(np.r_[-1.0, np.zeros(self._nq)])
        self.DeclareStateOutputPort("frames_rendered", self._count)
        self.DeclareStateOutputPort("color_image", self._image)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        # The simulation starts once the process has built its scene.
        self.DeclareInitializationUnrestrictedUpdateEvent(self._start)

    @property
    def process(self):
        """The :class:`~tbz_drake.cameras.render_worker.RenderWorker` it renders with."""
        return self._process

    def _start(self, context, state):
        self._process.wait_ready()

    def _update(self, context, state):
        flight = state.get_mutable_discrete_state(int(self._flight))
        pending, *q_pending = flight.get_value()
        q = self._state_in.Eval(context)[:self._nq]
        if pending >= 0:
            image = self._process.collect(int(pending))
            if image is None:  # collected by another simulation: render those angles again
                image = self._process.collect(self._process.request(q_pending))
        else:  # the first frame: nothing in flight yet
            image = self._process.collect(self._process.request(q))
        held = state.get_mutable_abstract_state(int(self._image)).get_mutable_value()
        held.mutable_data[:] = image
        flight.SetFromVector(np.r_[self._process.request(q), q])
        count = state.get_mutable_discrete_state(int(self._count))
        count.SetFromVector(count.get_value() + 1.0)

