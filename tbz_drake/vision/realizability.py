"""How well can an on-board camera reproduce a desired image? (docs/design.md section 5)."""

import numpy as np

from tbz_drake.geometry import rotation_from_vector
from tbz_drake.vision.camera import project_points


def _residual(p_WM, A, p_star, X_WC):
    pixels, _ = project_points(p_WM, X_WC, A)
    return (pixels - p_star).ravel()


def best_camera_pose(p_WM, A, p_star, X_WC_init, iterations=50):
    """The camera pose ``X_WC`` minimising the image error to ``p_star``, and its RMS [px].

    Gauss-Newton over a body-frame pose increment from ``X_WC_init`` (which must see every
    point), with a finite-difference Jacobian. The RMS is over markers, in pixels: the
    ``realizability_residual_px`` of a run.
    """
    X = np.array(X_WC_init, dtype=float)
    r = _residual(p_WM, A, p_star, X)
    h = 1e-7
    for _ in range(iterations):
        J = np.empty((len(r), 6))
        for k in range(6):
            J[:, k] = (_residual(p_WM, A, p_star, _step(X, np.eye(6)[k] * h)) - r) / h
        delta = np.linalg.lstsq(J, -r, rcond=None)[0]
        X_new = _step(X, delta)
        r_new = _residual(p_WM, A, p_star, X_new)
        if r_new @ r_new >= r @ r:
            break
        X, r = X_new, r_new
        if np.linalg.norm(delta) < 1e-12:
            break
    rms = float(np.sqrt(np.mean(r.reshape(-1, 2) ** 2 @ np.ones(2))))
    return X, rms


def _step(X, delta):
    X = X.copy()
    X[:3, 3] += X[:3, :3] @ delta[3:]
    X[:3, :3] = X[:3, :3] @ rotation_from_vector(delta[:3])
    return X
