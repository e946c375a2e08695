"""The estimation half of a teach-by-zooming tick (pure numpy): pixels in, the rotation estimate,
the depth ratio and the plane normal out, with no control law.

The pipeline is docs/design.md section 2: homography (eq. 18), estimated Euclidean homography
(eq. 23), rotation estimate (eqs. 24-25) and depth ratio (eq. 57). The rotation comes from the
target's plane (:class:`PlanarRotation`, with a plane normal chosen by one of
:data:`~tbz_drake.control.normals.NormalPolicy`) or from vanishing points
(:class:`VanishingPointRotation`).
"""

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from tbz_drake._checks import finite_array
from tbz_drake.control import _tick
from tbz_drake.control.normals import (
    FirstNormal,
    NormalPolicy,
    PriorNormal,
    ReestimatedNormal,
)
from tbz_drake.control.visibility import features_for_tick
from tbz_drake.signals import STATUS, count_yes, is_yes
from tbz_drake.vision.camera import check_intrinsics
from tbz_drake.vision.decomposition import (
    depth_ratios,
    normal_constrained_rotation,
    normalize_by_rotation,
    normalize_homography,
    normalize_in_plane,
    rotation_from_vanishing_points,
)
from tbz_drake.vision.homography import estimate_homography, fast_homography

STATUS_OK = "ok"
STATUS_DEGENERATE = "degenerate"


@dataclass
class PlanarRotation:
    """The rotation from the homography of the target's plane (eqs. 24-25), with the plane
    normal that ``normal`` holds (docs/design.md section 2.4)."""

    normal: NormalPolicy = field(default_factory=PriorNormal)
    """Which normal to hold: ``!PriorNormal {}`` (``[0, 0, 1]``, the target roughly facing
    the desired view; 40/40 in the sweep of docs/design.md section 4.2), ``!FirstNormal {}``
    (the first frame's decomposition) or ``!ReestimatedNormal {threshold: 0.02}`` (decomposed
    again whenever ``|x_h . n|`` exceeds the threshold)."""

    #: Whether a tick needs the vanishing points ``q``, ``q_star``.
    needs_vanishing_points: ClassVar[bool] = False
    #: Whether the closed-form scalar kernel of :mod:`tbz_drake.control._tick` applies.
    has_kernel: ClassVar[bool] = True

    def validate(self, name):
        """Raise ``ValueError`` naming ``name`` for a ``normal`` that is not a
        :data:`NormalPolicy` or whose fields are invalid."""
        if not isinstance(self.normal, (PriorNormal, FirstNormal, ReestimatedNormal)):
            raise ValueError(f"{name}.normal: must be !PriorNormal {{}}, !FirstNormal {{}} or "
                             f"!ReestimatedNormal {{threshold}}, got {self.normal!r}")
        self.normal.check(f"{name}.normal")

    def solve(self, H_hat, m_d, q, q_star, A_hat, n_held, n_prior):
        """``(R_hat_d, H_n, n)``: the normalised homography (eq. 24), the held normal and the
        rotation it constrains (eq. 25). Raises ``ValueError`` for a degenerate homography."""
        H_n = normalize_homography(H_hat)
        n = self.normal.held_normal(H_n, m_d, n_held, n_prior)
        return normal_constrained_rotation(H_n, n), normalize_in_plane(H_n, n), n


@dataclass
class VanishingPointRotation:
    """The rotation from the vanishing points of a rig of bars (the paper's Section 3), valid
    only when the on-board camera took the desired image itself (teach by showing)."""

    needs_vanishing_points: ClassVar[bool] = True
    has_kernel: ClassVar[bool] = False

    def validate(self, name):
        """Nothing to check."""

    def solve(self, H_hat, m_d, q, q_star, A_hat, n_held, n_prior):
        """``(R_hat_d, H_n, n)``: the rotation between the vanishing points, the homography
        normalised by it, and no normal (``nan``). Raises ``ValueError`` when the vanishing
        points do not fix a rotation."""
        R_hat_d = rotation_from_vanishing_points(q_star, q, A_hat)
        return R_hat_d, normalize_by_rotation(H_hat, R_hat_d), np.full(3, np.nan)


def check_directions(rotation, num_directions):
    """Raise ``ValueError`` unless ``num_directions`` vanishing points (a system's input ports)
    are what ``rotation`` needs: some for the vanishing-point rotation, none for the planar
    one."""
    if bool(num_directions) != rotation.needs_vanishing_points:
        raise ValueError(f"num_directions: {type(rotation).__name__} needs "
                         f"{'some' if rotation.needs_vanishing_points else 'none'}, got "
                         f"{num_directions}")


def _G_from(H_n, A_hat):
    """``G = A_hat H_n A_hat^-1`` (eq. 23 inverted), unit Frobenius norm, ``G[2, 2] >= 0``."""
    if A_hat is None:
        return np.full((3, 3), np.nan)
    G = A_hat @ np.linalg.solve(A_hat.T, np.asarray(H_n).T).T
    return G / math.copysign(np.linalg.norm(G), G[2, 2])


@dataclass(slots=True)
class Estimate:
    """The estimation half of a tick (:meth:`TbzEstimator.estimate`)."""

    R_hat_d: np.ndarray
    """Rotation estimate (eq. 25)."""
    alpha_1: float
    """Depth ratio ``Z1* / Z1`` of point 1 (eq. 57)."""
    n: np.ndarray
    """Plane normal in use, in the desired frame (planar rotation), else ``nan``: the normal
    to hold from now on."""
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
    lists: tuple = None
    """``(R_hat_d, H_n, n, m1, m1d)`` as the nested lists the fast path computed them in (None
    from the numpy path): the fused tick reads these, not the arrays."""

    @property
    def G(self):
        """Projective homography with ``p ~ G p*`` (eq. 18)."""
        return _G_from(self.H_n, self.A_hat)


class TbzEstimator:
    """The estimation half of the teach-by-zooming tick: homography (eq. 18), ``H_hat``
    (eq. 23), ``R_hat_d`` (eq. 25) and ``alpha_1`` (eq. 57). It keeps no state: the normal held
    so far goes in and out of each call.

    Parameters
    ----------
    A_hat : (3, 3) array_like
        Best-guess intrinsics of the on-board camera (eq. 11), used on both images (eq. 13).
    rotation : PlanarRotation or VanishingPointRotation, optional
        How ``R_hat_d`` is estimated (default: :class:`PlanarRotation` with the prior normal).
        :class:`VanishingPointRotation` is valid only when the on-board camera took the desired
        image itself (teach by showing, docs/design.md section 2.4).
    n_prior : (3,) array_like
        Prior plane normal in the desired frame; ``[0, 0, 1]`` means the target faces the
        desired view, and is invariant under ``A_tilde^-T`` (eq. 27).
    fast : bool
        With 4 points and the planar rotation, run the estimate on the closed-form scalar
        kernel of :mod:`tbz_drake.control._tick` (about 20x faster than the numpy path, and
        equal to it within 1e-9, as the tests check). ``False`` always takes the numpy path.
    """

    def __init__(self, *, A_hat, rotation=None, n_prior=(0.0, 0.0, 1.0), fast=True):
        self.A_hat = check_intrinsics(A_hat, "A_hat")
        self.rotation = PlanarRotation() if rotation is None else rotation
        if not isinstance(self.rotation, (PlanarRotation, VanishingPointRotation)):
            raise ValueError("rotation: must be a PlanarRotation or a VanishingPointRotation, "
                             f"got {self.rotation!r}")
        self.rotation.validate("rotation")
        n_prior = finite_array(n_prior, "n_prior", shape=(3,))
        if np.linalg.norm(n_prior) < 1e-12:
            raise ValueError("n_prior must be non-zero")
        self.n_prior = n_prior / np.linalg.norm(n_prior)
        self._A_hat_inv = np.linalg.inv(self.A_hat)
        self.fast = bool(fast) and self.rotation.has_kernel
        self._A_inv_rows = self._A_hat_inv[:2].tolist()
        self._n_prior_list = self.n_prior.tolist()
        self._prior_basis = _tick.plane_basis(self._n_prior_list)

    def held_normal(self, H_n, m_d, n_held=None):
        """The plane normal a tick uses, in the desired frame (docs/design.md section 2.4), as
        the planar rotation's ``normal`` chooses it from ``n_held`` (the normal held so far,
        ``None`` before the first). Raises ``ValueError`` when it must decompose and no
        solution keeps every point in front."""
        return self.rotation.normal.held_normal(H_n, m_d, n_held, self.n_prior)

    def checked(self, p, p_star, q, q_star):
        """``p``, ``p_star`` as float arrays (N, 2), N >= 4; ``ValueError`` naming what is
        wrong otherwise."""
        p = np.asarray(p, dtype=float)
        p_star = np.asarray(p_star, dtype=float)
        if p.shape != p_star.shape or p.ndim != 2 or p.shape[1] != 2:
            finite_array(p, "p", shape=(None, 2))
            finite_array(p_star, "p_star", shape=(None, 2))
            raise ValueError(f"p and p_star must have the same shape, got {p.shape} and "
                             f"{p_star.shape}")
        if len(p) < 4:
            raise ValueError(f"p and p_star need at least 4 points, got {len(p)}")
        if self.rotation.needs_vanishing_points and (q is None or q_star is None):
            raise ValueError("the vanishing-point rotation needs q and q_star")
        return p, p_star

    def estimate(self, p, p_star, q=None, q_star=None, n_held=None):
        """The estimate of one tick: current pixels ``p`` and desired pixels ``p_star``, both
        ``(N, 2)``, N >= 4 (point 1 is row 0); ``q``, ``q_star`` the current and desired
        vanishing points, ``(M, 2)`` or ``(M, 3)``, for the vanishing-point rotation;
        ``n_held`` the plane normal held so far (:meth:`held_normal`; ``None`` before the
        first). Returns an :class:`Estimate`; its ``n`` is the normal to hold from now on, and
        its ``status`` is ``"degenerate"`` when the features do not fix a homography."""
        p, p_star = self.checked(p, p_star, q, q_star)
        return self.estimate_checked(p, p_star, q, q_star, n_held)

    def estimate_checked(self, p, p_star, q=None, q_star=None, n_held=None):
        """:meth:`estimate` of :meth:`checked` input."""
        if self.fast:
            raw = self.estimate_kernel(p, p_star, n_held)
            if raw is not None:
                R, H_n, n, alpha_1, m1, m1d = raw
                return Estimate(np.array(R), alpha_1, np.array(n), np.array(H_n), STATUS_OK, "",
                                np.array(m1), np.array(m1d), self.A_hat,
                                (R, H_n, n, m1, m1d))
        return self._estimate_numpy(p, p_star, q, q_star, n_held)

    def estimate_kernel(self, p, p_star, n_held=None):
        """The planar estimate on :mod:`_tick` as lists ``(R, H_n, n, alpha_1, m1, m1d)``, for
        checked input; None sends the tick to the numpy path. 4 points: the closed-form
        homography; more: :func:`~tbz_drake.vision.homography.fast_homography`, then the same
        closed forms."""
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
        """:meth:`estimate_kernel` for N > 4 points."""
        G = fast_homography(p_star, p)
        if G is None:
            return None
        H = (self._A_hat_inv @ G @ self.A_hat).tolist()
        (a, b, c), (_, d, e) = self._A_inv_rows
        (u, v), (s_, t) = p[0].tolist(), p_star[0].tolist()
        m1 = [a * u + b * v + c, d * v + e, 1.0]
        m1d = [a * s_ + b * t + c, d * t + e, 1.0]
        m_d = None
        if self.rotation.normal.holds:
            m_d = np.column_stack([p_star, np.ones(len(p_star))]) @ self._A_hat_inv.T
        return self._finish_kernel(H, m1, m1d, m_d, n_held)

    def _finish_kernel(self, H, m1, m1d, m_d, n_held=None):
        """The rest of the kernel's estimate from ``H`` (normalised coordinates, desired to
        current): normalisation, the held normal, the rotation and ``alpha_1``."""
        H_n = None if H is None else _tick.normalize(H)
        if H_n is None:
            return None
        if not self.rotation.normal.holds:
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

    def estimate_frame(self, pixels, valid, p_star, recorded, q=None, q_star=None,
                       n_held=None):
        """One frame's estimate from the loop's flattened signals: ``(status code, Estimate or
        None, features in use)``. ``pixels``, ``p_star`` (2N), ``valid`` (N) flags,
        ``recorded`` the recorder's yes/no; ``q``, ``q_star`` (3M) the vanishing points for
        that rotation; ``n_held`` as in :meth:`estimate`. The code is a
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
        return STATUS["ok"], est, count_yes(valid), use

    def _estimate_numpy(self, p, p_star, q, q_star, n_held=None):
        """The general estimate: any N >= 4, either rotation, exact error messages."""
        finite_array(p, "p")
        finite_array(p_star, "p_star")
        m = np.column_stack([p, np.ones(len(p))]) @ self._A_hat_inv.T
        m_d = np.column_stack([p_star, np.ones(len(p))]) @ self._A_hat_inv.T
        try:
            H_hat = self._A_hat_inv @ estimate_homography(p_star, p) @ self.A_hat
            R_hat_d, H_n, n = self.rotation.solve(H_hat, m_d, q, q_star, self.A_hat, n_held,
                                                  self.n_prior)
            alpha_1 = float(depth_ratios(H_n, m_d[:1])[0])
        except ValueError as error:
            nan3 = np.full((3, 3), np.nan)
            return Estimate(nan3, float("nan"), np.full(3, np.nan), nan3, STATUS_DEGENERATE,
                            str(error), m[0], m_d[0])
        return Estimate(R_hat_d, alpha_1, n, H_n, STATUS_OK, "", m[0], m_d[0], self.A_hat)
