"""The precision stage (``refine: image``): the paper's laws for the large motion, then, near the
goal, a pixel-space image-based law on all the features that lands where the image error is
least. This goes beyond the paper; docs/design.md section 10 gives the design, the measurements
behind it and the stability argument.

Pure numpy. The pieces:

* :class:`RefineParams`: the switch, the gains and the noise handling.
* :class:`PrecisionStage`: the switch with hysteresis, the gain schedule and the image law, with
  the layout's depths of :mod:`tbz_drake.control.layout`.
"""

import math
from typing import NamedTuple

import numpy as np

from tbz_drake._checks import finite_array, positive_scalar, rotation_matrix
from tbz_drake.control import _linalg
from tbz_drake.control.layout import layout_depths_h, pixel_jacobian, ratios_from_homography
from tbz_drake.control.measured_jacobian import JacobianFit, flange_to_camera
from tbz_drake.control.refine_params import RefineParams
from tbz_drake.control.visibility import select_visible
from tbz_drake.signals import STATUS, YES, all_yes, is_yes
from tbz_drake.vision.camera import check_intrinsics

#: The precision stage's stages: the paper's twist passed through, or the image law.
STAGES = ("tbz", "image")
#: The stall detector's ``progress`` at the start (:meth:`PrecisionStage.next_stage`): no
#: least error yet, no frames counted, the parameters' own release error.
NO_PROGRESS = (np.inf, 0, 0.0)

#: The hold's rise detector (:meth:`PrecisionStage.rise`): the time constants of its fast
#: and its slow mean of the image error [s], the frames of averaging before it tests, and its
#: margin: how many times the two means' expected squared difference under the noise alone.
RISE_WINDOW_S = 1.0
RISE_LEVEL_S = 10.0
RISE_AFTER_FRAMES = 60
RISE_MARGIN = 6.0


def damped_step(J, e, mu2, band):
    """The damped Gauss-Newton step ``(J^T J + mu2 I)^-1 J^T e'`` (docs/design.md section 19):
    ``e'`` is ``e`` with its component along each left singular vector ``u_k`` of ``J`` shrunk
    towards 0 by ``band max(0, 1 - 16 s_k^2 / mu2)`` [px] (soft thresholding), so that along
    the directions that the damping all but stops (singular value ``s_k`` well under
    ``mu / 4``) an error within ``band`` asks for no motion at all, and along the others
    (``s_k >= mu / 4``) nothing changes (the default band, ``RefineParams.noise_deadband``, is
    3). ``band = 0`` is Levenberg-Marquardt, solved through the normal equations (no SVD)."""
    if band <= 0.0:
        N = J.T.dot(J)
        N[np.diag_indices_from(N)] += mu2
        return _linalg.solve(N, J.T.dot(e))
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    e_k = U.T.dot(e)
    fade = np.maximum(0.0, 1.0 - 16.0 * s * s / mu2)
    e_k = np.sign(e_k) * np.maximum(0.0, np.abs(e_k) - band * fade)
    return Vt.T.dot(s / (s * s + mu2) * e_k)


class RefineTick(NamedTuple):
    stage: str
    """``"tbz"`` (the paper's twist passed through) or ``"image"``."""
    image_error_px: float
    """RMS over the features of ``p - p*`` [px]."""
    status: str
    """``"ok"``, or ``"degenerate"`` when the image law has no defined twist."""
    message: str = ""
    prediction: object = None
    """The image error (N, 2) predicted for the next frame from this frame's filtered error and
    the motion commanded, for the next call's ``prediction``; None out of the image stage."""
    noise_var: float = 0.0
    """The estimate of the pixel noise's variance [px^2] after this frame, for the next call."""
    step_ms: float = 0.0
    """The mean square of the predicted change from this frame to the next [px^2]."""
    progress: tuple = NO_PROGRESS
    """``(least, frames, release)`` after this frame, for the next call's ``progress``: the
    least RMS image error of the paper's stage so far [px], the frames since it last fell by
    ``stall_fraction``, and the error above which the image stage goes back [px] (0: the
    parameters' ``release_px``)."""
    fit_memory: object = None
    """The measured Jacobian's memory after this frame (the probe started, or None: as it
    came), with ``jacobian`` at construction."""
    hold_frames: int = 0
    """The frames the image law has held after this one, for the next call's
    ``hold_frames``: 0 out of the image stage, after a frame the law cannot use
    (``degenerate``) or after a disturbance (``hold_reset_px``, ``hold_rise_px``)."""
    rise: object = None
    """The rise detector's statistics after this frame, for the next call's ``rise``
    (:meth:`PrecisionStage.rise`; None out of a noisy hold's averaging)."""


class PrecisionStage:
    """The precision stage's switch and image law, one call of :meth:`step` a frame.

    Far from the goal it passes the paper's twist through (``stage == "tbz"``). Once the RMS
    image error falls below ``params.switch_px`` it commands the pixel-space law

        ``[v_C; w_C] = -lambda J_hat^+ (p - p*)``,

    with ``J_hat`` = :func:`~tbz_drake.control.layout.pixel_interaction_matrix` at the current
    pixels, the depths ``Z_i = Z1_hat (Z_i / Z_1)``
    (:func:`~tbz_drake.control.layout.layout_depths`, ``Z1_hat = Z1_star_hat / alpha_1`` as in
    eq. 59), and ``lambda`` the gain schedule of :class:`RefineParams`. Its equilibrium,
    ``J_hat^T (p - p*) = 0``, is the least-squares pose up to the calibration error. It goes back
    to the paper's laws above ``params.release_px``.

    ``R_EC_hat`` and ``p_EC_hat`` (the camera's estimated pose in E) map the camera twist to
    the end effector: ``w_E = R_EC_hat w_C``, ``v_E = R_EC_hat v_C - w_E x p_EC_hat``.
    """

    def __init__(self, *, A_hat, R_EC_hat, p_EC_hat, layout, Z1_star_hat, params=None,
                 period=1.0 / 30.0, jacobian=None, teach_frames=1):
        self.A_hat = check_intrinsics(A_hat, "A_hat")
        if (isinstance(teach_frames, bool) or not isinstance(teach_frames, (int, np.integer))
                or teach_frames < 1):
            raise ValueError(f"teach_frames: must be a whole number >= 1, got {teach_frames!r}")
        self.teach_frames = int(teach_frames)
        self.period = positive_scalar(period, "period")
        self.R_EC_hat = rotation_matrix(R_EC_hat, "R_EC_hat")
        self.p_EC_hat = finite_array(p_EC_hat, "p_EC_hat", shape=(3,))
        self._p_EC_list = self.p_EC_hat.tolist()
        self.layout = finite_array(layout, "layout", shape=(None, 2))
        self.Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self.params = (params or RefineParams()).check()
        self._A_hat_inv = np.linalg.inv(self.A_hat)
        self._layout_h = np.column_stack([self.layout, np.ones(len(self.layout))])
        # frame()'s memory: the stage's own 2N + 9 entries (the last the hold's frames), the
        # rise detector's 4N + 2, then the measured Jacobian's.
        self._rise_at = 2 * len(self.layout) + 9
        self._fit_at = self._rise_at + 4 * len(self.layout) + 2
        self._rise_a = min(1.0, self.period / RISE_WINDOW_S)  # the fast mean's weight
        # A memo of a pure function of its key (the desired image's layout depths and the
        # Jacobian there): it changes no result, only saves recomputing them every frame.
        self._desired = (None, None, None)  # (key, Z*_i / Z*_1, J at the desired image)
        # With ``jacobian`` (MeasuredJacobianParams) the law uses the Jacobian measured from
        # the flange's motion (tbz_drake.control.measured_jacobian), in E's coordinates.
        self.fit = None if jacobian is None else JacobianFit(len(self.layout), jacobian)
        self._M = flange_to_camera(self.R_EC_hat, self.p_EC_hat)

    def _desired_image(self, p_star, Z1_star, layout_h):
        """``(Z*_i / Z*_1, J_hat at the desired image)`` for the features in use."""
        key = p_star.tobytes() + np.float64(Z1_star).tobytes() + layout_h.tobytes()
        memo = self._desired  # read once: another thread may replace it
        if memo[0] != key:
            ratios = layout_depths_h(p_star, layout_h)
            memo = (key, ratios, pixel_jacobian(p_star, Z1_star * ratios, self.A_hat,
                                                self._A_hat_inv))
            self._desired = memo
        return memo[1], memo[2]

    def gain(self, image_error_px):
        """The image law's ``lambda`` [1/s] at an RMS image error [px]."""
        q = self.params
        return q.gain_near + (q.gain - q.gain_near) * min(1.0, image_error_px / q.near_px)

    def next_stage(self, stage, image_error_px, progress=NO_PROGRESS):
        """``(stage, progress)`` after a frame with the RMS image error ``image_error_px``
        [px], from ``stage`` and the last frame's ``progress`` (:attr:`RefineTick.progress`):
        into the image law below ``switch_px`` or when the paper's laws have stalled for
        ``stall_s``; back to the paper's above the release error (``release_px``, or twice the
        error of a stall)."""
        q = self.params
        least, frames, release = progress
        if stage == "tbz":
            if image_error_px < q.switch_px:
                return "image", NO_PROGRESS
            if image_error_px < (1.0 - q.stall_fraction) * least:
                least, frames = image_error_px, 0
            else:
                frames += 1
            if frames * self.period >= q.stall_s:
                return "image", (np.inf, 0, max(q.release_px, 2.0 * image_error_px))
            return "tbz", (least, frames, 0.0)
        if image_error_px > (release or q.release_px):
            return "tbz", (image_error_px, 0, 0.0)
        return stage, (np.inf, 0, release)

    def hold_gain(self, gain, hold_frames):
        """The image law's gain ``gain`` [1/s] after ``hold_frames`` frames of a noisy hold:
        unchanged for ``hold_after_s + hold_average_s``, then ``gain T / (t - hold_after_s)``
        (``T = hold_average_s``, ``t`` the time held), at least ``hold_gain_min`` (and never
        above ``gain``). With ``T / t`` the pose is a running average of the image law's
        targets over the hold: its noise falls as ``1 / t`` in variance where a constant gain
        ``lambda`` leaves it at ``lambda dt / 2`` of a frame's (docs/design.md section 10.7)."""
        q = self.params
        if not self.averaging(hold_frames):
            return gain
        held = hold_frames * self.period - q.hold_after_s
        return min(gain, max(q.hold_gain_min, gain * q.hold_average_s / held))

    def rise(self, e, stats):
        """``(risen, stats)`` for a frame of a noisy hold's averaging with the raw image error
        ``e`` (2N) [px], from the last frame's ``stats`` (None at the averaging's first frame):
        ``(frames, variance, slow, fast)``, the frames of the averaging so far, the noise's
        variance per coordinate [px^2] and a slow mean of the error (both over the last
        :data:`RISE_LEVEL_S`, exponential, and the plain mean before that: the landing's
        tail is forgotten), and a fast mean over :data:`RISE_WINDOW_S`. ``risen``: after
        :data:`RISE_AFTER_FRAMES` frames, the two means differ by more than ``hold_rise_px``
        RMS over the features and by more than :data:`RISE_MARGIN` times what the noise alone
        would make them differ (in mean square). A disturbance under ``hold_reset_px`` (the
        target or the arm moved) then starts the hold again at the full gain, where the
        hold's falling gain would take it out at ``hold_gain_min`` (docs/design.md section
        10.7); the stats are then None."""
        q = self.params
        if stats is None:
            return False, (1.0, 0.0, e.copy(), e.copy())
        frames, variance, slow, fast = stats
        frames += 1.0
        a = self._rise_a
        b = max(1.0 / frames, min(1.0, self.period / RISE_LEVEL_S))
        miss = e - slow
        variance += b * (float(miss.dot(miss)) / len(e) - variance)
        slow = slow + b * miss
        fast = fast + a * (e - fast)
        if q.hold_rise_px > 0.0 and frames >= RISE_AFTER_FRAMES:
            d = fast - slow
            risen = float(d.dot(d)) / (len(e) // 2)  # mean square over the features
            expected = 2.0 * variance * (a / (2.0 - a) + b)
            if risen > max(q.hold_rise_px ** 2, RISE_MARGIN * expected):
                return True, None
        return False, (frames, variance, slow, fast)

    def averaging(self, hold_frames):
        """Whether a hold of ``hold_frames`` frames averages (with pixel noise): past
        ``hold_after_s + hold_average_s``, with ``hold_average_s`` above 0."""
        q = self.params
        return (q.hold_average_s > 0.0
                and hold_frames * self.period > q.hold_after_s + q.hold_average_s)

    def filter_gain(self, noise_var):
        """The filter's ``k`` for an estimated noise variance [px^2] (:class:`RefineParams`)."""
        q = self.params
        excess = noise_var - q.noise_floor_px ** 2
        if excess <= 0.0:
            return 1.0
        return max(q.filter_gain_min, 1.0 / (1.0 + excess / q.model_error_px ** 2))

    def step(self, p, p_star, w_tbz, v_tbz, alpha_1, *, stage, Z1_star_hat=None, rows=None,
             prediction=None, noise_var=0.0, step_ms=0.0, frames_in_stage=0,
             progress=NO_PROGRESS, g_row=None, fit_memory=None, hold_frames=0,
             rise=None):
        """``(w_E, v_E, RefineTick)`` for pixels ``p`` and ``p_star`` (N, 2), the paper's twist
        ``(w_tbz, v_tbz)`` of the same frame and its depth ratio ``alpha_1`` (eq. 57), from the
        stage of the last frame ``stage`` (:data:`STAGES`; ``"tbz"`` at the start). The tick's
        ``stage`` is the stage of this frame, for the next call: this object keeps no state.
        ``Z1_star_hat`` overrides the constant given at construction for this frame (the
        adaptive estimate, docs/design.md section 12). ``rows`` are the features' indices when
        ``p`` is a subset of them (the visible ones), to pick their layout. ``prediction`` is
        the last tick's ``prediction``, or None to start the filter afresh from the measured
        error; ``noise_var`` the last tick's estimate of the noise variance (0 at first) and
        ``step_ms`` its predicted change's mean square; ``frames_in_stage`` how many frames the
        stage has been in its image stage before this one; ``progress`` the last tick's
        ``progress`` (the stall detector, :meth:`next_stage`); ``g_row`` the third row of the
        tick's homography, for the current depths without a second homography
        (:func:`~tbz_drake.control.layout.ratios_from_homography`; without it,
        :func:`~tbz_drake.control.layout.layout_depths` of the current image). ``fit_memory`` is
        the :class:`~tbz_drake.control.measured_jacobian.JacobianFit`'s memory of this frame
        when the stage measures its Jacobian: the law then uses the measured one and commands
        the flange's twist directly. ``hold_frames`` is the last tick's ``hold_frames``: the
        hold's clock, which lowers the gain with pixel noise (:meth:`hold_gain`), and
        ``rise`` its ``rise`` (:meth:`rise`).

        Never raises on finite input of matching shapes: a configuration the image law cannot
        use gives a zero twist and ``status == "degenerate"``.
        """
        p = np.asarray(p, dtype=float)
        p_star = np.asarray(p_star, dtype=float)
        e = p - p_star
        flat = e.ravel()
        error = math.sqrt(float(flat.dot(flat)) / len(e))
        q = self.params
        stage, progress = self.next_stage(stage, error, progress)
        if stage == "tbz":
            return np.asarray(w_tbz, float), np.asarray(v_tbz, float), RefineTick(
                "tbz", error, "ok", progress=progress)
        zero = np.zeros(3)
        if not (math.isfinite(alpha_1) and alpha_1 > 0.0):
            return zero, zero, RefineTick("image", error, "degenerate",
                                          "no depth ratio for this frame", progress=progress)
        Z1_star = self.Z1_star_hat if Z1_star_hat is None else float(Z1_star_hat)
        if not (math.isfinite(Z1_star) and Z1_star > 0.0):
            return zero, zero, RefineTick("image", error, "degenerate", "no depth for this frame",
                                          progress=progress)
        e_f = e
        settled = frames_in_stage * self.period >= q.noise_after_s
        if settled and prediction is not None and np.shape(prediction) == e.shape:
            miss = e - prediction
            a = min(1.0, self.period / q.noise_window_s)
            flat = miss.ravel()
            unexplained = float(flat.dot(flat)) / flat.size - q.model_miss ** 2 * step_ms
            noise_var = (1.0 - a) * noise_var + a * max(0.0, unexplained)
            k = self.filter_gain(noise_var)
            if k < 1.0:
                e_f = prediction + k * miss
        flat = e_f.ravel()
        filtered = math.sqrt(float(flat.dot(flat)) / len(e_f))
        hold_frames = hold_frames + 1 if filtered <= q.hold_reset_px else 0
        try:
            layout_h = self._layout_h if rows is None else self._layout_h[rows]
            if len(p) != len(layout_h):
                raise ValueError(f"{len(p)} features for a layout of {len(layout_h)}")
            ratios_star, J_d = self._desired_image(p_star, Z1_star, layout_h)

            def current():
                ratios = (layout_depths_h(p, layout_h) if g_row is None
                          else ratios_from_homography(ratios_star, p_star, g_row))
                return pixel_jacobian(p, (Z1_star / alpha_1) * ratios, self.A_hat,
                                      self._A_hat_inv)

            J = q.interaction.choose(current, lambda: J_d)
            probe, measured = None, False
            if fit_memory is not None:
                # The measured Jacobian, in the flange's coordinates [w_E; v_E], and the probe
                # that measures it (docs/design.md section 18).
                J_m = J.dot(self._M)
                fit = self.fit
                if (rows is None and settled and 2.0 * step_ms < fit.params.settle_px ** 2
                        and error > fit.params.probe_px and fit.may_probe(fit_memory)):
                    fit_memory = fit.start_probe(fit_memory, J_m)
                probe = fit.probe_twist(fit_memory, self.period)
                measured = fit.measured(fit_memory)
                J = fit.blend(fit_memory, J_m, rows) if measured else J_m
            # The least-squares twist through the normal equations (J has full column rank
            # for 3 or more features off one line): a fifth of lstsq's cost. With a measured
            # Jacobian and no noise the gain stays at its high value to the goal. With noise
            # the normal equations are damped by it (RefineParams.noise_damping).
            gain = q.gain if measured else self.gain(filtered)
            averaging = self.averaging(hold_frames)
            floor2 = q.noise_floor_px ** 2
            white = None if fit_memory is None else self.fit.white_noise_var(fit_memory)
            # The filter's misses read a stop at a joint's margin as noise too; where the
            # measured Jacobian's white-noise estimate (second differences) is at hand, the
            # noise must show there as well.
            rise_in, rise = rise, None
            if (averaging and not measured and noise_var > floor2
                    and (white is None or white > floor2)):
                risen = False
                if rows is None:  # the same features frame after frame
                    risen, rise = self.rise(e.ravel(), rise_in)
                if risen:
                    hold_frames, averaging = 0, False
                else:
                    gain = self.hold_gain(gain, hold_frames)
            excess = excess_now = 0.0
            if probe is None and white is not None:
                if q.noise_damping > 0.0:
                    excess = white / self.teach_frames - floor2
                if q.current_damping > 0.0 and averaging:
                    excess_now = white - floor2
            mu2 = q.noise_damping ** 2 * excess
            mu2_now = q.current_damping ** 2 * excess_now
            if probe is not None:
                twist = probe
            elif excess > 0.0 and mu2 >= mu2_now:
                twist = -gain * damped_step(J, flat, mu2, q.noise_deadband * math.sqrt(excess))
            elif excess_now > 0.0:
                # The current image's noise damps the law where the desired image's does not
                # (a desired image of many frames): no deadband, the desired image is sure.
                twist = -gain * damped_step(J, flat, mu2_now, 0.0)
            else:
                twist = -gain * _linalg.solve(J.T.dot(J), J.T.dot(flat))
        except (ValueError, np.linalg.LinAlgError) as error_:
            return zero, zero, RefineTick("image", error, "degenerate", str(error_),
                                          progress=progress)
        step = self.period * J.dot(twist)
        ahead = e_f + step.reshape(e_f.shape)
        if fit_memory is not None:
            w_E, v_E = twist[:3], twist[3:]
        else:
            # w_E = R_EC_hat w_C and v_E = R_EC_hat v_C - w_E x p_EC_hat, in one product.
            v_R, w_E = self.R_EC_hat.dot(twist.reshape(2, 3).T).T
            (a, b, c), (x, y, z) = w_E.tolist(), self._p_EC_list
            v_E = v_R - np.array([b * z - c * y, c * x - a * z, a * y - b * x])
        if not math.isfinite(float(twist.dot(twist))):
            return zero, zero, RefineTick("image", error, "degenerate", "the twist is not finite",
                                          progress=progress)
        return w_E, v_E, RefineTick("image", error, "ok", "", ahead, noise_var,
                                    float(step.dot(step)) / step.size, progress, fit_memory,
                                    hold_frames, rise)

    def fit_memory(self, memory):
        """The measured Jacobian's part of :meth:`frame`'s ``memory`` (after the stage's own
        ``6N + 11`` entries)."""
        return memory[self._fit_at:]

    def hold_frames(self, memory):
        """The frames of the hold in :meth:`frame`'s ``memory`` (:meth:`hold_gain`)."""
        return int(memory[self._rise_at - 1])

    def memory_size(self):
        """The length of :meth:`frame`'s memory."""
        return self._fit_at + (0 if self.fit is None else self.fit.size)

    def initial_memory(self):
        """:meth:`frame`'s memory at the start: the paper's stage, no prediction, no noise
        estimate, :data:`NO_PROGRESS`, no measured motion."""
        n2 = 2 * len(self.layout)
        memory = np.zeros(self.memory_size())
        memory[n2 + 5:n2 + 8] = NO_PROGRESS
        return memory

    def _fit_frame(self, memory, stage, p, visible, X_WE):
        """The measured Jacobian's memory after this frame's pixels and flange pose, with
        every feature visible; the motion counts when the last frame was in the image stage
        (docs/design.md section 18)."""
        if not visible or X_WE is None:
            return self.fit.update(memory, None, None)
        return self.fit.update(memory, p.ravel(), X_WE, counts=stage == "image")

    def frame(self, memory, status, pixels, valid, p_star, w_tbz, v_tbz, alpha_1, *,
              Z1_star_hat=None, g_row=None, use=None, X_WE=None, measure=True):
        """One frame as the loop runs it: ``(w_E, v_E, status code, memory)``.

        ``memory`` is what the last frame returned (:meth:`initial_memory` at the start): the
        stage, the filter's prediction, the noise estimate and the stall detector, as one
        vector ``[stage, prediction (2N), held, noise_var, step_ms, frames, least, since,
        release, hold, rise (4N + 2)]`` (``hold``: the frames of the hold,
        :meth:`hold_gain`; ``rise``: its rise detector, :meth:`rise`, all 0 when it has none),
        so that a system can keep it in its Context. ``status`` is the estimate's
        :data:`~tbz_drake.signals.STATUS` code for the frame: unless it is ok, the twist is
        zero and the stage holds. ``pixels``, ``p_star`` (2N) and ``valid`` (N) are the loop's
        signals; with some features hidden the visible ones are used, ``use`` (the
        ``(rows, p, p_star)`` that the estimator of the same frame selected) or
        :func:`~tbz_drake.control.visibility.select_visible`. ``g_row`` as in :meth:`step`.
        ``X_WE`` (16, row-major) is the flange's measured pose, for the measured Jacobian
        (``jacobian`` at construction; after the stage's memory comes the
        :class:`~tbz_drake.control.measured_jacobian.JacobianFit`'s). With ``measure`` false
        the frame does without the measured Jacobian, as ``!ModelJacobian`` does, and leaves
        its memory as it is: for frames that come late or not at all (over a link), which its
        probe and its noise estimate would read as taken one frame apart at the flange's
        present pose. Never raises on finite input of matching sizes."""
        n2 = 2 * len(self.layout)
        stage = STAGES[int(memory[0])]
        # Python floats: a tick's scalar arithmetic on numpy scalars costs several times more.
        head = self._fit_at
        at = self._rise_at  # the rise detector's block: frames, variance, slow, fast
        noise_var, step_ms, frames, least, since, release, hold = memory[n2 + 2:at].tolist()
        rise = None if memory[at] < 1.0 else (
            float(memory[at]), float(memory[at + 1]), memory[at + 2:at + 2 + n2],
            memory[at + 2 + n2:head])
        progress = (least, int(since), release)
        w_E = v_E = np.zeros(3)
        ahead = fit = None
        if status == STATUS["ok"]:
            p = np.asarray(pixels, dtype=float).reshape(-1, 2)
            p_star = np.asarray(p_star, dtype=float).reshape(-1, 2)
            rows = prediction = None
            visible = all_yes(valid)
            if not visible:
                # The estimate is ok, so at least 4 are visible and they fix a homography: the
                # same selection succeeds here.
                rows, p, p_star = use if use is not None else select_visible(p, p_star, valid)
            elif is_yes(memory[n2 + 1]):
                prediction = memory[1:n2 + 1].reshape(-1, 2)
            if self.fit is not None and measure:
                fit = self._fit_frame(self.fit_memory(memory), stage, p, visible, X_WE)
            w_E, v_E, tick = self.step(
                p, p_star, w_tbz, v_tbz, alpha_1, stage=stage, Z1_star_hat=Z1_star_hat,
                rows=rows, prediction=prediction, noise_var=noise_var, step_ms=step_ms,
                frames_in_stage=int(frames), progress=progress, g_row=g_row,
                fit_memory=fit, hold_frames=int(hold), rise=rise)
            progress = tick.progress
            if tick.fit_memory is not None:
                fit = tick.fit_memory
            if tick.status == "ok":
                noise_var, step_ms = tick.noise_var, tick.step_ms
            hold, rise = tick.hold_frames, tick.rise
            status, stage = STATUS[tick.status], tick.stage
            if rows is None and tick.prediction is not None:
                ahead = np.asarray(tick.prediction).ravel()
        elif self.fit is not None and measure:
            fit = self.fit.update(self.fit_memory(memory), None, None)
        frames = frames + 1 if stage == "image" else 0
        out = np.empty(len(memory))
        if fit is not None:
            out[head:] = fit
        elif self.fit is not None:
            out[head:] = memory[head:]
        out[0] = STAGES.index(stage)
        if ahead is not None:
            out[1:n2 + 1], out[n2 + 1] = ahead, YES
        else:
            out[1:n2 + 2] = 0.0
        out[n2 + 2:at] = (noise_var, step_ms, frames, progress[0], float(progress[1]),
                          progress[2], hold)
        if rise is None:
            out[at:head] = 0.0
        else:
            out[at], out[at + 1] = rise[0], rise[1]
            out[at + 2:at + 2 + n2], out[at + 2 + n2:head] = rise[2], rise[3]
        return w_E, v_E, status, out
