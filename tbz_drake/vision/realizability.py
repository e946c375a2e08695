"""How well can an on-board camera reproduce a desired image? (docs/design.md section 5)."""

import numpy as np

from tbz_drake.geometry import rotation_from_vector
from tbz_drake.vision.camera import project_points

#: How many times a step that does not lower the error is halved before the fit stops.
HALVINGS = 30


def _residual(p_WM, A, p_star, X_WC):
    pixels, _ = project_points(p_WM, X_WC, A)
    return (pixels - p_star).ravel()


def best_camera_pose(p_WM, A, p_star, X_WC_init, iterations=50):
    """The camera pose ``X_WC`` minimising the image error to ``p_star``, and its RMS [px].

    Gauss-Newton over a body-frame pose increment from ``X_WC_init`` (which must see every
    point), with a finite-difference Jacobian; a step that does not lower the error is halved
    until it does (the weak tilt-against-shift direction of close coplanar points can make a
    full step overshoot). The RMS is over markers, in pixels: the ``realizability_residual_px``
    of a run.
    """
    X = np.array(X_WC_init, dtype=float)
    r = _residual(p_WM, A, p_star, X)
    h = 1e-7
    for _ in range(iterations):
        J = np.empty((len(r), 6))
        for k in range(6):
            J[:, k] = (_residual(p_WM, A, p_star, _step(X, np.eye(6)[k] * h)) - r) / h
        delta = np.linalg.lstsq(J, -r, rcond=None)[0]
        for _ in range(HALVINGS):
            X_new = _step(X, delta)
            try:
                r_new = _residual(p_WM, A, p_star, X_new)
            except ValueError:  # a point behind the camera: too far a step
                r_new = None
            if r_new is not None and r_new @ r_new < r @ r:
                break
            delta = 0.5 * delta
        else:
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


def predicted_teach_floor(residual_px, sigma_px, num_features, frames=1):
    """The expected teach floor [px RMS]: the noise-free image error of the pose that best fits a
    desired image recorded with Gaussian noise ``sigma_px`` per coordinate, averaged over
    ``frames`` frames, for ``num_features`` features whose exact desired image is reproducible
    to ``residual_px`` RMS at best (the realisability residual).

    Linearised at the best pose: the fit moves the pose by ``J^+ n`` for the noise ``n``, so
    the noise-free error is ``r + J J^+ n``, where ``J J^+`` projects onto the 6-dimensional
    space of pose changes and ``r``, the residual, is orthogonal to it. Hence
    ``E|e|^2 = |r|^2 + 6 sigma^2 / frames`` over the ``2N`` coordinates, and the RMS over the
    features is ``sqrt(residual^2 + 6 sigma^2 / (N frames))`` (docs/design.md section 10.8)."""
    n = int(num_features)
    if n < 4:
        raise ValueError(f"num_features: needs at least 4, got {num_features}")
    if frames < 1:
        raise ValueError(f"frames: must be at least 1, got {frames}")
    return float(np.sqrt(residual_px ** 2 + 6.0 * sigma_px ** 2 / (n * frames)))
