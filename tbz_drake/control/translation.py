"""Translation error and composite translation controller of the paper, eqs. (49)-(61).

The translation error uses one feature, point 1 (the paper's footnote 2): its extended
coordinates ``m_e = [x1, y1, ln Z1]`` (eq. 50) in the current camera frame C.
"""

import numpy as np

from tbz_drake._checks import finite_array, finite_scalar, positive_scalar


def L_v(m1, Z1):
    """``L_v`` of eq. (55): ``d m_e / dt = L_v v_C + L_vw w_C`` (eq. 54).

    ``m1`` is ``[x1, y1]`` or ``[x1, y1, 1]`` (normalised coordinates of point 1 in C), ``Z1``
    its depth [m]; ``v_C`` is the camera's linear velocity in C [m/s]. Units [1/m].
    """
    m1 = finite_array(m1, "m1")
    Z1 = positive_scalar(Z1, "Z1")
    x, y = m1[0], m1[1]
    return np.array([[-1.0, 0.0, x], [0.0, -1.0, y], [0.0, 0.0, -1.0]]) / Z1


def L_vw(m1):
    """``L_vw`` of eq. (56): the part of ``d m_e / dt`` due to the camera's angular velocity
    ``w_C`` in C [rad/s]. Dimensionless."""
    m1 = finite_array(m1, "m1")
    x, y = m1[0], m1[1]
    return np.array([
        [x * y, -1.0 - x * x, y],
        [1.0 + y * y, -x * y, -x],
        [-y, x, 0.0],
    ])


def translation_error(m1_hat, m1d_hat, alpha_1):
    """Estimated translation error of eq. (53), with the paper's typos fixed (docs/design.md
    sections 2.7 and 3).

    ``e_v_hat = [m1x_hat - m1dx_hat, m1y_hat - m1dy_hat, ln(Z1 / Z1*)]`` where
    ``ln(Z1 / Z1*) = -ln(alpha_1)`` (eq. 57). ``m1_hat = A_hat^-1 p_1`` and
    ``m1d_hat = A_hat^-1 p*_1`` (eqs. 11, 13). Dimensionless.
    """
    m1_hat = finite_array(m1_hat, "m1_hat")
    m1d_hat = finite_array(m1d_hat, "m1d_hat")
    alpha_1 = positive_scalar(alpha_1, "alpha_1")
    return np.array([m1_hat[0] - m1d_hat[0], m1_hat[1] - m1d_hat[1], -np.log(alpha_1)])


def gain_function(m1x, m1y):
    """The positive function ``f`` of eq. (61), which the paper leaves free:
    ``f = 1 + m1x^2 + m1y^2``."""
    return 1.0 + m1x * m1x + m1y * m1y


def translation_law(e_v_hat, m1_hat, Z1_hat, R_EC_hat, k_n0, k_n1, k_n2):
    """End-effector linear velocity of the composite translation controller, eqs. (60)-(61).

    ``v_E = -(lambda_v + k_n1 Z1_hat^2 + k_n2 Z1_hat^2 |e_v_hat|^2) R_EC_hat L_v_hat^T e_v_hat``
    with ``lambda_v = k_n0 + Z1_hat^2 / f(m1x_hat, m1y_hat)`` (eq. 61) and ``L_v_hat`` of
    eq. (58), i.e. :func:`L_v` at ``m1_hat`` and ``Z1_hat = Z1*_hat / alpha_1`` (eq. 59) [m].

    Returns ``v_E`` in E [m/s] for gains in SI units (``k_n0`` [m^2/s], ``k_n1``, ``k_n2``
    [1/s]: the product with ``L_v^T ~ 1/Z`` has units of m/s).
    """
    e_v_hat = finite_array(e_v_hat, "e_v_hat", shape=(3,))
    m1_hat = finite_array(m1_hat, "m1_hat")
    Z1_hat = positive_scalar(Z1_hat, "Z1_hat")
    R_EC_hat = finite_array(R_EC_hat, "R_EC_hat", shape=(3, 3))
    k_n0 = finite_scalar(k_n0, "k_n0")
    k_n1 = finite_scalar(k_n1, "k_n1")
    k_n2 = finite_scalar(k_n2, "k_n2")
    Z2 = Z1_hat * Z1_hat
    lambda_v = k_n0 + Z2 / gain_function(m1_hat[0], m1_hat[1])
    gain = lambda_v + k_n1 * Z2 + k_n2 * Z2 * float(e_v_hat @ e_v_hat)
    return -gain * (R_EC_hat @ (L_v(m1_hat, Z1_hat).T @ e_v_hat))


def camera_twist_from_end_effector_twist(w_E, v_E, X_EC):
    """Camera twist from end-effector twist, eq. (31).

    ``w_C = R_CE w_E`` and ``v_C = R_CE (v_E + w_E x p_EC)``, where ``X_EC`` (4x4) is the
    camera pose in E, ``w_E`` [rad/s] and ``v_E`` [m/s] (velocity of E's origin) are expressed in
    E, and the results in C. Returns ``(w_C, v_C)``.
    """
    w_E = finite_array(w_E, "w_E", shape=(3,))
    v_E = finite_array(v_E, "v_E", shape=(3,))
    X_EC = finite_array(X_EC, "X_EC", shape=(4, 4))
    R_CE = X_EC[:3, :3].T
    return R_CE @ w_E, R_CE @ (v_E + np.cross(w_E, X_EC[:3, 3]))
