"""An online estimate of the desired depth ``Z1*`` (the paper's Remark 2; docs/design.md
section 12).

The translation error system (eq. 54, with ``L_v`` of eq. 55 and ``Z1 = Z1* / alpha_1`` of
eq. 57) is linear in the unknown constant ``theta = 1 / Z1*``:

    ``d e_v / dt - L_vw w_C = theta * phi``,   ``phi = alpha_1 M(m1) v_C``,

with ``M(m1) = Z1 L_v`` (eq. 55 without its ``1 / Z1``). Every quantity but ``theta`` is
measured or commanded, so each camera frame gives one linear measurement of ``theta``. The
update is a scalar recursive least-squares step with the estimate projected onto a band
(:func:`depth_update`); the translation command is scaled by the estimate's certainty
(:func:`caution_factor`).
The Lyapunov function :func:`depth_lyapunov` never increases along the update.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tbz_drake._checks import finite_array, positive_scalar, rotation_matrix
from tbz_drake.control._tick import rotation_log
from tbz_drake.control.translation import L_vw, gain_function
from tbz_drake.signals import YES, is_yes


@dataclass
class DepthParams:
    """The adaptive depth estimate's settings (scenario field ``depth_adaptation``)."""

    band: float = 4.0
    """The estimate stays in ``[Z1_star_hat / band, band * Z1_star_hat]`` (the projection)."""
    noise: float = 0.05
    """The expected error of one measured ``d e_v / dt`` [1/s], per component: it weighs the
    measurements against the prior (pixel noise, the calibration error and the arm's lag)."""
    caution: float = 1.0
    """The translation command is scaled by ``theta^2 / (theta^2 + caution^2 P)``
    (:func:`caution_factor`), so that an estimate that knows little commands gently. 0 turns
    the caution off (certainty equivalence)."""

    def check(self, prefix="depth_adaptation"):
        for name, low in (("band", 1.0), ("noise", 0.0)):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= low:
                raise ValueError(f"{prefix}.{name}: must be a finite number above {low:g}, "
                                 f"got {value}")
        if not np.isfinite(self.caution) or self.caution < 0.0:
            raise ValueError(f"{prefix}.caution: must be a finite number >= 0, got "
                             f"{self.caution}")
        return self


class DepthEstimate(NamedTuple):
    """The estimate of ``theta = 1 / Z1*`` [1/m] and its variance ``P`` [1/m^2]."""

    theta: float
    P: float
    theta_min: float
    theta_max: float

    @property
    def z1_star_hat(self):
        """The estimate of ``Z1*`` [m]: ``1 / theta``."""
        return 1.0 / self.theta


def initial_estimate(Z1_star_hat, params):
    """The prior: ``theta = 1 / Z1_star_hat``, with the band's near end ``band * theta`` one
    standard deviation away (``P = ((band - 1) theta)^2``)."""
    Z0 = positive_scalar(Z1_star_hat, "Z1_star_hat")
    params = params.check()
    theta0 = 1.0 / Z0
    sigma0 = (params.band - 1.0) * theta0
    return DepthEstimate(theta0, sigma0 * sigma0, theta0 / params.band, params.band * theta0)


def M_of(m1):
    """``M(m1) = Z1 L_v`` of eq. (55): ``[[-1, 0, x1], [0, -1, y1], [0, 0, -1]]``."""
    x, y = float(m1[0]), float(m1[1])
    return np.array([[-1.0, 0.0, x], [0.0, -1.0, y], [0.0, 0.0, -1.0]])


def camera_twist_from_poses(X_WE_prev, X_WE_now, X_EC_hat, dt):
    """The camera's mean twist ``(w_C, v_C)`` in C over ``dt`` [s] between two measured
    end-effector poses (4x4, from the arm's joint angles), through the estimated camera pose
    ``X_EC_hat``: the displacement ``X_C0C1 = X_EC^-1 X_E0E1 X_EC`` divided by ``dt``. It is
    the motion the camera made, after the arm's lag, its speed limits and its joint limits,
    which the commanded twist is not."""
    X_E0E1 = np.linalg.solve(X_WE_prev, X_WE_now)
    X_C0C1 = np.linalg.solve(X_EC_hat, X_E0E1 @ X_EC_hat)
    w = rotation_log(X_C0C1[:3, :3])
    if w is None:
        return None
    return np.asarray(w, float) / dt, X_C0C1[:3, 3] / dt


def depth_measurement(e_prev, e_now, m1_prev, m1_now, alpha_prev, alpha_now, w_C, v_C, dt):
    """One frame's linear measurement ``(y, phi)`` of ``theta``: ``y = theta phi`` up to noise.

    ``e_prev``, ``e_now`` are ``e_v_hat`` (eq. 53) of two frames ``dt`` [s] apart, ``m1_*``
    and ``alpha_*`` their point 1 and depth ratio, and ``(w_C, v_C)`` the camera twist (in C)
    held between them. ``y = (e_now - e_prev) / dt - L_vw w_C`` [1/s] (eqs. 54, 56) and
    ``phi = alpha M(m1) v_C`` [m/s], with ``m1``, ``alpha`` the mean of the two frames.
    """
    m1 = 0.5 * (np.asarray(m1_prev, float) + np.asarray(m1_now, float))
    alpha = 0.5 * (float(alpha_prev) + float(alpha_now))
    y = (np.asarray(e_now, float) - np.asarray(e_prev, float)) / dt - L_vw(m1) @ w_C
    phi = alpha * (M_of(m1) @ np.asarray(v_C, float))
    return y, phi


def depth_update(estimate, y, phi, params):
    """One recursive least-squares step on ``theta`` (docs/design.md section 12.3), then the
    projection onto ``[theta_min, theta_max]`` (section 12.4).

    ``P+ = 1 / (1/P + |phi|^2 / s^2)``, ``theta+ = theta + P+ phi^T (y - theta phi) / s^2``
    with ``s = params.noise``. A frame without motion (``phi = 0``) leaves the estimate as it
    is. Never raises on finite input; a non-finite measurement is skipped.
    """
    y = np.asarray(y, float)
    phi = np.asarray(phi, float)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(phi))):
        return estimate
    s2 = params.noise * params.noise
    info = float(phi @ phi) / s2
    if info == 0.0:
        return estimate
    P = 1.0 / (1.0 / estimate.P + info)
    theta = estimate.theta + P * float(phi @ (y - estimate.theta * phi)) / s2
    theta = min(max(theta, estimate.theta_min), estimate.theta_max)
    return estimate._replace(theta=theta, P=P)


def caution_factor(estimate, params):
    """The cautious controller's scale on the translation command, in (0, 1]:
    ``theta^2 / (theta^2 + caution^2 P)`` (docs/design.md section 12.5).

    For a measurement ``y = theta phi(v)`` with ``theta`` known only to a variance ``P``, the
    command that minimises the expected squared miss is the certainty-equivalent one scaled by
    this factor (Astrom and Wittenmark's cautious control). An uninformed estimate commands
    gently; after a few frames of motion ``P`` is small and the factor is 1."""
    t2 = estimate.theta * estimate.theta
    return t2 / (t2 + params.caution * params.caution * estimate.P)


def depth_lyapunov(estimate, theta_true):
    """``V = (theta - theta_true)^2 / P``: never increases along :func:`depth_update` with
    exact measurements (docs/design.md section 12.3)."""
    d = estimate.theta - float(theta_true)
    return d * d / estimate.P


def direct_law_rate(e_v, m1, gains):
    """The rate ``dZ1*_hat/dt``, per unit adaptation gain ``gamma``, of the direct adaptive law
    that ``V = |e_v|^2 / 2 + (Z1* - Z1*_hat)^2 / (2 gamma Z1*)`` gives for the part of eq. (60)
    that grows with the depth (docs/design.md section 12.2): ``s |M^T e_v|^2`` with
    ``s = 1/f + k_n1 + k_n2 |e_v|^2`` (eq. 61). It is never negative, which is why the project
    does not use it: it can raise a guess that is too small, never lower one that is too
    large."""
    e_v = finite_array(e_v, "e_v", shape=(3,))
    m1 = finite_array(m1, "m1")
    s = 1.0 / gain_function(m1[0], m1[1]) + gains["k_n1"] + gains["k_n2"] * float(e_v @ e_v)
    r = M_of(m1).T @ e_v
    return s * float(r @ r)


class DepthTracker:
    """The adaptive depth one frame at a time, as the loop runs it, with its state in one vector
    (``memory``) that a system keeps in its Context: :func:`depth_update` on the measurement
    that point 1 of this frame and the last, and the end effector's measured motion between
    them, give (:func:`camera_twist_from_poses`, :func:`depth_measurement`).

    ``R_EC_hat`` and ``p_EC_hat`` are the camera's estimated pose in E, ``rate_hz`` the frame
    rate. The memory is ``[theta, P, m1 (3), alpha_1, YES if the last frame was ok, X_WE (16)]``.
    """

    def __init__(self, *, R_EC_hat, p_EC_hat, Z1_star_hat, params=None, rate_hz=30.0):
        self.X_EC = np.eye(4)
        self.X_EC[:3, :3] = rotation_matrix(R_EC_hat, "R_EC_hat")
        self.X_EC[:3, 3] = finite_array(p_EC_hat, "p_EC_hat", shape=(3,))
        self.params = (params or DepthParams()).check()
        self.dt = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self.prior = initial_estimate(Z1_star_hat, self.params)

    def initial_memory(self):
        """The memory at the start: the prior, and no last frame."""
        return np.r_[self.prior.theta, self.prior.P, np.zeros(21)]

    def outputs(self, memory):
        """``(z1_star_hat [m], caution)`` of a memory (:func:`caution_factor`)."""
        est = self.prior._replace(theta=memory[0], P=memory[1])
        return est.z1_star_hat, caution_factor(est, self.params)

    def frame(self, memory, ok, m1, alpha_1, X_WE):
        """The memory after a frame whose estimate is ``ok`` (a bool), with point 1's ``m1``
        (3) and ``alpha_1`` (eq. 57), and the end effector's measured pose ``X_WE`` (16,
        row-major). A frame that is not ok, or follows one, leaves the estimate as it is.
        Never raises on finite input."""
        est = self.prior._replace(theta=memory[0], P=memory[1])
        last = memory[2:]
        m1 = np.asarray(m1, dtype=float)
        X_WE = np.asarray(X_WE, dtype=float)
        ok = bool(ok) and bool(np.all(np.isfinite(m1))) and np.isfinite(alpha_1) \
            and alpha_1 > 0.0
        if ok and is_yes(last[4]):
            twist = camera_twist_from_poses(last[5:].reshape(4, 4), X_WE.reshape(4, 4),
                                            self.X_EC, self.dt)
            if twist is not None:
                e_prev = np.array([last[0], last[1], -np.log(last[3])])
                e_now = np.array([m1[0], m1[1], -np.log(alpha_1)])
                y, phi = depth_measurement(e_prev, e_now, last[:3], m1, last[3], alpha_1,
                                           *twist, self.dt)
                est = depth_update(est, y, phi, self.params)
        return np.r_[est.theta, est.P, (np.r_[m1, alpha_1, YES, X_WE] if ok
                                        else np.zeros(21))]
