"""One tick of the teach-by-zooming controller: pixels in, end-effector twist out.

The pipeline is docs/design.md section 2: homography (eq. 18), estimated Euclidean homography
(eq. 23), rotation estimate (eqs. 24-25), rotation error (eqs. 38-39), depth ratio (eq. 57),
translation error (eq. 53), rotation law (eq. 42) and translation law (eqs. 60-61).
"""

import math
from dataclasses import dataclass

import numpy as np

from tbz_drake._checks import finite_array, positive_scalar, rotation_matrix
from tbz_drake.control import _tick
from tbz_drake.control.rotation import rotation_error, rotation_law
from tbz_drake.control.translation import translation_error, translation_law
from tbz_drake.control.visibility import features_for_tick
from tbz_drake.signals import STATUS, is_yes, yes_flags
from tbz_drake.vision.camera import check_intrinsics
from tbz_drake.vision.decomposition import (
    decompose_homography,
    depth_ratios,
    normal_constrained_rotation,
    normalize_by_rotation,
    normalize_homography,
    normalize_in_plane,
    rotation_from_vanishing_points,
    select_decomposition,
)
from tbz_drake.vision.homography import estimate_homography, fast_homography

#: Gains in SI units that converge smoothly at about 1/s (docs/design.md section 4.3).
DEFAULT_GAINS = {"lambda_w": 1.0, "k_n0": 1.0, "k_n1": 0.5, "k_n2": 0.5}

MODES = ("planar", "vanishing_points")
NORMAL_POLICIES = ("prior", "first", "reestimate")

STATUS_OK = "ok"
STATUS_DEGENERATE = "degenerate"


def rotation_tick(R, R_EC_rows, lambda_w):
    """``(e_w, w_E)`` as lists: eqs. (38)-(42) on floats for the rotation estimate ``R`` (rows,
    eq. 25) and ``R_EC_hat`` (rows), unchecked."""
    rotation = _tick.rotation_command(R, R_EC_rows, lambda_w)
    if rotation is None:  # theta near pi: the general angle-axis
        e_w = rotation_error(np.array(R)).tolist()
        rotation = e_w, _tick.rotate(R_EC_rows, e_w, lambda_w)
    return rotation


def translation_tick(m1, m1d, alpha_1, Z1_star, R_EC_rows, gains, scale=1.0):
    """``(e_v, v_E)`` as lists: eqs. (53)-(61) on floats for point 1's normalised coordinates
    ``m1``, ``m1d`` (eqs. 11, 13), its depth ratio ``alpha_1 > 0`` (eq. 57), the desired depth
    ``Z1_star`` [m] (eq. 59) and ``R_EC_hat`` (rows), unchecked; ``v_E`` is scaled by
    ``scale`` (the adaptive depth's caution). A depth ratio or depth that is not positive
    (no estimate can give one) commands nothing: zeros."""
    if not (alpha_1 > 0.0 and Z1_star > 0.0 and math.isfinite(alpha_1 * Z1_star)):
        return [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    e_v, v_E = _tick.translation_command(m1, m1d, alpha_1, Z1_star, R_EC_rows, gains["k_n0"],
                                         gains["k_n1"], gains["k_n2"])
    return e_v, [scale * v for v in v_E]


def tick_laws(R, m1, m1d, alpha_1, Z1_star, R_EC_rows, gains, scale=1.0):
    """The laws of one tick on floats, ``(e_w, w_E, e_v, v_E)`` as lists:
    :func:`rotation_tick` and :func:`translation_tick`, the one implementation that the
    separate law systems, the fused tick and :meth:`TbzController.step` share; ``gains`` as
    :data:`DEFAULT_GAINS`."""
    e_w, w_E = rotation_tick(R, R_EC_rows, gains["lambda_w"])
    e_v, v_E = translation_tick(m1, m1d, alpha_1, Z1_star, R_EC_rows, gains, scale)
    return e_w, w_E, e_v, v_E


def _G_from(H_n, A_hat):
    """``G = A_hat H_n A_hat^-1`` (eq. 23 inverted), unit Frobenius norm, ``G[2, 2] >= 0``."""
    if A_hat is None:
        return np.full((3, 3), np.nan)
    G = A_hat @ np.linalg.solve(A_hat.T, np.asarray(H_n).T).T
    return G / math.copysign(np.linalg.norm(G), G[2, 2])


@dataclass(slots=True)
class Estimate:
    """The estimation half of a tick (:meth:`TbzController.estimate`)."""

    R_hat_d: np.ndarray
    """Rotation estimate (eq. 25)."""
    alpha_1: float
    """Depth ratio ``Z1* / Z1`` of point 1 (eq. 57)."""
    n: np.ndarray
    """Plane normal in use, in the desired frame (planar mode), else ``nan``."""
    H_n: np.ndarray
    """Normalised estimated Euclidean homography ``A_hat^-1 G A_hat`` (eq. 23)."""
    status: str
    """``"ok"``, or ``"degenerate"`` when the features do not fix a homography."""
    message: str
    """Why the estimate was not ``"ok"``."""
    m1: np.ndarray
    """``A_hat^-1 p_1`` (eq. 11)."""
    m1d: np.ndarray
    """``A_hat^-1 p*_1`` (eq. 13)."""
    A_hat: np.ndarray = None

    @property
    def G(self):
        """Projective homography with ``p ~ G p*`` (eq. 18)."""
        return _G_from(self.H_n, self.A_hat)


@dataclass(slots=True)
class TickDiagnostics:
    """What one controller tick computed besides the twist."""

    e_w: np.ndarray
    """Estimated rotation error ``u_hat theta`` (eq. 38) [rad]."""
    e_v: np.ndarray
    """Estimated translation error (eq. 53) [1]."""
    alpha_1: float
    """Depth ratio ``Z1* / Z1`` of point 1 (eq. 57)."""
    R_hat_d: np.ndarray
    """Rotation estimate (eq. 25)."""
    n: np.ndarray
    """Plane normal in use, in the desired frame (planar mode), else ``nan``."""
    H_n: np.ndarray
    """Normalised estimated Euclidean homography ``A_hat^-1 G A_hat`` (eq. 23)."""
    status: str
    """``"ok"``, or ``"degenerate"`` when the features do not fix a homography."""
    message: str = ""
    """Why the tick was not ``"ok"``."""
    A_hat: np.ndarray = None
    """The intrinsics that turn ``H_n`` back into ``G``."""

    @property
    def G(self):
        """Projective homography with ``p ~ G p*`` (eq. 18), unit Frobenius norm,
        ``G[2,2] >= 0``."""
        return _G_from(self.H_n, self.A_hat)


class TbzController:
    """The teach-by-zooming controller of eqs. (42) and (60), one call of :meth:`step` a tick.

    Parameters
    ----------
    A_hat : (3, 3) array_like
        Best-guess intrinsics of the on-board camera (eq. 11), used on both images (eq. 13).
    R_EC_hat : (3, 3) array_like
        Best-guess camera orientation in the end-effector frame (the paper's ``R_r_hat^T``).
    Z1_star_hat : float
        Best-guess depth of point 1 at the desired pose [m] (eq. 59).
    gains : dict, optional
        ``lambda_w`` [1/s], ``k_n0`` [m^2/s], ``k_n1``, ``k_n2`` [1/s]; missing keys take
        :data:`DEFAULT_GAINS`.
    mode : {"planar", "vanishing_points"}
        How ``R_hat_d`` is estimated. ``"vanishing_points"`` is valid only when the on-board
        camera took the desired image itself (teach by showing, docs/design.md section 2.4).
    normal_policy : {"prior", "first", "reestimate"}
        Which plane normal the planar mode holds: the prior ``n_prior`` (default; 40/40 in the
        sweep of docs/design.md section 4.2), the first tick's decomposition, or a re-decomposition
        whenever ``|x_h| > reestimate_threshold``.
    n_prior : (3,) array_like
        Prior plane normal in the desired frame; ``[0, 0, 1]`` means the target faces the
        desired view, and is invariant under ``A_tilde^-T`` (eq. 27).
    reestimate_threshold : float
        ``|x_h . n|`` above which the ``"reestimate"`` policy decomposes again.
    fast : bool
        With 4 points in planar mode, run the tick on the closed-form scalar kernel of
        :mod:`tbz_drake.control._tick` (about 20x faster than the numpy path, and equal to it
        within 1e-9, as the tests check). ``False`` always takes the numpy path.
    """

    def __init__(self, *, A_hat, R_EC_hat, Z1_star_hat, gains=None, mode="planar",
                 normal_policy="prior", n_prior=(0.0, 0.0, 1.0), reestimate_threshold=0.02,
                 fast=True):
        self.A_hat = check_intrinsics(A_hat, "A_hat")
        self.R_EC_hat = rotation_matrix(R_EC_hat, "R_EC_hat")
        self.Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self.gains = dict(DEFAULT_GAINS)
        for key, value in (gains or {}).items():
            if key not in DEFAULT_GAINS:
                raise ValueError(f"unknown gain {key!r}; expected one of {sorted(DEFAULT_GAINS)}")
            self.gains[key] = positive_scalar(value, f"gains[{key!r}]")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if normal_policy not in NORMAL_POLICIES:
            raise ValueError(f"normal_policy must be one of {NORMAL_POLICIES}, got "
                             f"{normal_policy!r}")
        self.mode = mode
        self.normal_policy = normal_policy
        n_prior = finite_array(n_prior, "n_prior", shape=(3,))
        if np.linalg.norm(n_prior) < 1e-12:
            raise ValueError("n_prior must be non-zero")
        self.n_prior = n_prior / np.linalg.norm(n_prior)
        self.reestimate_threshold = positive_scalar(reestimate_threshold, "reestimate_threshold")
        self._A_hat_inv = np.linalg.inv(self.A_hat)
        self.fast = bool(fast)
        self._A_inv_rows = self._A_hat_inv[:2].tolist()
        self._R_rows = self.R_EC_hat.tolist()
        self._n_prior_list = self.n_prior.tolist()
        self._prior_basis = _tick.plane_basis(self._n_prior_list)
        self.reset()

    def reset(self):
        """Forget the held plane normal (of :meth:`step`)."""
        self._n_held = None

    def held_normal(self, H_n, m_d, n_held=None):
        """The plane normal a tick uses, in the desired frame (docs/design.md section 2.4):
        the prior for ``normal_policy "prior"``; otherwise ``n_held`` (the normal held so far,
        ``None`` before the first), decomposed anew when there is none yet or, for
        ``"reestimate"``, when ``|x_h . n|`` exceeds the threshold. Raises ``ValueError``
        when it must decompose and no solution keeps every point in front."""
        if self.normal_policy == "prior":
            return self.n_prior
        need = n_held is None
        if self.normal_policy == "reestimate" and not need:
            x_h = H_n - normal_constrained_rotation(H_n, n_held)
            need = np.linalg.norm(x_h @ n_held) > self.reestimate_threshold
        if need:
            solutions = decompose_homography(H_n)
            prior = self.n_prior if n_held is None else n_held
            try:
                return select_decomposition(solutions, m_d, prior).n
            except ValueError:
                # No solution keeps every point in front (a wrong calibration can do this on
                # a tilted plane): keep the normal held so far; with none, the tick is
                # degenerate.
                if n_held is None:
                    raise
        return np.asarray(n_held, dtype=float)

    def _checked(self, p, p_star, q, q_star):
        p = np.asarray(p, dtype=float)
        p_star = np.asarray(p_star, dtype=float)
        if p.shape != p_star.shape or p.ndim != 2 or p.shape[1] != 2:
            finite_array(p, "p", shape=(None, 2))
            finite_array(p_star, "p_star", shape=(None, 2))
            raise ValueError(f"p and p_star must have the same shape, got {p.shape} and "
                             f"{p_star.shape}")
        if len(p) < 4:
            raise ValueError(f"p and p_star need at least 4 points, got {len(p)}")
        if self.mode == "vanishing_points" and (q is None or q_star is None):
            raise ValueError("vanishing_points mode needs q and q_star")
        return p, p_star

    def _kernel_applies(self, p):
        return self.fast and self.mode == "planar"

    def estimate(self, p, p_star, q=None, q_star=None, n_held=None):
        """The estimation half of a tick: homography (eq. 18), ``H_hat`` (eq. 23), ``R_hat_d``
        (eq. 25) and ``alpha_1`` (eq. 57), with no control law. Arguments as :meth:`step`;
        ``n_held`` is the plane normal held so far (:meth:`held_normal`; ``None`` before the
        first, and unused with the ``"prior"`` policy). This call keeps no state.

        Returns an :class:`Estimate`; its ``n`` is the normal to hold from now on, and its
        ``status`` is ``"degenerate"`` when the features do not fix a homography.
        """
        p, p_star = self._checked(p, p_star, q, q_star)
        if self._kernel_applies(p):
            raw = self._estimate_kernel(p, p_star, n_held)
            if raw is not None:
                R, H_n, n, alpha_1, m1, m1d = raw
                return Estimate(np.array(R), alpha_1, np.array(n), np.array(H_n), STATUS_OK, "",
                                np.array(m1), np.array(m1d), self.A_hat)
        return self._estimate_numpy(p, p_star, q, q_star, n_held)

    def step(self, p, p_star, q=None, q_star=None):
        """One tick: current pixels ``p`` and desired pixels ``p_star``, both ``(N, 2)``, N >= 4.

        Point 1 (row 0) drives the translation error. In ``"vanishing_points"`` mode, ``q`` and
        ``q_star`` are the current and desired vanishing points, ``(M, 2)`` or ``(M, 3)``.

        Returns
        -------
        w_E, v_E : (3,) ndarray
            End-effector angular [rad/s] and linear [m/s] velocity in E. Zero when the tick is
            degenerate.
        diagnostics : TickDiagnostics
        """
        p, p_star = self._checked(p, p_star, q, q_star)
        if self._kernel_applies(p):
            raw = self._estimate_kernel(p, p_star, self._n_held)
            if raw is not None:
                self._hold(raw[2])
                return self._laws_kernel(*raw)
        est = self._estimate_numpy(p, p_star, q, q_star, self._n_held)
        if est.status == STATUS_OK:
            self._hold(est.n)
        if est.status != STATUS_OK:
            return np.zeros(3), np.zeros(3), TickDiagnostics(
                np.zeros(3), np.zeros(3), est.alpha_1, est.R_hat_d, est.n, est.H_n, est.status,
                est.message)
        e_w = rotation_error(est.R_hat_d)
        e_v = translation_error(est.m1, est.m1d, est.alpha_1)
        g = self.gains
        w_E = rotation_law(e_w, self.R_EC_hat, g["lambda_w"])
        v_E = translation_law(e_v, est.m1, self.Z1_star_hat / est.alpha_1, self.R_EC_hat,
                              g["k_n0"], g["k_n1"], g["k_n2"])
        return w_E, v_E, TickDiagnostics(e_w, e_v, est.alpha_1, est.R_hat_d, est.n, est.H_n,
                                         STATUS_OK, "", self.A_hat)

    def _hold(self, n):
        """Hold ``n`` for :meth:`step`'s next tick (a policy other than the prior)."""
        if self.normal_policy != "prior" and self.mode == "planar":
            self._n_held = np.asarray(n, dtype=float)

    def _estimate_kernel(self, p, p_star, n_held=None):
        """The planar estimate on :mod:`_tick` as lists ``(R, H_n, n, alpha_1, m1, m1d)``; None
        sends the tick to the numpy path. 4 points: the closed-form homography; more:
        :func:`~tbz_drake.vision.homography.fast_homography`, then the same closed forms."""
        if len(p) != 4:
            return self._estimate_kernel_n(p, p_star, n_held)
        (u0, v0), (u1, v1), (u2, v2), (u3, v3) = p.tolist()
        (s0, t0), (s1, t1), (s2, t2), (s3, t3) = p_star.tolist()
        if not math.isfinite(u0 + v0 + u1 + v1 + u2 + v2 + u3 + v3
                             + s0 + t0 + s1 + t1 + s2 + t2 + s3 + t3):
            return None
        (a, b, c), (_, d, e) = self._A_inv_rows
        m = [[a * u0 + b * v0 + c, d * v0 + e, 1.0], [a * u1 + b * v1 + c, d * v1 + e, 1.0],
             [a * u2 + b * v2 + c, d * v2 + e, 1.0], [a * u3 + b * v3 + c, d * v3 + e, 1.0]]
        m_d = [[a * s0 + b * t0 + c, d * t0 + e, 1.0], [a * s1 + b * t1 + c, d * t1 + e, 1.0],
               [a * s2 + b * t2 + c, d * t2 + e, 1.0], [a * s3 + b * t3 + c, d * t3 + e, 1.0]]
        H = _tick.four_point_homography(m_d, m)
        return self._finish_kernel(H, m[0], m_d[0], m_d, n_held)

    def _estimate_kernel_n(self, p, p_star, n_held=None):
        """:meth:`_estimate_kernel` for N > 4 points."""
        G = fast_homography(p_star, p)
        if G is None:
            return None
        H = (self._A_hat_inv @ G @ self.A_hat).tolist()
        (a, b, c), (_, d, e) = self._A_inv_rows
        (u, v), (s_, t) = p[0].tolist(), p_star[0].tolist()
        m1 = [a * u + b * v + c, d * v + e, 1.0]
        m1d = [a * s_ + b * t + c, d * t + e, 1.0]
        m_d = None
        if self.normal_policy != "prior":
            m_d = np.column_stack([p_star, np.ones(len(p_star))]) @ self._A_hat_inv.T
        return self._finish_kernel(H, m1, m1d, m_d, n_held)

    def _finish_kernel(self, H, m1, m1d, m_d, n_held=None):
        """The rest of the kernel's estimate from ``H`` (normalised coordinates, desired to
        current): normalisation, the held normal, the rotation and ``alpha_1``."""
        H_n = None if H is None else _tick.normalize(H)
        if H_n is None:
            return None
        if self.normal_policy == "prior":
            n, basis = self._n_prior_list, self._prior_basis
        else:
            try:
                n = self.held_normal(np.array(H_n), np.array(m_d), n_held).tolist()
            except ValueError:
                return None  # the numpy path reports it as a degenerate tick
            basis = _tick.plane_basis(n)
        R, scale = _tick.normal_constrained_rotation(H_n, n, basis)
        H_n = [[h / scale for h in row] for row in H_n]
        h = H_n[2]
        depth = h[0] * m1d[0] + h[1] * m1d[1] + h[2]
        if depth <= 0.0:
            return None
        return R, H_n, n, 1.0 / depth, m1, m1d

    def _laws_kernel(self, R, H_n, n, alpha_1, m1, m1d):
        """Eqs. (38)-(42) and (53)-(61) on floats, from :meth:`_estimate_kernel`'s output."""
        e_w, w_E, e_v, v_E = tick_laws(R, m1, m1d, alpha_1, self.Z1_star_hat, self._R_rows,
                                       self.gains)
        return np.array(w_E), np.array(v_E), TickDiagnostics(
            np.array(e_w), np.array(e_v), alpha_1, np.array(R), np.array(n), H_n, STATUS_OK, "",
            self.A_hat)

    def estimate_frame(self, pixels, valid, p_star, recorded, q=None, q_star=None,
                       n_held=None):
        """One frame's estimate from the loop's flattened signals: ``(status code, Estimate or
        None, features in use)``. ``pixels``, ``p_star`` (2N), ``valid`` (N) flags,
        ``recorded`` the recorder's yes/no; ``q``, ``q_star`` (3M) the vanishing points in
        that mode; ``n_held`` as in :meth:`estimate`. The code is a
        :data:`~tbz_drake.signals.STATUS` value; with more than 4 features the visible ones
        are used (:func:`~tbz_drake.control.visibility.features_for_tick`). Keeps no state and
        never raises on finite input of matching sizes."""
        return self.estimate_frame_and_features(pixels, valid, p_star, recorded, q, q_star,
                                                n_held)[:3]

    def estimate_frame_and_features(self, pixels, valid, p_star, recorded, q=None, q_star=None,
                                    n_held=None):
        """:meth:`estimate_frame`, and fourth the features it ran on, ``(rows, p, p_star)`` of
        :func:`~tbz_drake.control.visibility.features_for_tick` (None when it did not run), so
        that a later stage of the same tick need not select them again."""
        if not is_yes(recorded):
            return STATUS["waiting_for_desired_image"], None, 0, None
        p = np.asarray(pixels, dtype=float).reshape(-1, 2)
        p_star = np.asarray(p_star, dtype=float).reshape(-1, 2)
        use = features_for_tick(p, p_star, valid)
        if isinstance(use, str):
            return STATUS[use], None, 0, None
        if q is not None:
            q, q_star = np.reshape(q, (-1, 3)), np.reshape(q_star, (-1, 3))
        est = self.estimate(use[1], use[2], q, q_star, n_held=n_held)
        if est.status != STATUS_OK:
            return STATUS["degenerate"], est, 0, None
        return STATUS["ok"], est, int(yes_flags(valid).sum()), use

    def _estimate_numpy(self, p, p_star, q, q_star, n_held=None):
        """The general estimate: any N >= 4, both modes, exact error messages."""
        finite_array(p, "p")
        finite_array(p_star, "p_star")
        m = np.column_stack([p, np.ones(len(p))]) @ self._A_hat_inv.T
        m_d = np.column_stack([p_star, np.ones(len(p))]) @ self._A_hat_inv.T
        try:
            H_hat = self._A_hat_inv @ estimate_homography(p_star, p) @ self.A_hat
            if self.mode == "planar":
                H_n = normalize_homography(H_hat)
                n = self.held_normal(H_n, m_d, n_held)
                R_hat_d = normal_constrained_rotation(H_n, n)
                H_n = normalize_in_plane(H_n, n)
            else:
                R_hat_d = rotation_from_vanishing_points(q_star, q, self.A_hat)
                H_n = normalize_by_rotation(H_hat, R_hat_d)
                n = np.full(3, np.nan)
            alpha_1 = float(depth_ratios(H_n, m_d[:1])[0])
        except ValueError as error:
            nan3 = np.full((3, 3), np.nan)
            return Estimate(nan3, float("nan"), np.full(3, np.nan), nan3, STATUS_DEGENERATE,
                            str(error), m[0], m_d[0])
        return Estimate(R_hat_d, alpha_1, n, H_n, STATUS_OK, "", m[0], m_d[0], self.A_hat)
