"""Teach by showing and teach by zooming on the kinematic loop: the control law without the arm.

The arm is replaced by an end-effector that follows the commanded twist exactly
(:mod:`tbz_drake.control.kinematic`). Cameras use the paper's Section 6 intrinsics; the
controller knows only perturbed estimates of them and of the camera-to-hand rotation.

    python -m tbz_drake.app.demo
"""

import numpy as np

from tbz_drake.control import TbzController, beta0
from tbz_drake.control.kinematic import simulate_kinematic
from tbz_drake.geometry import inverse, look_at, pose, pose_error, rotation_from_vector
from tbz_drake.vision.camera import intrinsic_matrix, project_points

PHI = 1.53
A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, PHI)  # on-board camera
A_STAR = intrinsic_matrix(1596.0, 1597.0, 302.0, 272.0, PHI)  # fixed camera, zoomed in
A_HAT = intrinsic_matrix(868.0 * 1.08, 878.0 * 0.95, 330.0, 255.0, 1.55)
X_EC = pose(rotation_from_vector([0.0, 0.0, 0.0]), [-0.1003, 0.048, -0.048])
R_EC_HAT = rotation_from_vector([0.0725, 0.0, 0.0])  # eq. (63): a 4.2 deg best guess
P_WM = np.array([[-0.04, -0.04, 0.0], [0.04, -0.04, 0.0], [0.04, 0.04, 0.0], [-0.04, 0.04, 0.0]])
X_WF = look_at([0.0, 0.0, 1.6], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))  # faces the target


def _run(name, p_star, X_WC0, duration, X_WD=None):
    ctrl = TbzController(A_hat=A_HAT, R_EC_hat=R_EC_HAT, Z1_star_hat=0.8)
    run = simulate_kinematic(ctrl, p_WM=P_WM, A=A, X_EC=X_EC, X_WE0=X_WC0 @ inverse(X_EC),
                             p_star=p_star, duration=duration, X_WD=X_WD)
    pixel_error = np.linalg.norm(run.pixels[-1] - p_star, axis=1)
    line = (f"{name:22s} |e_w| {np.linalg.norm(run.e_w[-1]):.1e} rad   "
            f"|e_v| {np.linalg.norm(run.e_v[-1]):.1e}   pixel error per marker "
            + " / ".join(f"{e:.2f}" for e in pixel_error) + " px")
    if X_WD is not None:
        distance, angle = pose_error(run.X_WC[-1], X_WD)
        line += f"   pose error {distance * 1e3:.3f} mm, {np.degrees(angle):.4f} deg"
    print(line)


def main():
    print(__doc__.splitlines()[0])
    print(f"beta0 = {beta0(A, A_HAT, X_EC[:3, :3], R_EC_HAT):.3f} (> 0: Property 1 holds)")
    X_WD = look_at([0.01, -0.02, 0.8], [0.0, 0.0, 0.0], up_W=(0.0, 1.0, 0.0))
    X_WC0 = X_WD @ pose(rotation_from_vector([0.1, -0.12, 0.25]), [0.06, -0.05, -0.1])
    _run("teach by showing", project_points(P_WM, X_WD, A)[0], X_WC0, 20.0, X_WD)
    _run("teach by zooming", project_points(P_WM, X_WF, A_STAR)[0], X_WC0, 20.0)
    print("Teach by zooming matches point 1 exactly; the others keep the residual of an image "
          "that the on-board camera cannot reproduce exactly (docs/design.md section 5).")


if __name__ == "__main__":
    main()
