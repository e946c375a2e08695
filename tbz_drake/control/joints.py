"""From an end-effector twist to joint velocities that respect the arm's limits (pure numpy)."""

import numpy as np


def saturate_twist(w, v, max_angular, max_linear):
    """Scale ``w`` [rad/s] and ``v`` [m/s] down (each keeping its direction) to the limits."""
    w = np.asarray(w, dtype=float)
    v = np.asarray(v, dtype=float)
    nw, nv = np.linalg.norm(w), np.linalg.norm(v)
    if nw > max_angular:
        w = w * (max_angular / nw)
    if nv > max_linear:
        v = v * (max_linear / nv)
    return w, v


def damped_least_squares(J, V, damping):
    """``qdot = J^T (J J^T + damping^2 I)^-1 V``: the joint velocity whose twist ``J qdot`` is
    closest to ``V``, with the motion near singularities damped."""
    J = np.asarray(J, dtype=float)
    JJt = J @ J.T
    return J.T @ np.linalg.solve(JJt + damping**2 * np.eye(len(JJt)), np.asarray(V, float))


def limit_joint_velocity(qdot, q, q_lower, q_upper, v_max, margin):
    """Stop joints that are within ``margin`` [rad] of a position limit and move towards it,
    then scale the whole vector uniformly so that ``|qdot_i| <= v_max_i``.

    Returns ``(qdot, limited)`` where ``limited`` is True if anything was changed.
    """
    qdot = np.array(qdot, dtype=float)
    q = np.asarray(q, dtype=float)
    blocked = ((q >= np.asarray(q_upper) - margin) & (qdot > 0.0)) | (
        (q <= np.asarray(q_lower) + margin) & (qdot < 0.0))
    qdot[blocked] = 0.0
    ratio = float(np.max(np.abs(qdot) / np.asarray(v_max)))
    if ratio > 1.0:
        qdot /= ratio
    return qdot, bool(blocked.any() or ratio > 1.0)
