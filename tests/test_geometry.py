"""The scalar pose helpers of ``tbz_drake.geometry`` against numpy's and Drake's own."""

import numpy as np
from pydrake.math import RollPitchYaw, RotationMatrix

from tbz_drake.geometry import pose, quaternion_wxyz, screw_motion, screw_step


def test_screw_step_is_the_pose_times_the_screw_motion():
    rng = np.random.default_rng(2)
    for w in ([0.0, 0.0, 0.0], [1e-8, 0.0, -2e-8], [0.3, -1.2, 0.7]):
        R = RotationMatrix(RollPitchYaw(rng.uniform(-3.0, 3.0, 3))).matrix()
        X = pose(R, rng.uniform(-1.0, 1.0, 3))
        v = rng.uniform(-0.5, 0.5, 3)
        stepped = np.reshape(screw_step(X.ravel().tolist(), w, v, 0.05), (4, 4))
        np.testing.assert_allclose(stepped, X @ screw_motion(w, v, 0.05), rtol=0, atol=1e-15)


def test_quaternion_wxyz_is_drakes_with_w_not_negative():
    rng = np.random.default_rng(3)
    angles = [rng.uniform(-np.pi, np.pi, 3) for _ in range(300)]
    # Each of Shepperd's four branches: the trace largest, then each diagonal entry.
    angles += [[0.0, 0.0, 0.0], [np.pi, 0.0, 0.0], [0.0, np.pi, 0.0], [0.0, 0.0, np.pi]]
    for rpy in angles:
        R = RotationMatrix(RollPitchYaw(rpy))
        q = quaternion_wxyz(R.matrix().ravel().tolist())
        assert q[0] >= 0.0
        np.testing.assert_allclose(q, R.ToQuaternion().wxyz(), rtol=0, atol=1e-15)
        X = pose(R.matrix(), [1.0, 2.0, 3.0])
        assert quaternion_wxyz(X.ravel().tolist()) == q
