"""Small SE(3) helpers in pure numpy; poses are 4x4 homogeneous matrices ``X_AB``."""

import math

import numpy as np


def rotation_from_axis_angle(axis, angle):
    """Rodrigues' formula, eq. (34): ``rot(u, theta)`` for a (not necessarily unit) axis."""
    axis = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(axis)
    if norm == 0.0 or angle == 0.0:
        return np.eye(3)
    x, y, z = axis / norm
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def rotation_from_vector(rotvec):
    """``rot(v / |v|, |v|)`` for a rotation vector ``v`` [rad]."""
    rotvec = np.asarray(rotvec, dtype=float)
    return rotation_from_axis_angle(rotvec, float(np.linalg.norm(rotvec)))


def pose(R=None, p=None):
    """The 4x4 pose with rotation ``R`` (default identity) and translation ``p`` (default 0)."""
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    if p is not None:
        X[:3, 3] = p
    return X


def inverse(X_AB):
    """``X_BA`` from ``X_AB``."""
    R = X_AB[:3, :3]
    return pose(R.T, -R.T @ X_AB[:3, 3])


def rotation_angle(R):
    """Angle of a rotation matrix [rad], precise near 0 and pi."""
    s = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = 0.5 * (np.trace(R) - 1.0)
    return float(np.arctan2(s, c))


def pose_error(X_a, X_b):
    """``(distance [m], angle [rad])`` between two poses."""
    X_ab = inverse(X_a) @ X_b
    return float(np.linalg.norm(X_ab[:3, 3])), rotation_angle(X_ab[:3, :3])


def look_at(p_WC, p_WT, up_W=(0.0, 0.0, 1.0)):
    """Camera pose ``X_WC`` at ``p_WC`` with +z towards ``p_WT`` and +y (image down) away from
    ``up_W``, in Drake's camera convention."""
    p_WC = np.asarray(p_WC, dtype=float)
    z = np.asarray(p_WT, dtype=float) - p_WC
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up_W, dtype=float))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return pose(np.column_stack([x, y, z]), p_WC)


def screw_motion(w_B, v_B, dt):
    """``X_BB'`` (4x4): where a body B goes in ``dt`` [s] when its twist, expressed in B itself,
    is held at ``w_B`` [rad/s] and ``v_B`` [m/s] -- the exponential of the twist (a screw
    motion). Composed step by step, ``X_WB <- X_WB @ screw_motion(w_B, v_B, dt)`` is Euler's
    method on the group of poses: exact for a twist held over each step (:func:`screw_step`
    does that step in scalar arithmetic)."""
    R, p = _screw(w_B, v_B, dt)
    return np.array([[*R[0], p[0]], [*R[1], p[1]], [*R[2], p[2]], [0.0, 0.0, 0.0, 1.0]])


def screw_step(X_WB, w_B, v_B, dt):
    """``X_WB @ screw_motion(w_B, v_B, dt)`` with the poses as 16 floats (row-major), in scalar
    arithmetic: a free-flying camera's step, run every frame, where numpy's calls on 4x4
    arrays cost more than the arithmetic."""
    (a0, a1, a2, b0), (a3, a4, a5, b1), (a6, a7, a8, b2) = (
        X_WB[0:4], X_WB[4:8], X_WB[8:12])
    R, p = _screw(w_B, v_B, dt)
    out = []
    for r0, r1, r2, t in ((a0, a1, a2, b0), (a3, a4, a5, b1), (a6, a7, a8, b2)):
        out += (r0 * R[0][0] + r1 * R[1][0] + r2 * R[2][0],
                r0 * R[0][1] + r1 * R[1][1] + r2 * R[2][1],
                r0 * R[0][2] + r1 * R[1][2] + r2 * R[2][2],
                r0 * p[0] + r1 * p[1] + r2 * p[2] + t)
    out += (0.0, 0.0, 0.0, 1.0)
    return out


def _screw(w_B, v_B, dt):
    """``(R, p)`` of :func:`screw_motion` as nested tuples, in scalar arithmetic."""
    wx, wy, wz = (float(x) * dt for x in w_B)
    vx, vy, vz = (float(x) * dt for x in v_B)
    t2 = wx * wx + wy * wy + wz * wz
    if t2 < 1e-12:  # the series, exact to rounding there
        a, b, c = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
        c = (1.0 - a) / t2
    # K = [w]x and K^2 = w w^T - |w|^2 I; R = I + a K + b K^2, V = I + b K + c K^2.
    xx, yy, zz = wx * wx - t2, wy * wy - t2, wz * wz - t2
    xy, xz, yz = wx * wy, wx * wz, wy * wz
    R = ((1.0 + b * xx, -a * wz + b * xy, a * wy + b * xz),
         (a * wz + b * xy, 1.0 + b * yy, -a * wx + b * yz),
         (-a * wy + b * xz, a * wx + b * yz, 1.0 + b * zz))
    V = ((1.0 + c * xx, -b * wz + c * xy, b * wy + c * xz),
         (b * wz + c * xy, 1.0 + c * yy, -b * wx + c * yz),
         (-b * wy + c * xz, b * wx + c * yz, 1.0 + c * zz))
    p = tuple(V[i][0] * vx + V[i][1] * vy + V[i][2] * vz for i in range(3))
    return R, p


def quaternion_wxyz(X):
    """The unit quaternion ``(w, x, y, z)``, ``w >= 0``, of the rotation in the top-left 3x3
    of ``X`` (a pose or a rotation, as 16 or 9 floats row-major), in scalar arithmetic
    (Shepperd's method: the largest of the four squares first, for accuracy)."""
    k = 4 if len(X) == 16 else 3
    r00, r01, r02 = X[0], X[1], X[2]
    r10, r11, r12 = X[k], X[k + 1], X[k + 2]
    r20, r21, r22 = X[2 * k], X[2 * k + 1], X[2 * k + 2]
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(1.0 - trace + 2.0 * r00)
        q = ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    elif r11 >= r22:
        s = 2.0 * math.sqrt(1.0 - trace + 2.0 * r11)
        q = ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 - trace + 2.0 * r22)
        q = ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)
    return q if q[0] >= 0.0 else tuple(-c for c in q)
