"""The teach step: hold one camera's features, averaged over a few frames, as the desired
image."""

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.signals import YES, is_yes, yes_flags


class DesiredImageRecorder(LeafSystem):
    """Records the desired pixels ``p*`` once: the mean of the first ``frames`` frames at or
    after ``record_time`` where every marker is valid, and holds them.

    .. pydrake_system::

        name: DesiredImageRecorder
        input_ports:
        - pixels
        - valid
        - vanishing_points (only with num_directions > 0)
        - frame_time (only with frame_time)
        output_ports:
        - p_star
        - recorded
        - p_star_spread
        - q_star (only with num_directions > 0)

    In teach by zooming the input is the fixed camera, and ``record_time`` the end of its zoom.
    In teach by showing it is the on-board camera at the teach pose. The teaching camera is
    still while it records, so averaging ``frames`` frames divides the pixel noise of the
    desired image by about ``sqrt(frames)``. ``recorded`` is yes once the image is held;
    ``p_star_spread`` (2N) is then the standard deviation of each coordinate over the frames
    averaged [px] (0 for one frame). With ``num_directions`` the vanishing points are averaged
    and held too (``q_star``). The sums are this system's state.

    With ``frame_time`` an input of that name gives the time each frame was taken [s] (images
    that arrive over a link carry the sender's clock): a frame counts from ``record_time`` by
    that time, not by the recorder's own.
    """

    def __init__(self, *, num_markers, record_time=0.0, rate_hz=30.0, offset=0.0,
                 num_directions=0, frames=1, frame_time=False):
        super().__init__()
        n = int(num_markers)
        self._record_time = float(record_time)
        self._frames = int(frames)
        if self._frames < 1:
            raise ValueError(f"frames: must be at least 1, got {frames}")
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._frame_time = (self.DeclareVectorInputPort("frame_time", 1) if frame_time
                            else None)
        self._p_star = self.DeclareDiscreteState(2 * n)
        self._recorded = self.DeclareDiscreteState(1)
        self._spread = self.DeclareDiscreteState(2 * n)
        m = 3 * int(num_directions)
        # The frames so far: [count, sum of pixels (2N), sum of squares (2N), sum of q (3M)].
        self._sums = self.DeclareDiscreteState(1 + 4 * n + m)
        self.DeclareStateOutputPort("p_star", self._p_star)
        self.DeclareStateOutputPort("recorded", self._recorded)
        self.DeclareStateOutputPort("p_star_spread", self._spread)
        self._q_in = None
        if num_directions:
            self._q_in = self.DeclareVectorInputPort("vanishing_points", m)
            self._q_star = self.DeclareDiscreteState(m)
            self.DeclareStateOutputPort("q_star", self._q_star)
        self._n, self._m = n, m
        # Give an offset after the camera's update, so that frame is already in the input.
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        if is_yes(context.get_discrete_state(self._recorded).get_value()[0]):
            return EventStatus.DidNothing()  # the image is held: its state stays as it is
        taken = (context.get_time() if self._frame_time is None
                 else self._frame_time.Eval(context)[0])
        if taken + 1e-9 < self._record_time:
            return EventStatus.DidNothing()
        if not np.all(yes_flags(self._valid_in.Eval(context))):
            return EventStatus.DidNothing()
        pixels = self._pixels_in.Eval(context)
        q = self._q_in.Eval(context) if self._q_in is not None else np.zeros(0)
        n2 = 2 * self._n
        sums = context.get_discrete_state(self._sums).get_value().copy()
        sums[0] += 1.0
        sums[1:1 + n2] += pixels
        sums[1 + n2:1 + 2 * n2] += pixels * pixels
        sums[1 + 2 * n2:] += q
        discrete_state.get_mutable_vector(self._sums).SetFromVector(sums)
        count = int(sums[0])
        if count < self._frames:
            return EventStatus.Succeeded()
        mean = sums[1:1 + n2] / count
        spread = np.sqrt(np.maximum(sums[1 + n2:1 + 2 * n2] / count - mean * mean, 0.0))
        discrete_state.get_mutable_vector(self._p_star).SetFromVector(mean)
        discrete_state.get_mutable_vector(self._spread).SetFromVector(
            spread if count > 1 else np.zeros(n2))
        discrete_state.get_mutable_vector(self._recorded).SetFromVector([YES])
        if self._q_in is not None:
            discrete_state.get_mutable_vector(self._q_star).SetFromVector(
                sums[1 + 2 * n2:] / count)
        return EventStatus.Succeeded()
