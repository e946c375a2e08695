"""From an end-effector twist to joint velocities that respect the arm's limits (pure numpy)."""

import numpy as np


def saturate_twist(w, v, max_angular, max_linear):
    """Scale ``w`` [rad/s] and ``v`` [m/s] down (each keeping its direction) to the limits.
    Within its limit each comes back as ``np.asarray(., float)`` of it (the very array, for a
    float array), so ``is`` tells whether it was scaled."""
    w = np.asarray(w, dtype=float)
    v = np.asarray(v, dtype=float)
    nw, nv = np.linalg.norm(w), np.linalg.norm(v)
    if nw > max_angular:
        w = w * (max_angular / nw)
    if nv > max_linear:
        v = v * (max_linear / nv)
    return w, v


def damped_least_squares(J, V, damping, JJt=None):
    """``qdot = J^T (J J^T + damping^2 I)^-1 V``: the joint velocity whose twist ``J qdot`` is
    closest to ``V``, with the motion near singularities damped. ``JJt`` is ``J J^T`` when the
    caller has it already."""
    J = np.asarray(J, dtype=float)
    JJt = J @ J.T if JJt is None else JJt
    return J.T @ np.linalg.solve(JJt + damping**2 * np.eye(len(JJt)), np.asarray(V, float))


def stop_at_limits(qdot, q, q_lower, q_upper, margin):
    """``(qdot, blocked)``: ``qdot`` with the joints that are within ``margin`` [rad] of a
    position limit and move towards it stopped, and the mask of those joints."""
    qdot = np.array(qdot, dtype=float)
    q = np.asarray(q, dtype=float)
    blocked = ((q >= np.asarray(q_upper) - margin) & (qdot > 0.0)) | (
        (q <= np.asarray(q_lower) + margin) & (qdot < 0.0))
    qdot[blocked] = 0.0
    return qdot, blocked


def clamped_least_squares(J, V, q, q_lower, q_upper, damping, margin, x_null=None, JJt=None,
                          v=None, max_change=None, max_miss=None):
    """``(qdot, blocked)``: damped least squares for ``V`` (plus ``x_null``, the joint centering
    of :func:`null_space_motion`) in which a joint within ``margin`` [rad] of a position limit
    that would move towards it is taken out, and the others solve for the whole twist again
    without it: ``qdot_free = J_f^T (J_f J_f^T + damping^2 I)^-1 V`` over the free joints'
    columns ``J_f``, repeated until no free joint moves towards a limit it is at (at most once
    per joint). Where no joint is at its margin this is :func:`damped_least_squares` plus
    ``x_null`` to the last bit; at a limit the flange still gets the commanded twist whenever the
    free joints can give it, where :func:`stop_at_limits` would take the stopped joint's share
    out of it. ``blocked`` marks the joints taken out; ``JJt`` is ``J J^T`` when the caller has
    it already.

    With ``max_miss``, where the free joints' twist misses ``V`` by more than that fraction of
    its size (their columns nearly singular along it), the hard stop is returned instead: there
    the re-solve would drive the arm along a path that needs the stopped joint past its limit,
    slowly and far from the commanded twist, where the stop bends the path and lets the loop
    choose another. With ``v`` (the measured joint velocity) and ``max_change`` [rad/s] the free
    joints take up the stopped joints' share no faster than that change a tick
    (:func:`take_up`): a re-solve near a singularity can ask them for a large new velocity at
    once, and the arm, which tracks a step in its command with a lag, would overshoot its speed
    limits."""
    J = np.asarray(J, dtype=float)
    V = np.asarray(V, dtype=float)
    qdot = damped_least_squares(J, V, damping, JJt)
    if x_null is not None:
        qdot = qdot + x_null
    first = qdot
    blocked = np.zeros(len(q), dtype=bool)
    for _ in range(len(q)):
        towards = stop_at_limits(qdot, q, q_lower, q_upper, margin)[1] & ~blocked
        if not towards.any():
            break
        blocked |= towards
        qdot = np.zeros(len(q))
        free = ~blocked
        if free.any():  # the null space of the free columns is (nearly) empty: no centering
            qdot[free] = damped_least_squares(J[:, free], V, damping)
    if not blocked.any():
        return qdot, blocked
    stopped = np.where(blocked, 0.0, first)
    if max_miss is not None:
        miss = J.dot(qdot) - V
        if float(miss.dot(miss)) > max_miss * max_miss * float(V.dot(V)):
            return stopped, blocked  # the free joints cannot give the twist: the hard stop
    if v is not None and max_change is not None:
        qdot = take_up(stopped, qdot, v, max_change)
    return qdot, blocked


def take_up(stopped, rerouted, v, max_change):
    """``stopped + a (rerouted - stopped)`` with ``a`` in [0, 1] the largest for which no joint's
    velocity moves further than ``max_change`` [rad/s] from the measured ``v`` (or than the
    hard stop ``stopped`` itself does, for a joint that it already moves further): the joints
    take up a stopped joint's share of the twist at a bounded acceleration, over a few ticks."""
    stopped, rerouted = np.asarray(stopped, float), np.asarray(rerouted, float)
    e = stopped - np.asarray(v, float)
    room = np.maximum(float(max_change), np.abs(e))
    d = rerouted - stopped
    a = 1.0
    up, down = d > 0.0, d < 0.0
    if up.any():
        a = min(a, float(np.min((room[up] - e[up]) / d[up])))
    if down.any():
        a = min(a, float(np.min((-room[down] - e[down]) / d[down])))
    return stopped + max(a, 0.0) * d


def scale_to_limits(qdot, v_max):
    """``(qdot, scaled)``: ``qdot`` scaled uniformly so that ``|qdot_i| <= v_max_i``, and
    whether it had to be."""
    ratio = float(np.max(np.abs(qdot) / np.asarray(v_max)))
    return (qdot / ratio, True) if ratio > 1.0 else (qdot, False)


def limit_joint_velocity(qdot, q, q_lower, q_upper, v_max, margin):
    """Stop joints that are within ``margin`` [rad] of a position limit and move towards it,
    then scale the whole vector uniformly so that ``|qdot_i| <= v_max_i``
    (:func:`stop_at_limits`, then :func:`scale_to_limits`).

    Returns ``(qdot, limited)`` where ``limited`` is True if anything was changed.
    """
    qdot, blocked = stop_at_limits(qdot, q, q_lower, q_upper, margin)
    qdot, scaled = scale_to_limits(qdot, v_max)
    return qdot, bool(blocked.any() or scaled)


def null_space_projector(J, rcond=1e-6):
    """``N = I - J^+ J`` (n x n) for a task Jacobian ``J`` (m x n): ``J N = 0``, so a joint
    velocity ``N z`` leaves the task's velocity unchanged (the arm's self-motion)."""
    J = np.asarray(J, dtype=float)
    try:  # full row rank, the arm away from singularities: J^+ = J^T (J J^T)^-1
        return np.eye(J.shape[1]) - J.T @ np.linalg.solve(J @ J.T, J)
    except np.linalg.LinAlgError:
        return np.eye(J.shape[1]) - np.linalg.pinv(J, rcond=rcond) @ J


def joint_centering_velocity(q, q_lower, q_upper, gain):
    """The secondary task of the redundant arm: ``z = -gain (q - q_mid) / (q_range / 2)``
    [rad/s], the negative gradient of ``sum(((q - q_mid) / (q_range / 2))^2) / 2`` scaled so
    that a joint at a limit is pushed back at ``gain`` rad/s (docs/design.md section 10.5)."""
    q = np.asarray(q, dtype=float)
    q_lower, q_upper = np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float)
    half = 0.5 * (q_upper - q_lower)
    return -float(gain) * (q - 0.5 * (q_upper + q_lower)) / half


def null_space_motion(J, V, q, q_lower, q_upper, null_gain, active_twist=0.05, JJt=None):
    """``s (I - J^+ J) z``: joint centering (:func:`joint_centering_velocity`) in the
    Jacobian's null space, faded by ``s = min(1, |V| / active_twist)`` so that an arm whose loop
    has converged or paused (zero twist ``V``) holds still. ``J`` maps it to nothing. ``JJt``
    is ``J J^T`` when the caller has it already."""
    scale = min(1.0, float(np.linalg.norm(V)) / active_twist) if active_twist > 0 else 1.0
    if null_gain <= 0.0 or scale <= 0.0:
        return np.zeros(np.asarray(J).shape[1])
    z = joint_centering_velocity(q, q_lower, q_upper, null_gain)
    J = np.asarray(J, dtype=float)
    try:  # (I - J^+ J) z = z - J^T (J J^T)^-1 J z, without forming the n x n projector
        return scale * (z - J.T @ np.linalg.solve(J @ J.T if JJt is None else JJt, J @ z))
    except np.linalg.LinAlgError:
        return scale * (null_space_projector(J) @ z)


def redundant_joint_velocity(J, V, q, q_lower, q_upper, damping, null_gain, active_twist=0.05):
    """Damped least squares for the task twist ``V`` plus joint centering in the null space:
    ``qdot = J^T (J J^T + damping^2 I)^-1 V + s (I - J^+ J) z`` (:func:`null_space_motion`).
    The null-space term changes ``J qdot`` by nothing."""
    return damped_least_squares(J, V, damping) + null_space_motion(
        J, V, q, q_lower, q_upper, null_gain, active_twist)
