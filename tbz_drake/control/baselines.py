"""Classic baselines beside teach by zooming: image-based (IBVS) and position-based (PBVS)
visual servoing, from exactly the same pixels, desired image and wrong calibration (pure numpy).

* **IBVS** (Chaumette and Hutchinson, "Visual servo control I", 2006): the camera twist
  ``[v_C; w_C] = -lambda L^+ e`` with ``e = m - m*`` the normalised-coordinate error of all the
  points (through ``A_hat``, eq. 11) and ``L`` their stacked interaction matrices, evaluated at
  the current points (:class:`~tbz_drake.control.interaction.AtCurrent`), the desired ones
  (:class:`~tbz_drake.control.interaction.AtDesired`) or the mean of the two
  (:class:`~tbz_drake.control.interaction.AtMean`). Depths are estimated the way the TBZ
  controller does: ``Z*_1 = Z1*_hat`` and the plane's normal give ``Z*_i``, and the
  homography's depth ratios (eq. 22) give ``Z_i``; or, given the target's ``layout``, from the
  layout homographies as the precision stage does
  (:func:`tbz_drake.control.layout.layout_depths`).
* **PBVS** from the same homography decomposition: the rotation ``R_hat_d`` and its error
  ``e_w`` as in eq. (42), and the translation ``t = d* x_h`` of the desired frame's origin in the
  current camera, with ``x_h = (H_n - R_hat_d) n`` (eq. 21) and ``d* = Z1*_hat (n . m*_1)``.
  ``w_C = lambda_w e_w`` and ``v_C = lambda_v t - w_C x t``, which makes ``dt/dt = -lambda_v t``.

* **HBVS** (Benhimane and Malis, "Homography-based 2D visual servoing", ICRA 2006): no
  decomposition. With ``H = A_hat^-1 G A_hat`` scaled to ``det H = 1`` (so that ``H = I`` at the
  goal whatever the calibration, since ``H`` is then similar to the identity) and ``m*_1`` the
  normalised desired image of point 1: ``e_v = (H - I) m*_1``, ``e_w = vex(H - H^T)``,
  ``v_C = lambda_v e_v``, ``w_C = lambda_w e_w``. The signs follow from ``m ~ H m*`` with
  ``H = R_CD + p_CD n^T / d*``: at the goal
  ``de_v/dt = -v_C / Z*_1 + m*_1 (n . v_C) / (3 d*) - w_C x m*_1`` and
  ``de_w/dt = -2 w_C - n x v_C / d*`` (docs/design.md section 11).

All map the camera twist to the end effector with ``R_EC_hat`` alone, as the TBZ laws do
(eqs. 42, 60), and give a zero twist when the features do not fix a homography.
"""

from typing import NamedTuple

import numpy as np

from tbz_drake._checks import finite_array, positive_scalar, rotation_matrix
from tbz_drake.control.estimator import TbzEstimator
from tbz_drake.control.interaction import AtMean, check_interaction, point_interaction_matrix
from tbz_drake.control.layout import layout_depths
from tbz_drake.control.rotation import rotation_error
from tbz_drake.control.translation import translation_error
from tbz_drake.vision.decomposition import depth_ratios


def ibvs_twist(m, m_d, Z, Z_d, lam, interaction=None):
    """Camera twist ``(v_C, w_C)`` of IBVS, ``-lam L^+ (m - m_d)`` (module docstring), with
    ``L`` where ``interaction`` (an :data:`~tbz_drake.control.interaction.Interaction`; None:
    :class:`~tbz_drake.control.interaction.AtMean`) evaluates it."""
    interaction = AtMean() if interaction is None else check_interaction(interaction,
                                                                          "interaction")
    lam = positive_scalar(lam, "lam")
    m = finite_array(m, "m")
    m_d = finite_array(m_d, "m_d", shape=m.shape)
    e = (m[:, :2] - m_d[:, :2]).ravel()
    L = interaction.choose(lambda: point_interaction_matrix(m, Z),
                           lambda: point_interaction_matrix(m_d, Z_d))
    twist = -lam * (np.linalg.pinv(L) @ e)
    return twist[:3], twist[3:]


def vex(S):
    """``(S[2,1], S[0,2], S[1,0])`` of a 3x3 matrix: the vector of its skew part's cross
    product, for a skew ``S = [s]_x``."""
    S = np.asarray(S, dtype=float)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def hbvs_errors(H_hat, m1d):
    """Benhimane and Malis' errors ``(e_v, e_w)`` from an estimated Euclidean homography
    ``H_hat`` (any scale; ``m ~ H_hat m*``) and the normalised desired point ``m1d``."""
    H = finite_array(H_hat, "H_hat", shape=(3, 3))
    det = np.linalg.det(H)
    if not np.isfinite(det) or abs(det) < 1e-12:
        raise ValueError("the homography is singular")
    H = H / np.cbrt(det)
    return (H - np.eye(3)) @ finite_array(m1d, "m1d", shape=(3,)), vex(H - H.T)


def hbvs_twist(H_hat, m1d, lambda_v, lambda_w):
    """Camera twist ``(v_C, w_C)`` of HBVS (module docstring)."""
    e_v, e_w = hbvs_errors(H_hat, m1d)
    return positive_scalar(lambda_v, "lambda_v") * e_v, positive_scalar(lambda_w, "lambda_w") * e_w


def pbvs_twist(H_n, R_hat_d, n, m1d, Z1_star_hat, lambda_v, lambda_w):
    """Camera twist ``(v_C, w_C)`` of PBVS from a decomposed homography (module docstring).

    Returns ``(v_C, w_C, t)`` with ``t`` the estimated translation [m]."""
    H_n = finite_array(H_n, "H_n", shape=(3, 3))
    n = finite_array(n, "n", shape=(3,))
    m1d = finite_array(m1d, "m1d", shape=(3,))
    lambda_v = positive_scalar(lambda_v, "lambda_v")
    lambda_w = positive_scalar(lambda_w, "lambda_w")
    n = n / np.linalg.norm(n)
    d_star = positive_scalar(Z1_star_hat, "Z1_star_hat") * float(n @ m1d)
    t = d_star * ((H_n - R_hat_d) @ n)
    w_C = lambda_w * rotation_error(R_hat_d)
    v_C = lambda_v * t - np.cross(w_C, t)
    return v_C, w_C, t


class BaselineTick(NamedTuple):
    e_w: np.ndarray
    """The TBZ rotation error of the same tick (eq. 39), for comparison."""
    e_v: np.ndarray
    """The TBZ translation error of the same tick (eq. 53), for comparison."""
    image_error: float
    """RMS of ``m - m*`` in normalised coordinates."""
    status: str
    message: str


class LawInput(NamedTuple):
    """What a baseline law sees in one tick (:meth:`LawController.step`)."""

    est: object
    """The TBZ estimate of the tick (:class:`~tbz_drake.control.Estimate`): homography,
    ``R_hat_d``, normal, ``alpha_1``."""
    n: np.ndarray
    """The unit plane normal in use, in the desired frame."""
    p: np.ndarray
    """(N, 2) current pixels."""
    p_star: np.ndarray
    """(N, 2) desired pixels."""
    m: np.ndarray
    """(N, 3) ``A_hat^-1 p`` (eq. 11)."""
    m_d: np.ndarray
    """(N, 3) ``A_hat^-1 p*`` (eq. 13)."""
    rows: object
    """The features' indices when ``p`` is a subset of them (the visible ones), else None."""


class IbvsLaw:
    """IBVS's camera twist ``-lam L^+ (m - m*)`` (module docstring), with ``interaction`` where
    ``L`` is evaluated (an :data:`~tbz_drake.control.interaction.Interaction`; None: the mean)
    and the depths from the homography's depth ratios with the held normal or, given the
    target's ``layout``, from the layout homographies (the precision stage's depths)."""

    def __init__(self, *, Z1_star_hat, gain=1.0, interaction=None, layout=None):
        self.lam = positive_scalar(gain, "gain")
        self.interaction = (AtMean() if interaction is None
                            else check_interaction(interaction, "interaction"))
        self.Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self.layout = None if layout is None else finite_array(layout, "layout",
                                                               shape=(None, 2))

    def _depths(self, x):
        """The current and desired depths (N,) [m] of the tick ``x`` (a :class:`LawInput`)."""
        if self.layout is not None:
            layout = self.layout if x.rows is None else self.layout[x.rows]
            return ((self.Z1_star_hat / x.est.alpha_1) * layout_depths(x.p, layout),
                    self.Z1_star_hat * layout_depths(x.p_star, layout))
        along = x.m_d @ x.n
        alpha = depth_ratios(x.est.H_n, x.m_d)  # Z*_i / Z_i (eq. 22)
        if np.any(along <= 0.0):
            raise ValueError("a point's estimated depth is not positive")
        Z_d = self.Z1_star_hat * float(x.n @ x.m_d[0]) / along
        return Z_d / alpha, Z_d

    def camera_twist(self, x):
        """``(v_C, w_C)``; raises ``ValueError`` when the depths are not defined."""
        Z, Z_d = self._depths(x)
        return ibvs_twist(x.m, x.m_d, Z, Z_d, self.lam, self.interaction)


class PbvsLaw:
    """PBVS's camera twist from the decomposed homography (module docstring)."""

    def __init__(self, *, Z1_star_hat, gain=1.0):
        self.Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self.lambda_v = self.lambda_w = positive_scalar(gain, "gain")

    def camera_twist(self, x):
        """``(v_C, w_C)``; raises ``ValueError`` when the plane is not in front."""
        v_C, w_C, _ = pbvs_twist(x.est.H_n, x.est.R_hat_d, x.n, x.m_d[0], self.Z1_star_hat,
                                 self.lambda_v, self.lambda_w)
        return v_C, w_C


class HbvsLaw:
    """HBVS's camera twist, with no decomposition (module docstring)."""

    def __init__(self, *, gain=1.0):
        self.lambda_v = self.lambda_w = positive_scalar(gain, "gain")

    def camera_twist(self, x):
        """``(v_C, w_C)``; raises ``ValueError`` for a singular homography."""
        return hbvs_twist(x.est.H_n, x.m_d[0], self.lambda_v, self.lambda_w)


class LawController:
    """A baseline law on the TBZ controller's estimate, as a drop-in for
    :class:`~tbz_drake.control.TbzController`'s ``step``.

    The estimate -- homography, ``R_hat_d``, plane normal, depth ratio -- is the TBZ
    controller's, with the same ``A_hat``, ``R_EC_hat`` and ``Z1_star_hat``. ``law`` is any
    object with ``camera_twist(LawInput) -> (v_C, w_C)`` (:class:`IbvsLaw`, :class:`PbvsLaw`,
    :class:`HbvsLaw`) that raises ``ValueError`` where its twist is not defined. The camera twist
    goes to the end effector with ``R_EC_hat`` alone, as in eqs. (42) and (60).
    """

    def __init__(self, law, *, A_hat, R_EC_hat, Z1_star_hat):
        self.law = law
        self.Z1_star_hat = positive_scalar(Z1_star_hat, "Z1_star_hat")
        self._estimator = TbzEstimator(A_hat=A_hat)
        self.R_EC_hat = rotation_matrix(R_EC_hat, "R_EC_hat")
        self._A_hat_inv = np.linalg.inv(self._estimator.A_hat)

    def step(self, p, p_star, rows=None):
        """``(w_E, v_E, BaselineTick)`` for current and desired pixels (N, 2), N >= 4.

        ``rows`` are the features' indices when ``p`` is a subset of them (the visible ones,
        :func:`tbz_drake.control.visibility.select_visible`), for the layout depths."""
        est = self._estimator.estimate(p, p_star)
        p = np.asarray(p, dtype=float)
        p_star = np.asarray(p_star, dtype=float)
        m = np.column_stack([p, np.ones(len(p))]) @ self._A_hat_inv.T
        m_d = np.column_stack([p_star, np.ones(len(p))]) @ self._A_hat_inv.T
        image_error = float(np.sqrt(np.mean((m[:, :2] - m_d[:, :2]) ** 2)))
        zero = np.zeros(3)
        if est.status != "ok":
            return zero, zero, BaselineTick(zero, zero, image_error, est.status, est.message)
        e_w = rotation_error(est.R_hat_d)
        e_v = translation_error(est.m1, est.m1d, est.alpha_1)
        n = est.n / np.linalg.norm(est.n)
        try:
            v_C, w_C = self.law.camera_twist(LawInput(est, n, p, p_star, m, m_d, rows))
        except ValueError as error:
            return zero, zero, BaselineTick(e_w, e_v, image_error, "degenerate", str(error))
        w_E, v_E = self.R_EC_hat @ w_C, self.R_EC_hat @ v_C
        if not (np.all(np.isfinite(w_E)) and np.all(np.isfinite(v_E))):
            return zero, zero, BaselineTick(e_w, e_v, image_error, "degenerate",
                                            "the twist is not finite")
        return w_E, v_E, BaselineTick(e_w, e_v, image_error, "ok", "")
