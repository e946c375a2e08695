"""The Meshcat overlay alone: fixed body poses in, a forced publish, and the frustum and rays
it set in a real (local) Meshcat."""

import msgpack
import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.geometry import StartMeshcat
from pydrake.math import RigidTransform

from tbz_drake.systems import MeshcatOverlay, ZoomSchedule
from tbz_drake.systems.meshcat_overlay import PREFIX, frustum_segments
from tbz_drake.vision.camera import intrinsic_matrix

A = intrinsic_matrix(868.0, 878.0, 345.0, 245.0, 1.53)
A_F = intrinsic_matrix(571.0, 571.0, 302.0, 272.0, 1.53)
A_STAR = intrinsic_matrix(1596.0, 1597.0, 302.0, 272.0, 1.53)


@pytest.fixture(scope="module")
def meshcat():
    return StartMeshcat()


def transform(meshcat, path):
    return np.reshape(msgpack.unpackb(meshcat._GetPackedTransform(path))["matrix"], (4, 4)).T


def scale(meshcat, path):
    return msgpack.unpackb(meshcat._GetPackedProperty(path, "scale"))["value"]


def test_the_overlay_draws_the_cameras_and_the_rays_to_the_markers(meshcat):
    p_BM = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    X_PC = RigidTransform([0.0, 0.0, 0.05])
    X_WF = RigidTransform([0.6, 0.0, 1.2])
    dut = MeshcatOverlay(meshcat, A=A, X_PC=X_PC, parent_body=1, marker_body=2, p_BM=p_BM,
                         width=640, height=480, schedule=ZoomSchedule(A_F, A_STAR, 0.0, 1.0),
                         X_WF=X_WF)
    X_WP, X_WB = RigidTransform([0.1, 0.2, 0.5]), RigidTransform([0.6, 0.0, 0.0])
    context = dut.CreateDefaultContext()
    dut.get_input_port().FixValue(context, AbstractValue.Make([RigidTransform(), X_WP, X_WB]))
    context.SetTime(0.5)
    dut.ForcedPublish(context)
    X_WC = (X_WP @ X_PC).GetAsMatrix4()
    np.testing.assert_allclose(transform(meshcat, f"{PREFIX}/onboard_camera"), X_WC)
    for k, p_B in enumerate(p_BM):
        ray = transform(meshcat, f"{PREFIX}/rays/{k}")
        np.testing.assert_allclose(ray[:3, 3], X_WC[:3, 3])
        p_W = X_WB.multiply(p_B)
        length = np.linalg.norm(p_W - X_WC[:3, 3])
        np.testing.assert_allclose(scale(meshcat, f"{PREFIX}/rays/{k}"), [1.0, 1.0, length])
        # The ray's +z points at the marker.
        np.testing.assert_allclose(ray[:3, 2], (p_W - X_WC[:3, 3]) / length, atol=1e-12)
    np.testing.assert_allclose(transform(meshcat, f"{PREFIX}/fixed_camera"),
                               X_WF.GetAsMatrix4())
    # Halfway through the zoom the fixed camera's frustum narrows by the focal ratio.
    A_half = 0.5 * (A_F + A_STAR)
    np.testing.assert_allclose(scale(meshcat, f"{PREFIX}/fixed_camera/frustum"),
                               [A_F[0, 0] / A_half[0, 0], A_F[1, 1] / A_half[1, 1], 1.0])


def test_the_frustum_reaches_the_image_corners_at_its_depth():
    start, end = frustum_segments(A, 640, 480, 0.25)
    assert start.shape == end.shape == (3, 8)
    far = end[:, :4].T
    np.testing.assert_allclose(far[:, 2], 0.25)
    pixels = far @ A.T / far[:, 2:]
    np.testing.assert_allclose(pixels[:, :2], [[0, 0], [640, 0], [640, 480], [0, 480]],
                               atol=1e-9)
