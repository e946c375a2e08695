"""The arm's motion as one quadratic program per control tick (pure numpy): the terms and the
bounds of the QP that maps an end-effector twist to joint velocities, for ``arm: !Simulated
{mapper: !Qp {...}}`` (docs/design.md section 15).

The QP over the joint velocity ``x`` (n) is::

    minimise   |J x - V|^2 + d^2 |x - x_null|^2
    subject to lb <= x <= ub

with ``J`` the flange Jacobian (rows ``[w; v]``), ``V`` the commanded twist, ``d`` the damping
and ``x_null = s N z`` the joint-centering motion in the Jacobian's null space
(:func:`tbz_drake.control.joints.null_space_motion`). Its unconstrained minimiser is
``J^T (J J^T + d^2 I)^-1 V + x_null``, exactly the damped least squares of
:func:`tbz_drake.control.joints.redundant_joint_velocity` (``J N = 0``), so where no bound
binds the two mappers agree.
The bounds are per joint: the position limits over the next step, the velocity limits and the
acceleration limits from the measured joint velocity. Visibility adds rows ``G x <= h``
(:func:`visibility_rows`): each feature's pixel, predicted over a horizon, stays inside the
image less a margin.
"""

import numpy as np

from tbz_drake.control.layout import layout_depths, layout_homography, pixel_jacobian
from tbz_drake.control.rotation import skew

#: The constraints a bound can come from, in the order the ``bound`` flags report them.
CONSTRAINTS = ("position", "velocity", "acceleration", "visibility")


def joint_bounds(q, v, q_lower, q_upper, v_max, a_max, dt, margin):
    """``(lb, ub, lb_from, ub_from)``: bounds on the next joint velocity, and for each the index
    into :data:`CONSTRAINTS` of the limit that set it.

    * position: ``q + x dt`` stays ``margin`` inside ``[q_lower, q_upper]``; a joint already
      inside its margin may not move further towards the limit (it is not thrown out of it);
    * velocity: ``|x| <= v_max``;
    * acceleration: ``|x - v| <= a_max dt``, from the measured velocity ``v``. Where it cannot
      be met together with the others (a joint too fast to stop before its limit), the joint
      gets the nearest velocity they allow: position and velocity come first.
    """
    q, v = np.asarray(q, float), np.asarray(v, float)
    v_max = np.asarray(v_max, float)
    step = np.asarray(a_max, float) * dt
    position_lo = np.minimum((np.asarray(q_lower, float) + margin - q) / dt, 0.0)
    position_hi = np.maximum((np.asarray(q_upper, float) - margin - q) / dt, 0.0)
    lb, ub = np.maximum(position_lo, -v_max), np.minimum(position_hi, v_max)
    lb_from = (position_lo <= -v_max).astype(int)  # 0 position, 1 velocity
    ub_from = (position_hi >= v_max).astype(int)
    accel_lo, accel_hi = v - step, v + step
    feasible = (accel_lo <= ub) & (accel_hi >= lb)
    nearest = np.minimum(np.maximum(v, lb), ub)
    raise_lb, lower_ub = feasible & (accel_lo > lb), feasible & (accel_hi < ub)
    new_lb = np.where(feasible, np.where(raise_lb, accel_lo, lb), nearest)
    new_ub = np.where(feasible, np.where(lower_ub, accel_hi, ub), nearest)
    lb_from[raise_lb] = 2
    ub_from[lower_ub] = 2
    return new_lb, new_ub, lb_from, ub_from


def qp_terms(J, V, damping, x_null):
    """``(H, g)`` of ``1/2 x^T H x + g^T x``, the QP's objective ``|J x - V|^2 + d^2 |x -
    x_null|^2`` less its constant."""
    J = np.asarray(J, float)
    n = J.shape[1]
    H = 2.0 * (J.T @ J + damping**2 * np.eye(n))
    g = -2.0 * (J.T @ np.asarray(V, float) + damping**2 * np.asarray(x_null, float))
    return H, g


def binding(x, lb, ub, lb_from, ub_from, tol=1e-7):
    """``(len(CONSTRAINTS),)`` flags: which kinds of limit hold some joint at its bound in ``x``
    (a bound that is also where the unconstrained optimum lies does not count: callers check
    only when the optimum was outside the box)."""
    flags = np.zeros(len(CONSTRAINTS), dtype=bool)
    at_lb = np.abs(np.asarray(x) - lb) <= tol * np.maximum(1.0, np.abs(lb))
    at_ub = np.abs(np.asarray(x) - ub) <= tol * np.maximum(1.0, np.abs(ub))
    for k in np.asarray(lb_from)[at_lb]:
        flags[k] = True
    for k in np.asarray(ub_from)[at_ub]:
        flags[k] = True
    return flags


def end_effector_to_camera_twist(X_EC):
    """``(6, 6)`` ``T`` with ``[v_C; w_C] = T [w_E; v_E]`` (eq. 31 as a matrix): ``w_C = R_CE
    w_E`` and ``v_C = R_CE (v_E + w_E x p_EC)``, for the camera's pose ``X_EC`` (4x4) in E."""
    X_EC = np.asarray(X_EC, float)
    R_CE, p_EC = X_EC[:3, :3].T, X_EC[:3, 3]
    T = np.zeros((6, 6))
    T[:3, :3] = -R_CE @ skew(p_EC)
    T[:3, 3:] = R_CE
    T[3:, :3] = R_CE
    return T


def feature_depths(p, layout, Z1, A_hat=None):
    """The features' depths (N,) [m] for the visibility rows.

    With the target's metric ``layout`` (N, 2, metres in its plane) and the estimated
    intrinsics ``A_hat``: the plane's pose from the layout-to-image homography ``G``
    (``A_hat^-1 G = s [r1 r2 t]``, ``s`` from the two rotation columns' lengths), and each
    feature's depth from it. Without ``A_hat``: point 1's depth ``Z1`` times the layout's depth
    ratios (:func:`tbz_drake.control.refine.layout_depths`). ``Z1`` (the paper's guess) for
    all where the layout is unknown (``None``), too short or degenerate."""
    p = np.asarray(p, float)
    if layout is not None and A_hat is None and len(p) >= 4:
        try:
            return Z1 * layout_depths(p, layout)
        except ValueError:
            pass
    if layout is None or A_hat is None:
        return np.full(len(p), float(Z1))
    layout_h = np.column_stack([np.asarray(layout, float), np.ones(len(p))])
    return _metric_depths(p, layout_h, np.linalg.inv(np.asarray(A_hat, float)), Z1)


def _metric_depths(p, layout_h, A_inv, Z1):
    """:func:`feature_depths` from the metric layout, for the homogeneous ``layout_h`` (N, 3)
    and ``A_inv = A_hat^-1``; ``Z1`` for all where it gives none."""
    if len(p) >= 4:
        try:
            M = A_inv @ layout_homography(p, layout_h)
            Z = (layout_h @ M[2]) / np.sqrt(np.linalg.norm(M[:, 0]) * np.linalg.norm(M[:, 1]))
            Z = -Z if Z[0] < 0 else Z
            if np.all(Z > 0):
                return Z
        except (ValueError, np.linalg.LinAlgError):
            pass
    return np.full(len(p), float(Z1))


def visibility_rows(J, p, Z, A_hat, X_EC, width, height, margin, dt):
    """``(G, h)``, ``(4N, n)`` and ``(4N,)``: ``G x <= h`` keeps each feature's pixel after
    ``dt``, ``p + dt D x``, inside ``[margin, width - margin] x [margin, height - margin]``
    [px]. With ``dt`` longer than a control period this is a velocity damper: a feature may
    near the margin no faster than its distance over ``dt``.

    ``D = L_p T J`` is the pixel velocity per joint velocity: ``L_p`` the pixel interaction
    matrix of ``p`` (N, 2) at depths ``Z`` (N,) through ``A_hat``
    (:func:`tbz_drake.control.layout.pixel_interaction_matrix`), ``T`` the camera's twist from
    the flange's (:func:`end_effector_to_camera_twist`, the estimated ``X_EC``) and ``J`` the
    flange Jacobian (rows ``[w; v]``). A feature already past the margin must come back
    (``h`` is negative there: the row asks for motion inwards, at its distance over ``dt``), so
    the error of the prediction (the estimated calibration and depths, the arm's lag) is
    corrected by the next image rather than accumulated."""
    rows = VisibilityRows(A_hat=A_hat, X_EC=X_EC, layout=None, Z1=1.0, width=width,
                          height=height, margin=margin, horizon=dt)
    return rows.at_depths(J, np.asarray(p, float).reshape(-1, 2), np.asarray(Z, float))


def rows_binding(x, G, h, tol=1e-6):
    """Whether some row of ``G x <= h`` holds ``x`` at its edge."""
    if G is None or not len(G):
        return False
    return bool(np.any(G @ np.asarray(x) >= h - tol * np.maximum(1.0, np.abs(h))))


class VisibilityRows:
    """:func:`visibility_rows` at :func:`feature_depths`' depths from the metric layout, for one
    camera model: what does not change from tick to tick (``A_hat^-1``, the camera's twist
    matrix, the homogeneous layout) is computed once. Calling it with the Jacobian ``J``, the
    pixels ``p`` (N, 2) and a mask ``seen`` (N,) gives ``(G, h)`` for the seen features."""

    def __init__(self, *, A_hat, X_EC, layout, Z1, width, height, margin, horizon):
        self.A_hat = np.asarray(A_hat, float)
        self._A_inv = np.linalg.inv(self.A_hat)
        self._T = end_effector_to_camera_twist(X_EC)
        self._layout_h = (None if layout is None else
                          np.column_stack([np.asarray(layout, float), np.ones(len(layout))]))
        self.Z1 = float(Z1)
        self._high = np.array([width - margin, height - margin], float)
        self._low = float(margin)
        self.horizon = float(horizon)

    def __call__(self, J, p, seen):
        every = bool(seen.all())
        if not every:
            p = p[seen]
        if self._layout_h is None or len(self._layout_h) != len(seen):
            Z = np.full(len(p), self.Z1)
        else:
            Z = _metric_depths(p, self._layout_h if every else self._layout_h[seen],
                               self._A_inv, self.Z1)
        return self.at_depths(J, p, Z)

    def at_depths(self, J, p, Z):
        """The rows for pixels ``p`` (N, 2) at depths ``Z`` (N,)."""
        Lp = pixel_jacobian(p, Z, self.A_hat, self._A_inv)
        D = self.horizon * (Lp @ (self._T @ np.asarray(J, float)))
        here = p.ravel()
        high = np.tile(self._high, len(p))
        return np.concatenate([D, -D]), np.concatenate([high - here, here - self._low])
