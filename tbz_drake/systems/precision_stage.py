"""The precision stage after the paper's laws (``refine: image``; docs/design.md section 10)."""

from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.refine import PrecisionStage
from tbz_drake.signals import STATUS


class PrecisionStageSystem(LeafSystem):
    """:class:`~tbz_drake.control.refine.PrecisionStage` once a frame: the paper's twist far from
    the goal, the pixel-space image law on all the features near it.

    .. pydrake_system::

        name: PrecisionStageSystem
        input_ports:
        - pixels
        - valid
        - p_star
        - w_tbz
        - v_tbz
        - alpha_1
        - tbz_status
        - G
        - z1_star_hat (only with depth_input)
        - X_WE (only with the measured Jacobian)
        output_ports:
        - w_E
        - v_E
        - stage
        - status

    With more than 4 features it uses the visible ones (``valid``;
    :func:`~tbz_drake.control.visibility.select_visible`), as the estimator does.
    ``w_tbz``, ``v_tbz`` are the rotation and translation controllers' outputs (eqs. 42, 60) of
    the same frame, ``alpha_1``, ``tbz_status`` and ``G`` (the homography, eq. 18, whose third
    row gives the current depths without a second homography; it may be left unconnected) the
    estimator's. ``stage`` is 0
    while the paper's twist is passed through and 1 in the image stage (the index in
    :data:`~tbz_drake.control.refine.STAGES`); it is this system's state, so every simulation
    starts in the paper's stage. ``status`` is ``tbz_status``, or
    ``degenerate`` when the image law has no twist for the frame; the twist is zero unless it is
    ``ok``. Sample and hold at ``rate_hz``, ``offset`` after the laws.

    With ``depth_input=True`` it has the input ``z1_star_hat`` (1), the depth to use in place
    of the constant ``Z1_star_hat`` (docs/design.md section 12). With ``jacobian`` (a
    :class:`~tbz_drake.control.measured_jacobian.MeasuredJacobianParams`) it has the input
    ``X_WE`` (16, the flange's measured pose, row-major) and the image law uses the Jacobian
    measured from the flange's motion (docs/design.md section 18).
    """

    def __init__(self, *, num_markers, A_hat, R_EC_hat, p_EC_hat, layout, Z1_star_hat,
                 params=None, rate_hz=30.0, offset=0.0, depth_input=False, jacobian=None,
                 teach_frames=1):
        super().__init__()
        n = int(num_markers)
        if len(layout) != n:
            raise ValueError(f"layout: {len(layout)} points for {n} markers")
        self._stage = PrecisionStage(A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
                                     layout=layout, Z1_star_hat=Z1_star_hat, params=params,
                                     period=1.0 / positive_scalar(rate_hz, "rate_hz"),
                                     jacobian=jacobian, teach_frames=teach_frames)
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._p_star_in = self.DeclareVectorInputPort("p_star", 2 * n)
        self._w_in = self.DeclareVectorInputPort("w_tbz", 3)
        self._v_in = self.DeclareVectorInputPort("v_tbz", 3)
        self._alpha_in = self.DeclareVectorInputPort("alpha_1", 1)
        self._status_in = self.DeclareVectorInputPort("tbz_status", 1)
        self._G_in = self.DeclareVectorInputPort("G", 9)
        self._depth_in = (self.DeclareVectorInputPort("z1_star_hat", 1) if depth_input
                          else None)
        self._w = self.DeclareDiscreteState(3)
        self._v = self.DeclareDiscreteState(3)
        self._stage_state = self.DeclareDiscreteState(1)
        # The stage, the filter's prediction, the noise estimate and the stall detector
        # (PrecisionStage.frame's memory; docs/design.md sections 10.4, 10.7 and 15).
        self._memory = self.DeclareDiscreteState(self._stage.initial_memory())
        self._pose_in = (self.DeclareVectorInputPort("X_WE", 16) if jacobian is not None
                         else None)
        self._status = self.DeclareDiscreteState([STATUS["waiting_for_desired_image"]])
        for name, index in (("w_E", self._w), ("v_E", self._v), ("stage", self._stage_state),
                            ("status", self._status)):
            self.DeclareStateOutputPort(name, index)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        status = self._status_in.Eval(context)[0]
        memory = context.get_discrete_state(self._memory).get_value()
        if status == STATUS["ok"]:
            w_E, v_E, status, memory = self._stage.frame(
                memory, status, self._pixels_in.Eval(context), self._valid_in.Eval(context),
                self._p_star_in.Eval(context), self._w_in.Eval(context),
                self._v_in.Eval(context), self._alpha_in.Eval(context)[0],
                Z1_star_hat=None if self._depth_in is None else self._depth_in.Eval(context)[0],
                g_row=(self._G_in.Eval(context)[6:9] if self._G_in.HasValue(context)
                       else None),
                X_WE=None if self._pose_in is None else self._pose_in.Eval(context))
        else:
            w_E, v_E, status, memory = self._stage.frame(
                memory, status, None, None, None, None, None, None)
        for index, value in ((self._w, w_E), (self._v, v_E), (self._stage_state, memory[:1]),
                             (self._status, [status]), (self._memory, memory)):
            discrete_state.get_mutable_vector(index).SetFromVector(value)
