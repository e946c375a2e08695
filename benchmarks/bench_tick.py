"""Cost of one full controller tick against OpenCV's homography pair, in the same process.

Our tick: homography from the pixels, Euclidean homography, normalisation, rotation estimate,
rotation error, depth ratio, both control laws (``TbzController.step``). The peer:
``cv2.findHomography`` (method 0) plus ``cv2.decomposeHomographyMat`` on the same inputs, which
does less (no control laws). Each figure is the best of several repeats (the machine is shared);
the ratio is ours over the peer's, so <= 1.0 means no slower.

    python benchmarks/bench_tick.py [--repeats 7] [--number 5000]
"""

import argparse
import timeit

import numpy as np

from tbz_drake.control import TbzController
from tbz_drake.vision.camera import intrinsic_matrix


def best_us(fn, repeats, number):
    return min(timeit.repeat(fn, repeat=repeats, number=number)) / number * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=5000)
    args = parser.parse_args()
    try:
        import cv2
    except ImportError:
        raise SystemExit("bench_tick needs opencv-python-headless (pip install -e '.[test]')"
                         ) from None

    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    A_hat = intrinsic_matrix(900.0, 850.0, 330.0, 255.0, 1.55)
    p_star = np.array([[200.0, 150.0], [450.0, 160.0], [440.0, 380.0], [210.0, 370.0]])
    p = p_star + np.array([[5.0, 3.0], [-4.0, 2.0], [3.0, -6.0], [1.0, 4.0]])
    fast = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.4)
    general = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.4, fast=False)

    def opencv_pair():
        G, _ = cv2.findHomography(p_star, p, 0)
        cv2.decomposeHomographyMat(G, A)

    rows = [
        ("tbz tick (4 points, scalar kernel)",
         best_us(lambda: fast.step(p, p_star), args.repeats, args.number)),
        ("tbz tick (4 points, numpy path)",
         best_us(lambda: general.step(p, p_star), args.repeats, args.number // 10)),
        ("cv2.findHomography + decomposeHomographyMat",
         best_us(opencv_pair, args.repeats, args.number)),
    ]
    peer = rows[-1][1]
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}")
    print(f"{'':46s} {'us/tick':>9s} {'ratio':>7s}")
    for name, us in rows:
        print(f"{name:46s} {us:9.1f} {us / peer:7.2f}")


if __name__ == "__main__":
    main()
