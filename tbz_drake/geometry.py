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
    method on the group of poses: exact for a twist held over each step. Scalar arithmetic:
    this runs on every frame of a free-flying camera."""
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
    p = [V[i][0] * vx + V[i][1] * vy + V[i][2] * vz for i in range(3)]
    return np.array([[*R[0], p[0]], [*R[1], p[1]], [*R[2], p[2]], [0.0, 0.0, 0.0, 1.0]])
