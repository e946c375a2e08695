"""Small input checks shared by the math layer.

Every check raises ``ValueError`` with one line that names the argument and the problem.
"""

import numpy as np


def finite_array(value, name, shape=None):
    """Return ``value`` as a float array, checking that it is finite and, if given, its shape.

    ``shape`` may contain ``None`` for a free dimension, e.g. ``(None, 2)``.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be numeric ({error})") from None
    if shape is not None:
        ok = array.ndim == len(shape) and all(
            want is None or want == have for want, have in zip(shape, array.shape, strict=False))
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise ValueError(f"{name} must have shape {want}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains a non-finite value")
    return array


def finite_scalar(value, name):
    """Return ``value`` as a finite float."""
    array = finite_array(value, name, shape=())
    return float(array)


def positive_scalar(value, name):
    """Return ``value`` as a finite float that is > 0."""
    scalar = finite_scalar(value, name)
    if scalar <= 0.0:
        raise ValueError(f"{name} must be positive, got {scalar:g}")
    return scalar


def rotation_matrix(value, name, tol=1e-6):
    """Return ``value`` as a 3x3 rotation matrix (orthonormal, det +1 within ``tol``)."""
    R = finite_array(value, name, shape=(3, 3))
    if np.abs(R.T @ R - np.eye(3)).max() > tol or abs(np.linalg.det(R) - 1.0) > tol:
        raise ValueError(f"{name} is not a rotation matrix (R^T R != I or det R != 1)")
    return R


def pose_matrix(value, name):
    """Return ``value`` as a 4x4 homogeneous rigid transform, checking its rotation block."""
    X = finite_array(value, name, shape=(4, 4))
    rotation_matrix(X[:3, :3], f"{name} rotation block")
    if np.abs(X[3] - [0.0, 0.0, 0.0, 1.0]).max() > 1e-9:
        raise ValueError(f"{name} must have last row [0, 0, 0, 1]")
    return X


def homogeneous_points(points, name, min_count=1):
    """Return pixel or image points as an ``(N, 3)`` homogeneous array.

    ``(N, 2)`` inputs get a third coordinate of 1; ``(N, 3)`` inputs are taken as they are.
    """
    p = finite_array(points, name)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"{name} must have shape (N, 2) or (N, 3), got {p.shape}")
    if p.shape[0] < min_count:
        raise ValueError(f"{name} needs at least {min_count} points, got {p.shape[0]}")
    if p.shape[1] == 2:
        p = np.column_stack([p, np.ones(len(p))])
    return p
