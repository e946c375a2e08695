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
acceleration limits from the measured joint velocity.
"""

import numpy as np

#: The constraints a bound can come from, in the order the ``bound`` flags report them.
CONSTRAINTS = ("position", "velocity", "acceleration")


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
    q_lower, q_upper = np.asarray(q_lower, float), np.asarray(q_upper, float)
    v_max = np.broadcast_to(np.asarray(v_max, float), q.shape)
    a_max = np.broadcast_to(np.asarray(a_max, float), q.shape)
    position_lo = np.minimum((q_lower + margin - q) / dt, 0.0)
    position_hi = np.maximum((q_upper - margin - q) / dt, 0.0)
    lb, lb_from = np.maximum(position_lo, -v_max), np.where(position_lo > -v_max, 0, 1)
    ub, ub_from = np.minimum(position_hi, v_max), np.where(position_hi < v_max, 0, 1)
    accel_lo, accel_hi = v - a_max * dt, v + a_max * dt
    feasible = (accel_lo <= ub) & (accel_hi >= lb)
    nearest = np.clip(v, lb, ub)
    new_lb = np.where(feasible, np.maximum(lb, accel_lo), nearest)
    new_ub = np.where(feasible, np.minimum(ub, accel_hi), nearest)
    lb_from = np.where(feasible & (accel_lo > lb), 2, lb_from)
    ub_from = np.where(feasible & (accel_hi < ub), 2, ub_from)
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
