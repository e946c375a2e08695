"""The whole ``!Tbz`` controller as one system (``structure: !Fused``; docs/design.md
section 17)."""

from pydrake.systems.framework import EventStatus, LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.estimator import check_directions
from tbz_drake.control.fused import OUTPUTS, FusedTick
from tbz_drake.signals import is_yes


class FusedTbzController(LeafSystem):
    """:meth:`~tbz_drake.control.fused.FusedTick.step` once a frame: the estimator, the
    adaptive depth, the rotation and translation laws (eqs. 42, 60) and the precision stage in
    one update, with the same math as the chain of systems
    (:class:`~tbz_drake.systems.HomographyEstimator` ...
    :class:`~tbz_drake.systems.PrecisionStageSystem`).

    .. pydrake_system::

        name: FusedTbzController
        input_ports:
        - pixels
        - valid
        - p_star
        - recorded
        - vanishing_points (only with num_directions > 0)
        - q_star (only with num_directions > 0)
        - X_WE (only with the adaptive depth or the measured Jacobian)
        - frame_time (only with over_link)
        output_ports:
        - tick

    ``tick`` is the whole state: first the outputs of
    :data:`~tbz_drake.control.fused.OUTPUTS` (``w_E``, ``v_E``, ``e_w``, ``e_v``, ``status``,
    ``features_in_use``, ``stage``, ``z1_star_hat``, ``caution``), then the memory (the held
    normal, the precision stage's filter and stall detector, the depth estimate). A
    Demultiplexer splits it in C++ (:meth:`tbz_drake.controllers.tbz.Tbz.build`), so one
    Python call a frame does the whole controller. ``fused_tick_kwargs`` go to
    :class:`~tbz_drake.control.fused.FusedTick`.

    ``frame_time`` (with ``over_link``: the images come over a link that may drop frames): when it
    has not changed since the last update, the camera has no new frame: the controller's
    outputs, its twist among them, are held, as a loop at the camera's own rate would hold
    them, and its memory (the measured Jacobian's sums) sees each frame once; only a probe's
    motion is not held (:meth:`~tbz_drake.control.fused.FusedTick.hold`). Over such a link the
    precision stage does without its measured Jacobian, as ``!ModelJacobian`` does: a frame that
    comes late cannot be paired with the flange's pose when it was taken, and frames that come
    at uneven times read as noise to its estimate (rendered images reject the measurement
    anyway, docs/design.md section 18). Without ``over_link``, every update is a frame.
    """

    def __init__(self, *, rate_hz=30.0, offset=0.0, num_directions=0, over_link=False,
                 **fused_tick_kwargs):
        super().__init__()
        rate = positive_scalar(rate_hz, "rate_hz")
        self.tick = FusedTick(rate_hz=rate, **fused_tick_kwargs)
        check_directions(self.tick.estimator.rotation, num_directions)
        n = self.tick.num_markers
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._p_star_in = self.DeclareVectorInputPort("p_star", 2 * n)
        self._recorded_in = self.DeclareVectorInputPort("recorded", 1)
        self._q_in = self._q_star_in = self._pose_in = None
        if num_directions:
            self._q_in = self.DeclareVectorInputPort("vanishing_points", 3 * num_directions)
            self._q_star_in = self.DeclareVectorInputPort("q_star", 3 * num_directions)
        if self.tick.needs_pose:
            self._pose_in = self.DeclareVectorInputPort("X_WE", 16)
        self._frame_time_in = None
        if over_link:
            self._frame_time_in = self.DeclareVectorInputPort("frame_time", 1)
        self._state = self.DeclareDiscreteState(self.tick.initial_state())
        self._last_frame = self.DeclareDiscreteState([-1.0])  # the frame_time acted on
        self.DeclareStateOutputPort("tick", self._state)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / rate, offset, self._update)

    @staticmethod
    def output_sizes(state_size):
        """The Demultiplexer's sizes for the ``tick`` port: :data:`OUTPUTS`, then the
        memory."""
        sizes = [size for _, size in OUTPUTS]
        return [*sizes, state_size - sum(sizes)]

    def _update(self, context, discrete_state):
        over_link = self._frame_time_in is not None
        if over_link:
            frame_time = self._frame_time_in.Eval(context)[0]
            if frame_time == context.get_discrete_state(self._last_frame).get_value()[0]:
                state = context.get_discrete_state(self._state).get_value()
                discrete_state.get_mutable_vector(self._state).SetFromVector(
                    self.tick.hold(state))  # no new frame: hold (a probe's motion stops)
                return EventStatus.Succeeded()
            discrete_state.get_mutable_vector(self._last_frame).SetFromVector([frame_time])
        recorded = self._recorded_in.Eval(context)[0]
        state = context.get_discrete_state(self._state).get_value()
        pixels = valid = p_star = q = q_star = X_WE = None
        if is_yes(recorded):
            pixels = self._pixels_in.Eval(context)
            valid = self._valid_in.Eval(context)
            p_star = self._p_star_in.Eval(context)
            if self._q_in is not None:
                q, q_star = self._q_in.Eval(context), self._q_star_in.Eval(context)
        if self._pose_in is not None:
            X_WE = self._pose_in.Eval(context)
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            self.tick.step(state, pixels, valid, p_star, recorded, q, q_star, X_WE,
                           measure=not over_link))
        return EventStatus.Succeeded()
