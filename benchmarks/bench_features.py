"""Controller tick cost against the number of features (4, 16, 64, 256), each against OpenCV's
homography pair on the same points in the same run.

Points lie on a plane seen from a tilted camera, with 0.3 px noise. Our tick is
``TbzController.step`` (the general numpy path above 4 points: least squares and a
Levenberg-Marquardt polish), the peer ``cv2.findHomography`` (method 0) plus
``cv2.decomposeHomographyMat``. Best of ``--repeats``.

    python benchmarks/bench_features.py [--repeats 5]
"""

import argparse
import timeit

import numpy as np

from tbz_drake.control import TbzController
from tbz_drake.geometry import look_at
from tbz_drake.vision.camera import intrinsic_matrix, project_points


def best_us(fn, repeats, number):
    return min(timeit.repeat(fn, repeat=repeats, number=number)) / number * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    import cv2

    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    A_hat = intrinsic_matrix(900.0, 850.0, 330.0, 255.0, 1.55)
    rng = np.random.default_rng(0)
    X_star = look_at([0.0, 0.0, 0.6], [0.0, 0.0, 0.0], up_W=(1.0, 0.0, 0.0))
    X_now = look_at([0.05, -0.04, 0.65], [0.01, 0.0, 0.0], up_W=(1.0, 0.1, 0.0))
    ctrl = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.6)
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    print(f"{'features':>9s} {'tbz us/tick':>12s} {'OpenCV us':>10s} {'ratio':>7s}")
    for n in (4, 16, 64, 256):
        P = np.c_[rng.uniform(-0.12, 0.12, (n, 2)), np.zeros(n)]
        p_star = project_points(P, X_star, A)[0] + rng.normal(scale=0.3, size=(n, 2))
        p = project_points(P, X_now, A)[0] + rng.normal(scale=0.3, size=(n, 2))
        number = max(20, 4000 // n)
        ours = best_us(lambda: ctrl.step(p, p_star), args.repeats, number)

        def opencv_pair():
            G, _ = cv2.findHomography(p_star, p, 0)
            cv2.decomposeHomographyMat(G, A)

        peer = best_us(opencv_pair, args.repeats, number)
        print(f"{n:9d} {ours:12.1f} {peer:10.1f} {ours / peer:7.2f}")


if __name__ == "__main__":
    main()
