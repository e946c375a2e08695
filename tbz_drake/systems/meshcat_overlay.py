"""Meshcat drawing of what the cameras see: both cameras' frustums and the rays from the
camera-in-hand to the markers (:class:`MeshcatOverlay`), live and in a recording."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.vision.camera import check_intrinsics

PREFIX = "/tbz"
FIXED_COLOR = Rgba(0.85, 0.35, 0.1, 1.0)
ONBOARD_COLOR = Rgba(0.1, 0.45, 0.9, 1.0)
RAY_COLOR = Rgba(0.1, 0.7, 0.3, 1.0)


def frustum_segments(A, width, height, depth):
    """``(start, end)`` (3, 8) line segments of a camera's viewing pyramid to ``depth`` [m], in
    the camera frame: four edges from the optical centre and the far rectangle."""
    A_inv = np.linalg.inv(check_intrinsics(A, "A"))
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    far = (corners @ A_inv.T) * depth
    start = np.concatenate([np.zeros((4, 3)), far])
    end = np.concatenate([far, np.roll(far, -1, axis=0)])
    return start.T, end.T


def _ray_pose(p_from, p_to):
    """The pose whose +z runs from ``p_from`` towards ``p_to``, and the distance."""
    d = np.asarray(p_to) - np.asarray(p_from)
    length = float(np.linalg.norm(d))
    z = d / max(length, 1e-12)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = RotationMatrix(np.column_stack([x, np.cross(z, x), z]))
    return RigidTransform(R, p_from), length


class MeshcatOverlay(LeafSystem):
    """Draws what the cameras see, once a frame (a periodic publish at ``rate_hz``).

    .. pydrake_system::

        name: MeshcatOverlay
        input_ports:
        - body_poses

    * the fixed camera's frustum at ``X_WF`` (``schedule`` is its zoom; ``None``: no fixed
      camera), narrowing as it zooms: drawn for the wide lens ``schedule(0)`` and scaled by
      the focal ratio each frame;
    * the on-board camera's frustum, at ``X_PC`` on body ``parent_body``;
    * a ray from the on-board camera to each marker ``p_BM`` on body ``marker_body``.

    While the ``meshcat`` instance is recording, every update is also saved into the recording
    at the simulation time (``time_in_recording``).
    """

    def __init__(self, meshcat, *, A, X_PC, parent_body, marker_body, p_BM, width, height,
                 schedule=None, X_WF=None, rate_hz=30.0, onboard_depth=0.25):
        super().__init__()
        self._meshcat = meshcat
        self._X_PC = X_PC if isinstance(X_PC, RigidTransform) else RigidTransform(np.asarray(X_PC))
        self._parent = int(parent_body)
        self._marker_body = int(marker_body)
        self._p_BM = np.asarray(p_BM, dtype=float)
        self._schedule = schedule
        self._poses = self.DeclareAbstractInputPort("body_poses",
                                                    AbstractValue.Make([RigidTransform()]))
        start, end = frustum_segments(A, width, height, onboard_depth)
        meshcat.SetLineSegments(f"{PREFIX}/onboard_camera", start, end, 2.0, ONBOARD_COLOR)
        for k in range(len(self._p_BM)):
            meshcat.SetLineSegments(f"{PREFIX}/rays/{k}", np.zeros((3, 1)),
                                    np.array([[0.0], [0.0], [1.0]]), 1.5, RAY_COLOR)
        if schedule is not None:
            X_WF = X_WF if isinstance(X_WF, RigidTransform) else RigidTransform(np.asarray(X_WF))
            depth = max(float(X_WF.translation()[2]), 0.1)  # down to about the table
            start, end = frustum_segments(schedule(0.0), width, height, depth)
            meshcat.SetLineSegments(f"{PREFIX}/fixed_camera/frustum", start, end, 2.0,
                                    FIXED_COLOR)
            meshcat.SetTransform(f"{PREFIX}/fixed_camera", X_WF)
            self._wide = np.asarray(schedule(0.0))
        self.DeclarePeriodicPublishEvent(1.0 / positive_scalar(rate_hz, "rate_hz"), 0.0,
                                         self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def _publish(self, context):
        t = context.get_time()
        meshcat = self._meshcat
        recording = {"time_in_recording": t}
        poses = self._poses.Eval(context)
        X_WC = poses[self._parent] @ self._X_PC
        meshcat.SetTransform(f"{PREFIX}/onboard_camera", X_WC, **recording)
        p_WM = poses[self._marker_body].multiply(self._p_BM.T).T
        for k, p in enumerate(p_WM):
            X, length = _ray_pose(X_WC.translation(), p)
            meshcat.SetTransform(f"{PREFIX}/rays/{k}", X, **recording)
            meshcat.SetProperty(f"{PREFIX}/rays/{k}", "scale", [1.0, 1.0, length], **recording)
        if self._schedule is not None:
            A = np.asarray(self._schedule(t))
            scale = [self._wide[0, 0] / A[0, 0], self._wide[1, 1] / A[1, 1], 1.0]
            meshcat.SetProperty(f"{PREFIX}/fixed_camera/frustum", "scale", scale, **recording)
