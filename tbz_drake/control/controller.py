"""One tick of the teach-by-zooming controller: pixels in, end-effector twist out.

The estimate (homography, eq. 18; ``H_hat``, eq. 23; ``R_hat_d``, eqs. 24-25; depth ratio,
eq. 57) is :class:`~tbz_drake.control.estimator.TbzEstimator`'s; this module holds the laws on
it: rotation error (eqs. 38-39) and law (eq. 42), translation error (eq. 53) and law
(eqs. 60-61), and :class:`TbzController`, the estimator and the laws as one call a tick
(docs/design.md section 2).
"""

import math
from dataclasses import dataclass

import numpy as np

from tbz_drake._checks import positive_scalar, rotation_matrix
from tbz_drake.control import _tick
from tbz_drake.control.estimator import STATUS_OK, TbzEstimator, _G_from
from tbz_drake.control.rotation import rotation_error, rotation_law
from tbz_drake.control.translation import translation_error, translation_law

#: Gains in SI units that converge smoothly at about 1/s (docs/design.md section 4.3).
DEFAULT_GAINS = {"lambda_w": 1.0, "k_n0": 1.0, "k_n1": 0.5, "k_n2": 0.5}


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
    """Plane normal in use, in the desired frame (planar rotation), else ``nan``: the normal
    to hold for the next tick."""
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
    """The teach-by-zooming controller of eqs. (42) and (60), one call of :meth:`step` a tick:
    a :class:`~tbz_drake.control.estimator.TbzEstimator` and the two laws. It keeps no state:
    the plane normal held so far goes in and out of :meth:`step`.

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
    rotation, n_prior, fast
        The estimate's (:class:`~tbz_drake.control.estimator.TbzEstimator`): how ``R_hat_d``
        is estimated, the prior plane normal, the scalar kernel.
    """

    def __init__(self, *, A_hat, R_EC_hat, Z1_star_hat, gains=None, rotation=None,
                 n_prior=(0.0, 0.0, 1.0), fast=True):
        self.estimator = TbzEstimator(A_hat=A_hat, rotation=rotation, n_prior=n_prior,
                                      fast=fast)
        self.A_hat = self.estimator.A_hat
        self.R_EC_hat = rotation_matrix(R_EC_hat, "R_EC_hat")
        self.Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self.gains = dict(DEFAULT_GAINS)
        for key, value in (gains or {}).items():
            if key not in DEFAULT_GAINS:
                raise ValueError(f"unknown gain {key!r}; expected one of {sorted(DEFAULT_GAINS)}")
            self.gains[key] = positive_scalar(value, f"gains[{key!r}]")
        self._R_rows = self.R_EC_hat.tolist()

    def step(self, p, p_star, q=None, q_star=None, n_held=None):
        """One tick: current pixels ``p`` and desired pixels ``p_star``, both ``(N, 2)``, N >= 4.

        Point 1 (row 0) drives the translation error. With the vanishing-point rotation, ``q``
        and ``q_star`` are the current and desired vanishing points, ``(M, 2)`` or ``(M, 3)``.
        ``n_held`` is the plane normal held so far (None before the first tick); the
        diagnostics' ``n`` is the one to hold for the next.

        Returns
        -------
        w_E, v_E : (3,) ndarray
            End-effector angular [rad/s] and linear [m/s] velocity in E. Zero when the tick is
            degenerate.
        diagnostics : TickDiagnostics
        """
        estimator = self.estimator
        p, p_star = estimator.checked(p, p_star, q, q_star)
        if estimator.fast:
            raw = estimator.estimate_kernel(p, p_star, n_held)
            if raw is not None:
                return self._laws_kernel(*raw)
        est = estimator.estimate_checked(p, p_star, q, q_star, n_held)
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

    def _laws_kernel(self, R, H_n, n, alpha_1, m1, m1d):
        """Eqs. (38)-(42) and (53)-(61) on floats, from the estimator's kernel output."""
        e_w, w_E, e_v, v_E = tick_laws(R, m1, m1d, alpha_1, self.Z1_star_hat, self._R_rows,
                                       self.gains)
        return np.array(w_E), np.array(v_E), TickDiagnostics(
            np.array(e_w), np.array(e_v), alpha_1, np.array(R), np.array(n), H_n, STATUS_OK, "",
            self.A_hat)
