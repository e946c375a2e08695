"""The whole ``!Tbz`` controller of one frame as one call, with all its state in one vector.

The loop can run the controller as a chain of systems (estimator, adaptive depth, the two laws,
the precision stage), each reading the last one's ports, or as one system that calls
:meth:`FusedTick.step` once a frame. The math is the same functions in the same order:
:meth:`~tbz_drake.control.estimator.TbzEstimator.estimate_frame` (eqs. 18-28, 57),
:meth:`~tbz_drake.control.depth.DepthTracker.frame` (Remark 2), :func:`~tbz_drake.control.
controller.tick_laws` (eqs. 38-42, 53-61) and :meth:`~tbz_drake.control.refine.PrecisionStage.
frame`; only the crossings between systems are saved, and the precision stage takes the current
depths from the estimate's homography instead of fitting a second one (docs/design.md
section 17).

The state vector starts with the outputs (:data:`OUTPUTS`, in that order), then the
estimator's held plane normal, then the precision stage's and the adaptive depth's memories
(when they are in use).
"""

import math

import numpy as np

from tbz_drake.control.controller import TbzController, tick_laws
from tbz_drake.control.depth import DepthTracker
from tbz_drake.control.refine import PrecisionStage
from tbz_drake.signals import NO, STATUS, YES, is_yes

#: The outputs at the head of the state vector: ``(name, size)``, as the controller socket
#: names them (:data:`tbz_drake.controllers.socket.SOCKET`).
OUTPUTS = (("w_E", 3), ("v_E", 3), ("e_w", 3), ("e_v", 3), ("status", 1),
           ("features_in_use", 1), ("stage", 1), ("z1_star_hat", 1), ("caution", 1))
#: The length of the outputs' head of the state.
OUTPUT_SIZE = sum(size for _, size in OUTPUTS)


def output_slices():
    """``{name: slice}`` of :data:`OUTPUTS` in the state vector."""
    slices, start = {}, 0
    for name, size in OUTPUTS:
        slices[name] = slice(start, start + size)
        start += size
    return slices


class FusedTick:
    """One frame of the ``!Tbz`` controller, pure: :meth:`step` maps the last state and the
    frame's signals to the next state.

    Arguments as :class:`~tbz_drake.control.TbzController` (``A_hat``, ``R_EC_hat``,
    ``Z1_star_hat``, ``gains``, ``rotation``), with
    ``refine`` the precision stage's :class:`~tbz_drake.control.refine.RefineParams` (None:
    the paper's laws alone), ``layout`` (N, 2) the features' plane coordinates (for the
    precision stage), ``jacobian`` the precision stage's
    :class:`~tbz_drake.control.measured_jacobian.MeasuredJacobianParams` (None: the model's
    Jacobian), ``depth`` the adaptive depth's
    :class:`~tbz_drake.control.depth.DepthParams` (None: the constant ``Z1_star_hat``), and
    ``p_EC_hat`` the camera's estimated position in E.
    """

    def __init__(self, *, num_markers, A_hat, R_EC_hat, p_EC_hat, Z1_star_hat, gains=None,
                 rotation=None, refine=None,
                 layout=None, depth=None, rate_hz=30.0, jacobian=None, teach_frames=1):
        self.num_markers = int(num_markers)
        self.controller = TbzController(A_hat=A_hat, R_EC_hat=R_EC_hat,
                                        Z1_star_hat=Z1_star_hat, gains=gains,
                                        rotation=rotation)
        self.estimator = self.controller.estimator
        self.gains = self.controller.gains  # checked, with the defaults filled in
        self._R_rows = self.controller.R_EC_hat.tolist()
        self._Z1_star_hat = self.controller.Z1_star_hat
        self._A_inv = np.linalg.inv(self.controller.A_hat).tolist()
        self.stage = None
        if refine is not None:
            if layout is None or len(layout) != self.num_markers:
                raise ValueError(f"layout: the precision stage needs {self.num_markers} "
                                 "points")
            self.stage = PrecisionStage(A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
                                        layout=layout, Z1_star_hat=Z1_star_hat, params=refine,
                                        period=1.0 / rate_hz, jacobian=jacobian,
                                        teach_frames=teach_frames)
        self.depth = None
        if depth is not None:
            self.depth = DepthTracker(R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
                                      Z1_star_hat=Z1_star_hat, params=depth, rate_hz=rate_hz)
        self._out = output_slices()
        start = OUTPUT_SIZE
        self._normal = slice(start, start + 4)  # the held normal (3) and YES once held
        start += 4
        self._stage_memory = None
        if self.stage is not None:
            size = self.stage.memory_size()
            self._stage_memory = slice(start, start + size)
            start += size
        self._depth_memory = None
        if self.depth is not None:
            self._depth_memory = slice(start, start + 23)
            start += 23
        self.size = start
        #: Whether :meth:`step` needs the flange's measured pose ``X_WE``.
        self.needs_pose = self.depth is not None or (self.stage is not None
                                                     and self.stage.fit is not None)

    def initial_state(self):
        """The state at the start: no desired image yet, the prior normal not held, the
        paper's stage, the depth's prior."""
        state = np.zeros(self.size)
        state[self._out["status"]] = STATUS["waiting_for_desired_image"]
        state[self._out["z1_star_hat"]] = self._Z1_star_hat
        state[self._out["caution"]] = 1.0
        state[self._normal] = np.r_[self.estimator.n_prior, NO]
        if self.stage is not None:
            state[self._stage_memory] = self.stage.initial_memory()
        if self.depth is not None:
            memory = self.depth.initial_memory()
            state[self._depth_memory] = memory
            state[self._out["z1_star_hat"]], state[self._out["caution"]] = \
                self.depth.outputs(memory)
        return state

    def probing(self, state):
        """Whether the precision stage is in the middle of a probe (its measured Jacobian's
        motions, docs/design.md section 18)."""
        if self.stage is None or self.stage.fit is None:
            return False
        memory = state[self._stage_memory][2 * self.num_markers + 8:]
        return 1 <= self.stage.fit.probe_frame(memory) <= self.stage.fit.probe_length

    def hold(self, state):
        """The state to keep over a tick with no new camera frame: the same, its twist held,
        but for a probe's motion, which is zeroed: each of a probe's motions is one frame long,
        and held longer it would not end where it began."""
        if not self.probing(state):
            return state
        held = np.array(state, dtype=float)
        held[self._out["w_E"]] = 0.0
        held[self._out["v_E"]] = 0.0
        return held

    def step(self, state, pixels, valid, p_star, recorded, q=None, q_star=None, X_WE=None,
             measure=True):
        """The state after one frame: ``pixels``, ``p_star`` (2N), ``valid`` (N), ``recorded``
        (the recorder's yes/no), ``q``, ``q_star`` (3M, vanishing-point mode) and ``X_WE`` (16,
        with the adaptive depth or the measured Jacobian: :attr:`needs_pose`). ``measure``
        false runs the precision stage without its measured Jacobian
        (:meth:`~tbz_drake.control.refine.PrecisionStage.frame`). Never raises on finite input
        of matching sizes."""
        out = self._out
        new = np.array(state, dtype=float)
        normal = state[self._normal]
        n_held = normal[:3] if is_yes(normal[3]) else None
        status, est, in_use, use = self.estimator.estimate_frame_and_features(
            pixels, valid, p_star, recorded, q, q_star, n_held)
        ok = status == STATUS["ok"]
        if ok:
            R, H_n, n, m1, m1d = (est.lists if est.lists is not None else
                                  (est.R_hat_d.tolist(), est.H_n.tolist(), est.n.tolist(),
                                   est.m1.tolist(), est.m1d.tolist()))
        if ok and math.isfinite(n[0] + n[1] + n[2]):
            start = self._normal.start
            new[start:start + 3], new[start + 3] = n, YES
        Z1_star, caution = self._Z1_star_hat, 1.0
        if self.depth is not None:
            memory = self.depth.frame(state[self._depth_memory], ok,
                                      est.m1 if ok else np.zeros(3),
                                      est.alpha_1 if ok else 0.0, X_WE)
            new[self._depth_memory] = memory
            Z1_star, caution = self.depth.outputs(memory)
            new[out["z1_star_hat"]], new[out["caution"]] = Z1_star, caution
        zero = [0.0, 0.0, 0.0]
        e_w = w_E = e_v = v_E = zero
        if ok:
            e_w, w_E, e_v, v_E = tick_laws(R, m1, m1d, est.alpha_1, Z1_star,
                                           self._R_rows, self.gains, caution)
        new[out["e_w"]], new[out["e_v"]] = e_w, e_v
        new[out["features_in_use"]] = in_use if ok else 0.0
        if self.stage is not None:
            g_row = None
            if ok:
                # G = A_hat H_n A_hat^-1 (eq. 23), whose third row is H_n's times A_hat^-1.
                h0, h1, h2 = H_n[2]
                (a, b, c), (_, d, e) = self._A_inv[:2]
                g_row = (h0 * a, h0 * b + h1 * d, h0 * c + h1 * e + h2)
            w_E, v_E, status, memory = self.stage.frame(
                state[self._stage_memory], status, pixels, valid, p_star, w_E, v_E,
                est.alpha_1 if ok else 0.0, Z1_star_hat=Z1_star if self.depth else None,
                g_row=g_row, use=use, X_WE=X_WE, measure=measure)
            new[self._stage_memory] = memory
            new[out["stage"]] = memory[0]
        new[out["w_E"]], new[out["v_E"]] = w_E, v_E
        new[out["status"]] = status
        return new
