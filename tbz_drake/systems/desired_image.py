"""The teach step: hold one camera's features as the desired image."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.signals import YES, is_yes, yes_flags


class DesiredImageRecorder(LeafSystem):
    """Records the desired pixels ``p*`` once, at the first frame at or after ``record_time``
    where every marker is valid, and holds them.

    .. pydrake_system::

        name: DesiredImageRecorder
        input_ports:
        - pixels
        - valid
        - vanishing_points (only with num_directions > 0)
        output_ports:
        - p_star
        - recorded
        - q_star (only with num_directions > 0)

    In teach by zooming the input is the fixed camera, and ``record_time`` the end of its zoom.
    In teach by showing it is the on-board camera at the teach pose. ``recorded`` is yes once the
    image is held. With ``num_directions`` the vanishing points of that frame are held too.
    """

    def __init__(self, *, num_markers, record_time=0.0, rate_hz=30.0, offset=0.0,
                 num_directions=0):
        super().__init__()
        n = int(num_markers)
        self._record_time = float(record_time)
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._p_star = self.DeclareDiscreteState(2 * n)
        self._recorded = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("p_star", self._p_star)
        self.DeclareStateOutputPort("recorded", self._recorded)
        self._q_in = None
        if num_directions:
            self._q_in = self.DeclareVectorInputPort("vanishing_points", 3 * num_directions)
            self._q_star = self.DeclareDiscreteState(3 * num_directions)
            self.DeclareStateOutputPort("q_star", self._q_star)
        # Give an offset after the camera's update, so that frame is already in the input.
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        if is_yes(context.get_discrete_state(self._recorded).get_value()[0]):
            return
        if context.get_time() + 1e-9 < self._record_time:
            return
        valid = self._valid_in.Eval(context)
        if np.all(yes_flags(valid)):
            discrete_state.get_mutable_vector(self._p_star).SetFromVector(
                self._pixels_in.Eval(context))
            discrete_state.get_mutable_vector(self._recorded).SetFromVector([YES])
            if self._q_in is not None:
                discrete_state.get_mutable_vector(self._q_star).SetFromVector(
                    self._q_in.Eval(context))
