"""Rotation error and rotation controller of the paper, eqs. (32)-(48).

Frames: C is the current on-board camera, D the desired camera pose (the paper's F_d), E the
end-effector. ``R_d = R_CD``. The paper's ``R_r`` is ``R_CE`` (eq. 31), so ``R_r^T = R_EC``.
"""

import numpy as np

from tbz_drake._checks import finite_array, finite_scalar, positive_scalar
from tbz_drake.control import _tick


def skew(v):
    """The matrix ``[v]x`` with ``[v]x w = v x w``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def angle_axis(R_hat):
    """Angle ``theta`` in [0, pi] and unit axis ``u_hat`` of a matrix similar to a rotation.

    For ``R_hat = M R M^-1`` with ``det M > 0`` and ``R = rot(u, theta)``, this returns
    ``theta`` and ``u_hat = M u / |M u|`` (eq. 39), the eigenvector of ``R_hat`` for eigenvalue 1
    with the orientation that ``M`` preserves. For a true rotation ``u_hat = u``.

    * ``theta`` is ``atan2(s, c)`` with ``c = (tr R_hat - 1) / 2`` (trace is similarity
      invariant) and ``s`` the imaginary part of the complex eigenvalue pair ``exp(+-i theta)``.
      Unlike ``arccos(c)`` this keeps full precision as ``theta -> 0`` and ``theta -> pi``.
    * ``u_hat`` spans the null space of ``R_hat - I`` (smallest right singular vector), which
      is well conditioned at both ends. Its sign makes ``(w x R_hat w) . u_hat > 0`` for a
      ``w`` orthogonal to it: ``w x R w`` has a positive component along the axis for
      ``0 < theta < pi``, and ``M`` with ``det M > 0`` keeps that sign.

    Returns ``(u_hat, theta)``; ``u_hat`` is ``[0, 0, 0]`` when ``theta == 0``.
    """
    R_hat = finite_array(R_hat, "R_hat", shape=(3, 3))
    c = 0.5 * (np.trace(R_hat) - 1.0)
    s = float(np.max(np.abs(np.linalg.eigvals(R_hat).imag)))
    theta = float(np.arctan2(s, c))
    if theta == 0.0:
        return np.zeros(3), 0.0
    u = np.linalg.svd(R_hat - np.eye(3))[2][2]
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    w = np.cross(u, helper)
    if np.cross(w, R_hat @ w) @ u < 0.0:
        u = -u
    return u, theta


#: ``|R^T R - I|`` under which :func:`rotation_error` takes a matrix for a true rotation.
ORTHONORMAL_TOL = 1e-12


def rotation_error(R_hat):
    """Estimated rotation error ``e_w_hat = u_hat theta_hat`` of eqs. (38)-(39) [rad].

    ``R_hat`` is ``R_hat_d`` (eq. 25), the estimate of ``R_CD``, which need only be similar to a
    rotation. See :func:`angle_axis`. Returns a ``(3,)`` vector in the estimated camera frame.

    A true rotation (the planar estimate always is one) takes the closed form
    ``vex(R - R^T) / 2 = u sin(theta)``, except near theta = pi where that vanishes.
    """
    R_hat = finite_array(R_hat, "R_hat", shape=(3, 3))
    if np.abs(R_hat.T @ R_hat - np.eye(3)).max() < ORTHONORMAL_TOL:
        e_w = _tick.rotation_log(R_hat.tolist())
        if e_w is not None:
            return np.array(e_w)
    u, theta = angle_axis(R_hat)
    return u * theta


def L_w(e_w):
    """Jacobian ``L_w`` of eq. (36): ``d(u theta)/dt = -L_w w_C`` (eq. 35).

    ``e_w = u theta`` [rad]; ``w_C`` is the camera's angular velocity in C [rad/s]. At
    ``theta = 0`` it is the identity.
    """
    e_w = finite_array(e_w, "e_w", shape=(3,))
    theta = float(np.linalg.norm(e_w))
    if theta < 1e-12:
        return np.eye(3)
    K = skew(e_w / theta)
    sinc = np.sinc(theta / np.pi)
    sinc_half = np.sinc(theta / (2.0 * np.pi))
    return np.eye(3) - 0.5 * theta * K + (1.0 - sinc / sinc_half**2) * (K @ K)


def rotation_law(e_w_hat, R_EC_hat, lambda_w):
    """End-effector angular velocity ``w_E = lambda_w R_EC_hat e_w_hat`` of eq. (42) [rad/s].

    ``R_EC_hat`` is the best-guess camera orientation in E (the paper's ``R_r_hat^T``);
    ``lambda_w > 0`` [1/s]. Returns ``w_E`` expressed in E.
    """
    e_w_hat = finite_array(e_w_hat, "e_w_hat", shape=(3,))
    R_EC_hat = finite_array(R_EC_hat, "R_EC_hat", shape=(3, 3))
    lambda_w = positive_scalar(lambda_w, "lambda_w")
    return lambda_w * (R_EC_hat @ e_w_hat)


def beta0(A, A_hat, R_EC, R_EC_hat):
    """Stability margin ``beta0 = lambda_min(sym(R_tilde_r A_tilde))`` of eqs. (46)-(48).

    ``A_tilde = A_hat^-1 A`` (eq. 14) and ``R_tilde_r = R_r R_r_hat^T = R_EC^T R_EC_hat``
    (eq. 44). Property 1 guarantees exponential decay of ``|e_w|`` when ``beta0 > 0``.
    """
    A = finite_array(A, "A", shape=(3, 3))
    A_hat = finite_array(A_hat, "A_hat", shape=(3, 3))
    R_EC = finite_array(R_EC, "R_EC", shape=(3, 3))
    R_EC_hat = finite_array(R_EC_hat, "R_EC_hat", shape=(3, 3))
    P = R_EC.T @ R_EC_hat @ np.linalg.solve(A_hat, A)
    return float(np.linalg.eigvalsh(0.5 * (P + P.T))[0])


def mu_bounds(A, A_hat):
    """Bounds ``(1/sigma_max, 1/sigma_min)`` of ``mu = 1 / |A_tilde u|`` (eq. 40) over unit u."""
    s = np.linalg.svd(np.linalg.solve(finite_array(A_hat, "A_hat", shape=(3, 3)),
                                      finite_array(A, "A", shape=(3, 3))), compute_uv=False)
    return 1.0 / float(s[0]), 1.0 / float(s[-1])


def predicted_rotation_rate(A, A_hat, R_EC, R_EC_hat, lambda_w):
    """Guaranteed decay rate ``lambda_w mu beta0`` of Property 1, eq. (45), with the smallest
    ``mu`` (eq. 40) [1/s]."""
    lambda_w = finite_scalar(lambda_w, "lambda_w")
    return lambda_w * mu_bounds(A, A_hat)[0] * beta0(A, A_hat, R_EC, R_EC_hat)
