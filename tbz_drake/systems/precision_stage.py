"""The precision stage after the paper's laws (``refine: image``; docs/design.md section 10)."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.control.refine import NO_PROGRESS, STAGES, PrecisionStage
from tbz_drake.control.visibility import select_visible
from tbz_drake.signals import STATUS, YES, is_yes, yes_flags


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
        output_ports:
        - w_E
        - v_E
        - stage
        - status

    With more than 4 features it uses the visible ones (``valid``;
    :func:`~tbz_drake.control.visibility.select_visible`), as the estimator does.
    ``w_tbz``, ``v_tbz`` are the rotation and translation controllers' outputs (eqs. 42, 60) of
    the same frame, ``alpha_1`` and ``tbz_status`` the estimator's. ``stage`` is 0 while the
    paper's twist is passed through and 1 in the image stage (the index in
    :data:`~tbz_drake.control.refine.STAGES`); it is this system's state, so every simulation
    starts in the paper's stage. ``status`` is ``tbz_status``, or
    ``degenerate`` when the image law has no twist for the frame; the twist is zero unless it is
    ``ok``. Sample and hold at ``rate_hz``, ``offset`` after the laws.

    With ``depth_input=True`` it has the input ``z1_star_hat`` (1), the depth to use in place
    of the constant ``Z1_star_hat`` (docs/design.md section 12).
    """

    def __init__(self, *, num_markers, A_hat, R_EC_hat, p_EC_hat, layout, Z1_star_hat,
                 params=None, rate_hz=30.0, offset=0.0, depth_input=False):
        super().__init__()
        n = int(num_markers)
        if len(layout) != n:
            raise ValueError(f"layout: {len(layout)} points for {n} markers")
        self._stage = PrecisionStage(A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
                                     layout=layout, Z1_star_hat=Z1_star_hat, params=params,
                                     period=1.0 / positive_scalar(rate_hz, "rate_hz"))
        self._pixels_in = self.DeclareVectorInputPort("pixels", 2 * n)
        self._valid_in = self.DeclareVectorInputPort("valid", n)
        self._p_star_in = self.DeclareVectorInputPort("p_star", 2 * n)
        self._w_in = self.DeclareVectorInputPort("w_tbz", 3)
        self._v_in = self.DeclareVectorInputPort("v_tbz", 3)
        self._alpha_in = self.DeclareVectorInputPort("alpha_1", 1)
        self._status_in = self.DeclareVectorInputPort("tbz_status", 1)
        self._depth_in = (self.DeclareVectorInputPort("z1_star_hat", 1) if depth_input
                          else None)
        self._w = self.DeclareDiscreteState(3)
        self._v = self.DeclareDiscreteState(3)
        self._stage_state = self.DeclareDiscreteState(1)
        # The filter's prediction of the next frame's image error (2N), and YES when it holds
        # one (every feature visible in the image stage).
        self._prediction = self.DeclareDiscreteState(2 * n + 1)
        # The noise estimate [px^2], the last predicted step's mean square [px^2], and how many
        # frames the image stage has run.
        self._noise_var = self.DeclareDiscreteState(3)
        # The stall detector's (least error, frames since it fell, release error): the tick's
        # progress (docs/design.md sections 10.4 and 15).
        self._progress = self.DeclareDiscreteState(np.asarray(NO_PROGRESS, float))
        self._status = self.DeclareDiscreteState([STATUS["waiting_for_desired_image"]])
        for name, index in (("w_E", self._w), ("v_E", self._v), ("stage", self._stage_state),
                            ("status", self._status)):
            self.DeclareStateOutputPort(name, index)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / positive_scalar(rate_hz, "rate_hz"),
                                                offset, self._update)

    def _update(self, context, discrete_state):
        status = self._status_in.Eval(context)[0]
        w_E = v_E = np.zeros(3)
        stage = STAGES[int(context.get_discrete_state(self._stage_state).get_value()[0])]
        held = context.get_discrete_state(self._prediction).get_value()
        prediction, ahead = None, None
        noise_var, step_ms, frames = context.get_discrete_state(self._noise_var).get_value()
        least, since, release = context.get_discrete_state(self._progress).get_value()
        progress = (least, int(since), release)
        if status == STATUS["ok"]:
            p = self._pixels_in.Eval(context).reshape(-1, 2)
            p_star = self._p_star_in.Eval(context).reshape(-1, 2)
            rows = None
            valid = self._valid_in.Eval(context)
            if not np.all(yes_flags(valid)):
                # The estimator ran (status ok), so at least 4 are visible and they fix a
                # homography: the same selection succeeds here.
                rows, p, p_star = select_visible(p, p_star, valid)
            elif is_yes(held[-1]):
                prediction = held[:-1].reshape(-1, 2)
            w_E, v_E, tick = self._stage.step(
                p, p_star, self._w_in.Eval(context), self._v_in.Eval(context),
                self._alpha_in.Eval(context)[0], stage=stage,
                Z1_star_hat=None if self._depth_in is None else self._depth_in.Eval(context)[0],
                rows=rows, prediction=prediction, noise_var=noise_var, step_ms=step_ms,
                frames_in_stage=int(frames), progress=progress)
            progress = tick.progress
            if tick.status == "ok":
                noise_var, step_ms = tick.noise_var, tick.step_ms
            status, stage = STATUS[tick.status], tick.stage
            if rows is None and tick.prediction is not None:
                ahead = np.asarray(tick.prediction).ravel()
        frames = frames + 1 if stage == "image" else 0
        discrete_state.get_mutable_vector(self._noise_var).SetFromVector(
            [noise_var, step_ms, frames])
        discrete_state.get_mutable_vector(self._progress).SetFromVector(
            [progress[0], float(progress[1]), progress[2]])
        discrete_state.get_mutable_vector(self._prediction).SetFromVector(
            np.r_[ahead, YES] if ahead is not None else np.zeros(len(held)))
        for index, value in ((self._w, w_E), (self._v, v_E),
                             (self._stage_state, [float(STAGES.index(stage))]),
                             (self._status, [status])):
            discrete_state.get_mutable_vector(index).SetFromVector(value)
