"""One tick of the teach-by-zooming controller: pixels in, end-effector twist out.

The pipeline is DESIGN.md section 2: homography (eq. 18), estimated Euclidean homography
(eq. 23), rotation estimate (eqs. 24-25), rotation error (eqs. 38-39), depth ratio (eq. 57),
translation error (eq. 53), rotation law (eq. 42) and translation law (eqs. 60-61).
"""

from dataclasses import dataclass

import numpy as np

from tbz_drake._checks import finite_array, positive_scalar, rotation_matrix
from tbz_drake.control.rotation import rotation_error, rotation_law
from tbz_drake.control.translation import translation_error, translation_law
from tbz_drake.vision.camera import check_intrinsics
from tbz_drake.vision.homography import (
    decompose_homography,
    depth_ratios,
    estimate_homography,
    normal_constrained_rotation,
    normalize_by_rotation,
    normalize_homography,
    rotation_from_vanishing_points,
    select_decomposition,
)

#: Gains in SI units that converge smoothly at about 1/s (DESIGN.md section 2, step 9).
DEFAULT_GAINS = {"lambda_w": 1.0, "k_n0": 1.0, "k_n1": 0.5, "k_n2": 0.5}

MODES = ("planar", "vanishing_points")
NORMAL_POLICIES = ("prior", "first", "reestimate")

STATUS_OK = "ok"
STATUS_DEGENERATE = "degenerate"


@dataclass(frozen=True)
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
    G: np.ndarray
    """Projective homography with ``p ~ G p*`` (eq. 18)."""
    status: str
    """``"ok"``, or ``"degenerate"`` when the features do not fix a homography."""
    message: str = ""
    """Why the tick was not ``"ok"``."""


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
        camera took the desired image itself (teach by showing, DESIGN.md 2.4).
    normal_policy : {"prior", "first", "reestimate"}
        Which plane normal the planar mode holds: the prior ``n_prior`` (default; 40/40 in the
        reference sweep of DESIGN.md 2.4), the first tick's decomposition, or a re-decomposition
        whenever ``|x_h| > reestimate_threshold``.
    n_prior : (3,) array_like
        Prior plane normal in the desired frame; ``[0, 0, 1]`` means the target faces the
        desired view, and is invariant under ``A_tilde^-T`` (eq. 27).
    """

    def __init__(self, *, A_hat, R_EC_hat, Z1_star_hat, gains=None, mode="planar",
                 normal_policy="prior", n_prior=(0.0, 0.0, 1.0), reestimate_threshold=0.02):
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
            raise ValueError(f"normal_policy must be one of {NORMAL_POLICIES}, got {normal_policy!r}")
        self.mode = mode
        self.normal_policy = normal_policy
        n_prior = finite_array(n_prior, "n_prior", shape=(3,))
        if np.linalg.norm(n_prior) < 1e-12:
            raise ValueError("n_prior must be non-zero")
        self.n_prior = n_prior / np.linalg.norm(n_prior)
        self.reestimate_threshold = positive_scalar(reestimate_threshold, "reestimate_threshold")
        self._A_hat_inv = np.linalg.inv(self.A_hat)
        self.reset()

    def reset(self):
        """Forget the held plane normal."""
        self._n_held = None

    def _held_normal(self, H_n, m_d):
        if self.normal_policy == "prior":
            return self.n_prior
        need = self._n_held is None
        if self.normal_policy == "reestimate" and not need:
            x_h = H_n - normal_constrained_rotation(H_n, self._n_held)
            need = np.linalg.norm(x_h @ self._n_held) > self.reestimate_threshold
        if need:
            solutions = decompose_homography(H_n)
            prior = self.n_prior if self._n_held is None else self._n_held
            self._n_held = select_decomposition(solutions, m_d, prior).n
        return self._n_held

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
        p = finite_array(p, "p", shape=(None, 2))
        p_star = finite_array(p_star, "p_star", shape=(None, 2))
        if p.shape != p_star.shape:
            raise ValueError(f"p and p_star must have the same shape, got {p.shape} and {p_star.shape}")
        if self.mode == "vanishing_points" and (q is None or q_star is None):
            raise ValueError("vanishing_points mode needs q and q_star")
        try:
            G = estimate_homography(p_star, p)
            m = np.column_stack([p, np.ones(len(p))]) @ self._A_hat_inv.T
            m_d = np.column_stack([p_star, np.ones(len(p))]) @ self._A_hat_inv.T
            H_hat = self._A_hat_inv @ G @ self.A_hat
            if self.mode == "planar":
                H_n = normalize_homography(H_hat)
                n = self._held_normal(H_n, m_d)
                R_hat_d = normal_constrained_rotation(H_n, n)
            else:
                R_hat_d = rotation_from_vanishing_points(q_star, q, self.A_hat)
                H_n = normalize_by_rotation(H_hat, R_hat_d)
                n = np.full(3, np.nan)
            alpha_1 = float(depth_ratios(H_n, m_d[:1])[0])
        except ValueError as error:
            zero = np.zeros(3)
            diag = TickDiagnostics(zero, zero, float("nan"), np.full((3, 3), np.nan),
                                   np.full(3, np.nan), np.full((3, 3), np.nan),
                                   STATUS_DEGENERATE, str(error))
            return zero, zero, diag
        e_w = rotation_error(R_hat_d)
        e_v = translation_error(m[0], m_d[0], alpha_1)
        Z1_hat = self.Z1_star_hat / alpha_1
        g = self.gains
        w_E = rotation_law(e_w, self.R_EC_hat, g["lambda_w"])
        v_E = translation_law(e_v, m[0], Z1_hat, self.R_EC_hat, g["k_n0"], g["k_n1"], g["k_n2"])
        return w_E, v_E, TickDiagnostics(e_w, e_v, alpha_1, R_hat_d, n, G, STATUS_OK)
