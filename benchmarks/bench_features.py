"""Controller tick cost against the number of features (4, 16, 64, 256), each against OpenCV's
homography pair on the same points in the same run.

Points lie on a plane. The camera moves along a 60-frame path towards the desired view (a 30 Hz
servo), with 0.3 px noise on every frame; the desired image is fixed. Our tick is
``TbzController.step`` over the path, frame after frame, as the loop calls it: above 4 points
the fast path of :func:`tbz_drake.vision.homography.fast_homography`, on its compiled kernel
when numba is installed (the ``fast`` extra; the first line says which). The ``numpy`` column
is the fast path's numpy code, and ``general`` the general numpy path (``fast=False``), as the
tick was before the fast path. The peer is ``cv2.findHomography`` (method 0) plus
``cv2.decomposeHomographyMat`` on the same
frames. Each figure is the best of ``--repeats`` passes over the path, in microseconds per
frame; the ratio is ours to OpenCV's.

    python benchmarks/bench_features.py [--repeats 7]
"""

import argparse
import time

import numpy as np

from tbz_drake.control import TbzController
from tbz_drake.geometry import look_at
from tbz_drake.vision.camera import intrinsic_matrix, project_points

FRAMES = 60


def per_frame_us(fn, frames, repeats):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for p in frames:
            fn(p)
        best = min(best, time.perf_counter() - start)
    return best / len(frames) * 1e6


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    import cv2

    from tbz_drake.vision import _homography_kernel

    A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
    A_hat = intrinsic_matrix(900.0, 850.0, 330.0, 255.0, 1.55)
    rng = np.random.default_rng(0)
    X_star = look_at([0.0, 0.0, 0.6], [0.0, 0.0, 0.0], up_W=(1.0, 0.0, 0.0))
    compiled = _homography_kernel.kernel()
    if compiled is not None:
        import numba

        kind = f"compiled kernel (numba {numba.__version__})"
    else:
        kind = "numpy (numba not installed)"
    print(f"OpenCV {cv2.__version__}, numpy {np.__version__}; {FRAMES} frames a pass; "
          f"tbz: {kind}")
    print(f"{'features':>9s} {'tbz us/tick':>12s} {'numpy':>8s} {'general':>8s} "
          f"{'OpenCV us':>10s} {'ratio':>7s}")
    for n in (4, 16, 64, 256):
        P = np.c_[rng.uniform(-0.12, 0.12, (n, 2)), np.zeros(n)]
        p_star = project_points(P, X_star, A)[0] + rng.normal(scale=0.3, size=(n, 2))
        frames = []
        for k in range(FRAMES):
            s = k / FRAMES
            eye = np.array([0.05, -0.04, 0.65]) * (1 - s) + np.array([0.0, 0.0, 0.6]) * s
            X = look_at(eye, [0.01 * (1 - s), 0.0, 0.0], up_W=(1.0, 0.1 * (1 - s), 0.0))
            frames.append(project_points(P, X, A)[0] + rng.normal(scale=0.3, size=(n, 2)))
        ctrl = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.6)
        ours = per_frame_us(lambda p, c=ctrl, d=p_star: c.step(p, d), frames, args.repeats)

        saved = _homography_kernel._KERNEL[:]
        _homography_kernel._KERNEL[:] = [None]  # the fast path's numpy code
        try:
            numpy_path = per_frame_us(lambda p, c=ctrl, d=p_star: c.step(p, d), frames,
                                      args.repeats)
        finally:
            _homography_kernel._KERNEL[:] = saved
        general = TbzController(A_hat=A_hat, R_EC_hat=np.eye(3), Z1_star_hat=0.6, fast=False)
        cold = per_frame_us(lambda p, c=general, d=p_star: c.step(p, d), frames,
                           max(1, args.repeats // 3))

        def opencv_pair(p, p_star=p_star):
            G, _ = cv2.findHomography(p_star, p, 0)
            cv2.decomposeHomographyMat(G, A)

        peer = per_frame_us(opencv_pair, frames, args.repeats)
        print(f"{n:9d} {ours:12.1f} {numpy_path:8.1f} {cold:8.1f} {peer:10.1f} "
              f"{ours / peer:7.2f}")


if __name__ == "__main__":
    main()
