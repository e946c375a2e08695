"""The image Jacobian measured from the arm's motion, for the precision stage's image law
(``jacobian: !Measured``; docs/design.md section 18).

The image law of :class:`~tbz_drake.control.refine.PrecisionStage` stops where
``J_hat^T e = 0``. With a wrong calibration ``J_hat`` spans a slightly different space than the
true Jacobian ``J``, and when the desired image cannot be reached exactly (teach by zooming, a
residual ``r``) the loop stops short of the least-squares pose, where ``J^T e = 0``. The error of
``J_hat`` that moves that point is what the calibration hides: the intrinsics and the
camera-to-hand rotation enter it, and no image alone reveals them.

The arm reveals them. Between two frames the flange moves by a measured displacement
``delta`` (its pose from the joint encoders and the arm's kinematics, which are known), and the
features move by ``dp = J_E delta`` to first order, where ``J_E`` (2N, 6) maps the flange's
twist ``[w_E; v_E]`` (expressed in E) to the pixels. Least squares over the frames near the
goal, with the model's Jacobian as a weak prior, gives

    ``J_E = (S_pd + J_m P) (S_dd + P)^-1``,  ``S_dd = sum delta delta^T``,
    ``S_pd = sum dp delta^T``,  ``P = d^2 (J_m^T J_m)^-1``,

with ``J_m`` the model's Jacobian in the flange's coordinates and ``d`` the size of the prior's
pseudo-observations (``prior_px`` RMS per coordinate, one along each of the model's six image
directions). Where the arm has moved the features by more than ``d`` the measurement decides;
where it has not, the model does. The law then commands the flange twist
``-lambda J_E^+ e`` directly, with no ``A_hat`` and no ``R_EC_hat`` in it.

Pure numpy; :class:`JacobianFit` keeps its statistics in a vector that a system holds in its
Context.
"""

import math
from dataclasses import dataclass

import numpy as np

from tbz_drake.control import _linalg


@dataclass
class MeasuredJacobianParams:
    """When the stage measures its Jacobian, and how."""

    probe_px: float = 0.05
    """How far each of the probe's six motions moves the image [px, RMS over the features],
    at most ``probe_rad`` and ``probe_m`` of the flange's motion. The stage probes only while
    the RMS image error is above this: below it there is nothing for the probe to gain (in
    teach by showing the error goes to 0 with any Jacobian)."""
    probe_rad: float = 0.002
    """The most that a probe's motion turns the flange [rad]."""
    probe_m: float = 0.001
    """The most that a probe's motion moves the flange [m]: along the model's weakest image
    directions ``probe_px`` would take a large motion, whose image is no longer linear."""
    probe_frames: int = 1
    """The probe's motion along each direction: out for this many frames, back through the
    start for twice as many, and out again for as many (so ``4 probe_frames`` a direction)."""
    probes: int = 3
    """How many times the stage may probe: again each time the loop has settled at the last
    probe's fixed point, if the flange has moved since that probe by more than ten times the
    probe's own motion (``probe_rad``, ``probe_m``), so that the Jacobian is measured ever
    closer to the goal (the pose along the weakest image direction can move far for a small
    change of the image)."""
    settle_px: float = 0.02
    """The probe starts once the image law's predicted change of the image is under this per
    frame [px RMS]: the loop has nearly reached the model's fixed point."""
    prior_px: float = 0.001
    """The model's weight after the probe: six pseudo-observations, each moving the image by
    this much RMS per coordinate [px] along one of the model's image directions."""
    residual: float = 0.2
    """The measured Jacobian is used only while the least-squares fit explains the image
    motion since the probe's start to within this fraction (RMS of the misses over RMS of
    the motion). A rendered camera's features carry a pixelisation error of a few hundredths
    of a pixel that changes with the pose, as large as the probe's motions; its fit missed by
    85% in the default rendered run (3% in the ideal one), and the stage keeps the model's
    Jacobian."""
    noise_px: float = 0.02
    """The pixel noise [px], estimated from the pixels' second differences, above which the
    stage does not probe: the probe's small motions would drown (and the fit's ``residual``
    would reject them)."""

    def check(self, prefix="jacobian"):
        for name in ("probe_px", "probe_rad", "probe_m", "settle_px", "prior_px", "residual",
                     "noise_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{prefix}.{name}: must be a positive finite number, got "
                                 f"{value}")
        for name in ("probe_frames", "probes"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{prefix}.{name}: must be a whole number >= 1, got "
                                 f"{value!r}")
        return self


def flange_displacement(X_0, X_1):
    """The flange's small displacement ``[w; v]`` (6,) from pose ``X_0`` to ``X_1`` (4, 4),
    expressed in the frame of ``X_0``: ``v = R_0^T (p_1 - p_0)`` and ``w`` the axis-angle of
    ``R_0^T R_1`` (to first order, the twist of E integrated over the frame)."""
    X_0, X_1 = np.asarray(X_0, dtype=float), np.asarray(X_1, dtype=float)
    return np.array(_displacement([*X_0[:3, :3].ravel(), *X_0[:3, 3]],
                                  [*X_1[:3, :3].ravel(), *X_1[:3, 3]]))


def _displacement(x_0, x_1):
    """:func:`flange_displacement` of two poses stored as 12 values each (the rotation
    row-major, then the position), as a list, in scalar arithmetic (it runs once or twice a
    frame, on 3-vectors)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8, p0, p1, p2 = x_0
    b0, b1, b2, b3, b4, b5, b6, b7, b8, q0, q1, q2 = x_1
    # The skew part of R_d = R_0^T R_1: R_d[i][j] is column i of R_0 dotted with column j of R_1.
    wx = 0.5 * ((a2 * b1 + a5 * b4 + a8 * b7) - (a1 * b2 + a4 * b5 + a7 * b8))
    wy = 0.5 * ((a0 * b2 + a3 * b5 + a6 * b8) - (a2 * b0 + a5 * b3 + a8 * b6))
    wz = 0.5 * ((a1 * b0 + a4 * b3 + a7 * b6) - (a0 * b1 + a3 * b4 + a6 * b7))
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    if s > 1e-12:
        k = math.asin(min(1.0, s)) / s
        wx, wy, wz = wx * k, wy * k, wz * k
    dx, dy, dz = q0 - p0, q1 - p1, q2 - p2
    return [wx, wy, wz, a0 * dx + a3 * dy + a6 * dz, a1 * dx + a4 * dy + a7 * dz,
            a2 * dx + a5 * dy + a8 * dz]


def _stored_displacement(x_0, x_1):
    """:func:`_displacement` of two stored poses (numpy arrays of 12), as a list."""
    return _displacement(x_0.tolist(), x_1.tolist())


def flange_to_camera(R_EC, p_EC):
    """``M`` (6, 6) with ``[v_C; w_C] = M [w_E; v_E]``: the camera's twist (expressed in C)
    from the flange's (expressed in E), for the camera at ``(R_EC, p_EC)`` in E. The inverse of
    eq. (31)'s ``w_E = R_EC w_C``, ``v_E = R_EC v_C - w_E x p_EC``."""
    R_CE = np.asarray(R_EC, dtype=float).T
    x, y, z = np.asarray(p_EC, dtype=float)
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    M = np.zeros((6, 6))
    M[:3, :3] = -R_CE @ skew
    M[:3, 3:] = R_CE
    M[3:, :3] = R_CE
    return M


class JacobianFit:
    """The probe and the measured Jacobian's statistics, one :meth:`update` a frame.

    The memory is one vector ``[held, X_prev (12), p_prev (2N), S_dd (36), S_pd (12N), moved,
    dp_prev (2N), noise_var, probe, B (36), probes, X_probe (12), S_pp, has_d2, d2_prev (2N),
    white_var]``: whether a previous frame
    is held, its flange pose (rotation row-major, then position) and pixels, the sums of
    :mod:`this module <tbz_drake.control.measured_jacobian>`, whether the last frame's image
    motion ``dp_prev`` is held, the estimate of the pixel noise's variance [px^2], the probe's
    frame (0 before it, then counting), its six flange displacements per frame (the columns
    of ``B``), the number of probes so far, the flange's pose where the last one started (as
    ``X_prev``), ``S_pp = sum |dp|^2``, and for the white-noise estimate the last second
    difference (whether it is held, and its value) and the estimate [px^2].

    **The probe.** Once the image law has nearly settled at the model's fixed point, the stage
    moves the flange along six directions in turn, the right singular vectors of the model's
    Jacobian, each scaled to move the image by ``probe_px``: out, back through the start and
    out again, so that each ends where it began and its mean pose is the start. The sums start
    afresh with each probe and take every frame after it; from its end the law uses the
    measured Jacobian. Each probe is symmetric about the start, so the change of the Jacobian
    along it, and the second-order terms of the image motion, cancel to first order.

    **Noise.** With pixel noise the sums are biased: the loop's motion answers the last frame's
    noise, so ``dp`` and ``delta`` correlate through it. The noise is estimated from the second
    differences of the pixels, ``dp - dp_prev``, whose variance is ``6 sigma^2`` per coordinate
    for white noise and nearly zero for the smooth motion of a settling loop; no model enters
    it, so a wrong calibration does not read as noise. Above ``noise_px`` the stage does not
    probe. A probe under noise would not count anyway: its fit misses by more than
    ``residual``.

    **White noise** (:meth:`white_noise_var`, for the image law's damping): a fast motion's
    accelerations read as noise in that estimate (over 1 px while a noise-free arm turns fast).
    Successive second differences of white noise correlate negatively, ``E[d2_k d2_k+1] =
    -4 sigma^2``, and those of a smooth motion positively; so ``-E[d2_k d2_k+1] / 4`` is the
    noise's variance without motion, and less, never more, while the image moves.
    """

    def __init__(self, num_features, params=None):
        self.n = int(num_features)
        self.params = (params or MeasuredJacobianParams()).check()
        n2 = 2 * self.n
        sizes = (("held", 1), ("X", 12), ("p", n2), ("S_dd", 36), ("S_pd", 6 * n2),
                 ("moved", 1), ("dp", n2), ("noise_var", 1), ("probe", 1), ("B", 36),
                 ("probes", 1), ("X_probe", 12),
                 ("S_pp", 1), ("has_d2", 1), ("d2", n2), ("white_var", 1))
        self._at, start = {}, 0
        for name, size in sizes:
            self._at[name] = slice(start, start + size)
            start += size
        self.size = start
        self._noise, self._moved = self._at["noise_var"].start, self._at["moved"].start
        self._probe = self._at["probe"].start
        self._has_d2, self._white = self._at["has_d2"].start, self._at["white_var"].start
        #: The probe's length [frames]: four legs of ``probe_frames`` along each direction.
        self.probe_length = 24 * self.params.probe_frames
        #: The noise estimate's weight on each frame: a time constant of 15 frames.
        self.noise_weight = 1.0 / 15.0

    def initial_memory(self):
        """No frame held, no statistics, no noise seen, no probe yet."""
        return np.zeros(self.size)

    def samples(self, memory):
        """``(S_dd (6, 6), S_pd (2N, 6))`` from the memory."""
        return (memory[self._at["S_dd"]].reshape(6, 6),
                memory[self._at["S_pd"]].reshape(2 * self.n, 6))

    def white_noise_var(self, memory):
        """The variance of the pixels' white noise [px^2] (per coordinate), from successive
        second differences: never above the noise's while the image moves (the class's
        **White noise**)."""
        return max(0.0, float(memory[self._white]))

    def noise_px(self, memory):
        """The estimated pixel noise [px] (standard deviation per coordinate)."""
        return math.sqrt(max(0.0, float(memory[self._noise])))

    def quiet(self, memory):
        """Whether the noise estimate is under ``noise_px``."""
        return memory[self._noise] <= self.params.noise_px ** 2

    def probe_frame(self, memory):
        """0 before the probe, ``1 .. probe_length`` during it, more after it."""
        return int(memory[self._probe])

    def may_probe(self, memory):
        """Whether a probe may start this frame: the noise estimate is under ``noise_px``,
        and there was none yet, or the last one is over for a second, there were fewer than
        ``probes`` so far, and the flange has moved since the last by more than ten times a
        probe's motion."""
        frame = self.probe_frame(memory)
        if not self.quiet(memory):
            return False
        if frame == 0:
            return True
        if frame <= self.probe_length + 30 or memory[self._at["probes"]][0] >= self.params.probes:
            return False
        wx, wy, wz, vx, vy, vz = _stored_displacement(memory[self._at["X_probe"]],
                                                      memory[self._at["X"]])
        return (math.sqrt(wx * wx + wy * wy + wz * wz) > 10.0 * self.params.probe_rad
                or math.sqrt(vx * vx + vy * vy + vz * vz) > 10.0 * self.params.probe_m)

    def fit_residual(self, memory):
        """The fit's misses over the image motion since the probe's start (RMS over RMS; 1
        with no motion): ``sum |dp - J_E delta|^2 / sum |dp|^2`` at the least-squares
        ``J_E = S_pd S_dd^-1``, square-rooted."""
        S_dd, S_pd = self.samples(memory)
        S_pp = float(memory[self._at["S_pp"]][0])
        if not S_pp > 0.0:
            return 1.0
        try:
            # trace(S_pd S_dd^-1 S_pd^T), without the 2N x 2N product
            explained = float((S_pd.T * _linalg.solve(S_dd, S_pd.T)).sum())
        except np.linalg.LinAlgError:
            return 1.0
        return math.sqrt(min(1.0, max(0.0, 1.0 - explained / S_pp)))

    def measured(self, memory):
        """Whether the law uses the measured Jacobian: a probe has ended and the fit explains
        the motion since its start to within ``residual``. Noise fails the second test: a
        probe's motions are hundredths of a pixel. (During a probe the probe's twist replaces
        the law's.)"""
        return (self.probe_frame(memory) > self.probe_length
                and self.fit_residual(memory) < self.params.residual)

    def start_probe(self, memory, J_model):
        """The memory with the probe started from this frame: the sums emptied, and the
        displacements per frame ``B`` from the model ``J_model`` (2N, 6, in the flange's
        coordinates [w_E; v_E])."""
        out = np.array(memory, dtype=float)
        _, sv, Vt = np.linalg.svd(J_model, full_matrices=False)
        # Each leg of probe_frames frames moves the image by probe_px RMS over the features,
        # the flange by at most probe_rad and probe_m.
        q = self.params
        legs = (Vt.T * (q.probe_px * math.sqrt(self.n) / sv))
        scale = np.maximum(np.linalg.norm(legs[:3], axis=0) / q.probe_rad,
                           np.linalg.norm(legs[3:], axis=0) / q.probe_m)
        legs = legs / np.maximum(1.0, scale)
        out[self._at["B"]] = (legs / q.probe_frames).ravel()
        for name in ("S_dd", "S_pd", "S_pp"):
            out[self._at[name]] = 0.0
        out[self._probe] = 1.0
        out[self._at["probes"]] += 1.0
        out[self._at["X_probe"]] = memory[self._at["X"]]
        return out

    def probe_twist(self, memory, period):
        """The flange's twist ``[w_E; v_E]`` (6,) of this probe frame, for frames of
        ``period`` [s], or None out of the probe."""
        frame = self.probe_frame(memory)
        if not 1 <= frame <= self.probe_length:
            return None
        m = self.params.probe_frames
        k, j = divmod(frame - 1, 4 * m)
        sign = 1.0 if (j < m or j >= 3 * m) else -1.0
        return sign * memory[self._at["B"]].reshape(6, 6)[:, k] / period

    def update(self, memory, pixels, X_WE, counts=True):
        """The memory after a frame with all ``pixels`` (2N) visible and the flange at ``X_WE``
        (16, row-major): the noise estimate takes the frame's second difference, the motion
        from the held frame is added to the sums from the probe's start on while ``counts``
        (the caller's: the image law ran since the held frame), the probe's frame counts on,
        and this frame is held for the next. ``pixels`` or ``X_WE`` None drops the
        held frame (a hidden feature, no pose, no estimate). Never raises on finite input."""
        at = self._at
        out = np.array(memory, dtype=float)
        if pixels is not None and X_WE is not None:
            p = np.asarray(pixels, dtype=float)
            X = np.asarray(X_WE, dtype=float).ravel().tolist()
            if not all(map(math.isfinite, [*p.tolist(), *X])):
                pixels = None
        if pixels is None or X_WE is None:
            out[0] = out[self._moved] = out[self._has_d2] = 0.0
            return out
        out[self._moved] = 0.0
        # This frame's pose, stored as the next frame's "last" one: R row-major, then p.
        pose = [*X[0:3], *X[4:7], *X[8:11], X[3], X[7], X[11]]
        out[at["X"]] = pose
        probing = memory[self._probe] >= 1.0
        if probing:
            out[self._probe] = memory[self._probe] + 1.0
        if memory[0] > 0.5:
            dp = p - memory[at["p"]]
            if memory[self._moved] > 0.5 and not 1.0 <= memory[self._probe] <= self.probe_length:
                # The probe's own turns are not noise: the estimate holds through it.
                d2 = dp - memory[at["dp"]]
                a = self.noise_weight
                out[self._noise] = ((1.0 - a) * memory[self._noise]
                                    + a * float(d2.dot(d2)) / (6.0 * len(d2)))
                if memory[self._has_d2] > 0.5:
                    cov = -float(d2.dot(memory[at["d2"]])) / (4.0 * len(d2))
                    out[self._white] = max(0.0, (1.0 - a) * memory[self._white] + a * cov)
                out[at["d2"]], out[self._has_d2] = d2, 1.0
            else:
                out[self._has_d2] = 0.0
            out[at["dp"]], out[self._moved] = dp, 1.0
            if probing and counts:
                delta = np.array(_displacement(memory[at["X"]].tolist(), pose))
                out[at["S_dd"]] += (delta[:, None] * delta).ravel()
                out[at["S_pd"]] += (dp[:, None] * delta).ravel()
                out[at["S_pp"]] += float(dp.dot(dp))
        out[0] = 1.0
        out[at["p"]] = p
        return out

    def jacobian(self, memory, J_model, rows=None):
        """``J_E`` (2N', 6): once :meth:`measured`, :meth:`blend`, else the model
        ``J_model``."""
        return self.blend(memory, J_model, rows) if self.measured(memory) else J_model

    def blend(self, memory, J_model, rows=None):
        """The measured Jacobian blended with the model ``J_model`` (2N', 6, in the flange's
        coordinates) as in :mod:`this module <tbz_drake.control.measured_jacobian>`; ``rows``
        the features in use when they are a subset. Raises ``numpy.linalg.LinAlgError`` for a
        singular model."""
        S_dd, S_pd = self.samples(memory)
        if rows is not None:
            S_pd = S_pd.reshape(self.n, 2, 6)[rows].reshape(-1, 6)
        d2 = self.params.prior_px ** 2 * J_model.shape[0]
        P = d2 * _linalg.inv(J_model.T.dot(J_model))
        return _linalg.solve(S_dd + P, (S_pd + J_model.dot(P)).T).T
