"""A kinematic closed loop without Drake: the end-effector follows the commanded twist exactly.

Useful for fast studies of the control law alone, and as the reference the Drake diagram is
compared against. The camera sees ideal projections of the markers with its true intrinsics.
"""

from dataclasses import dataclass

import numpy as np

from tbz_drake.control.rotation import angle_axis
from tbz_drake.geometry import rotation_from_vector
from tbz_drake.vision.camera import project_directions, project_points


@dataclass
class KinematicRun:
    """Time series of a kinematic run; rows are ticks."""

    t: np.ndarray
    X_WC: np.ndarray
    """(T, 4, 4) true camera poses."""
    e_w: np.ndarray
    """(T, 3) estimated rotation errors (eq. 38)."""
    e_v: np.ndarray
    """(T, 3) estimated translation errors (eq. 53)."""
    e_w_true: np.ndarray
    """(T, 3) true rotation error ``u theta`` of ``R_CD`` (eq. 32), when ``X_WD`` is given."""
    pixels: np.ndarray
    """(T, N, 2) current pixels."""
    status: list


def simulate_kinematic(controller, *, p_WM, A, X_EC, X_WE0, p_star, duration, dt=1e-2,
                       X_WD=None, directions_W=None, q_star=None):
    """Integrate ``X_WE`` under the controller's twist for ``duration`` seconds.

    Parameters
    ----------
    controller : TbzController
        Or any object with its ``step(p, p_star, q, q_star, n_held=...)``: the plane normal a
        tick returns (its diagnostics' ``n``) goes back in with the next.
    p_WM : (N, 3) array_like
        Marker positions in W [m]; row 0 is point 1.
    A : (3, 3) array_like
        True intrinsics of the on-board camera.
    X_EC : (4, 4) array_like
        True camera pose in E.
    X_WE0 : (4, 4) array_like
        Initial end-effector pose.
    p_star : (N, 2) array_like
        Desired pixels.
    X_WD : (4, 4) array_like, optional
        Desired camera pose, for the true rotation error.
    directions_W, q_star : array_like, optional
        World directions of a vanishing-point rig and their desired vanishing points, for a
        controller with the vanishing-point rotation.

    The twist is held over each step of ``dt`` and integrated exactly in E (body frame).
    """
    X_WE = np.array(X_WE0, dtype=float)
    X_EC = np.asarray(X_EC, dtype=float)
    steps = round(duration / dt)
    t, poses, e_w, e_v, e_true, pixels, status = [], [], [], [], [], [], []
    n_held = None
    for k in range(steps + 1):
        X_WC = X_WE @ X_EC
        p, _ = project_points(p_WM, X_WC, A)
        q = None if directions_W is None else project_directions(directions_W, X_WC, A)
        w_E, v_E, diag = controller.step(p, p_star, q, q_star, n_held=n_held)
        if diag.status == "ok" and np.all(np.isfinite(diag.n)):
            n_held = diag.n
        t.append(k * dt)
        poses.append(X_WC)
        e_w.append(diag.e_w)
        e_v.append(diag.e_v)
        pixels.append(p)
        status.append(diag.status)
        if X_WD is not None:
            u, theta = angle_axis(X_WC[:3, :3].T @ X_WD[:3, :3])
            e_true.append(u * theta)
        R_step = rotation_from_vector(w_E * dt)
        p_step = _left_jacobian(w_E * dt) @ (v_E * dt)
        X_WE = X_WE.copy()
        X_WE[:3, 3] += X_WE[:3, :3] @ p_step
        X_WE[:3, :3] = X_WE[:3, :3] @ R_step
    return KinematicRun(np.array(t), np.array(poses), np.array(e_w), np.array(e_v),
                        np.array(e_true) if e_true else np.zeros((0, 3)), np.array(pixels),
                        status)


def _left_jacobian(phi):
    """SO(3) left Jacobian, so that a constant body twist integrates exactly over one step."""
    theta = np.linalg.norm(phi)
    if theta < 1e-9:
        return np.eye(3)
    K = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]]) / theta
    return (np.eye(3) + (1.0 - np.cos(theta)) / theta * K
            + (theta - np.sin(theta)) / theta * (K @ K))
