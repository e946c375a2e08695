"""``camera: !Ideal {...}``: exact projection of the markers, with optional noise, quantisation
and injected feature faults (fast; for tests and sweeps)."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.primitives import ConstantValueSource

from tbz_drake.cameras.base import CameraModel, CameraPorts
from tbz_drake.scene import body_poses_at
from tbz_drake.systems import IdealPointCamera, ZoomSchedule
from tbz_drake.vision.faults import FaultKind, Hidden

#: Below these ``|e_w|`` [rad] and ``|e_v|`` a run of the paper's laws has converged (they
#: reach ~1e-10 without noise).
CONVERGED_E_W = 1e-4
CONVERGED_E_V = 1e-4
#: A twist-settled controller has converged when its twist, averaged over the verdict window,
#: is below this with noise-free unquantised pixels [rad/s and m/s] ...
SETTLED = 1e-4
#: ... below this with quantised pixels ...
SETTLED_QUANTIZED = 2e-3
#: ... and below this times ``noise_px`` with pixel noise. The twist then carries the noise,
#: amplified by the weak tilt-against-shift direction of close features: at 0.5 px its mean
#: over a second was measured at 2.7e-3 to 6.8e-3 for every controller, seeds 3 and 4.
SETTLED_PER_PX = 2e-2


@dataclass
class FeatureFault:
    """A deliberate feature fault of the on-board ideal camera over ``[start, end)`` [s].

    ``kind: !Hidden {}`` reports marker ``marker`` (1-based) as not visible (an occlusion, or
    the marker leaving the view); ``kind: !Collinear {}`` reports it at the midpoint of the next
    two markers, so three image points are collinear and no homography is defined.
    """

    marker: int = 1
    """The marker (1-based)."""
    start: float = 0.0
    """When the fault begins [s]."""
    end: float = 0.0
    """When it ends [s] (exclusive)."""
    kind: FaultKind = field(default_factory=Hidden)
    """``!Hidden {}`` or ``!Collinear {}``."""

    def check(self, num_markers, name):
        """Raise ``ValueError`` naming the first invalid field."""
        if not 1 <= self.marker <= num_markers:
            raise ValueError(f"{name}.marker: must be from 1 to {num_markers}, got "
                             f"{self.marker}")
        if not (np.isfinite(self.start) and np.isfinite(self.end)
                and 0 <= self.start < self.end):
            raise ValueError(f"{name}: needs 0 <= start < end, got start {self.start}, end "
                             f"{self.end}")


@dataclass
class Ideal(CameraModel):
    """Exact projection of the target's feature points through the true intrinsics, at the
    camera rate (:class:`~tbz_drake.systems.IdealPointCamera`)."""

    noise_px: float = 0.0
    """The standard deviation of Gaussian noise added to every pixel coordinate of both
    cameras [px]."""
    quantize: bool = False
    """Round the pixel coordinates to whole pixels."""
    seed: int = 0
    """The seed of the pixel noise (the teaching camera uses ``seed + 1``)."""
    faults: list[FeatureFault] = field(default_factory=list)
    """Faults injected into the on-board camera (tests of lost features and degenerate
    geometry; see :class:`FeatureFault`)."""

    order = 0

    def check(self, scenario, name="camera"):
        if not np.isfinite(self.noise_px) or self.noise_px < 0:
            raise ValueError(f"{name}.noise_px: must be a finite number >= 0, got "
                             f"{self.noise_px}")
        if self.seed < 0:
            raise ValueError(f"{name}.seed: must be >= 0, got {self.seed}")
        for k, fault in enumerate(self.faults):
            fault.check(len(scenario.target.markers_T), f"{name}.faults[{k}]")

    def _args(self, scene, seed, with_rig):
        s = scene.scenario
        args = dict(marker_body=scene.plate, p_BM=s.target.markers_T, width=s.image_width,
                    height=s.image_height, rate_hz=s.camera_rate_hz, noise_px=self.noise_px,
                    quantize=self.quantize, seed=seed)
        if with_rig and scene.rig is not None:
            args.update(rig_body=scene.rig.body, directions_B=scene.rig.directions_B)
        return args

    @staticmethod
    def _ports(camera, recorded=None):
        vp = camera.GetOutputPort("vanishing_points") if camera.has_vanishing_points else None
        return CameraPorts(camera, camera.GetOutputPort("pixels"), camera.GetOutputPort("valid"),
                           vanishing_points=vp, recorded=recorded)

    def add_onboard(self, builder, scene):
        """The on-board camera on the flange at the true ``X_EC``, with the faults."""
        s = scene.scenario
        A = s.A.matrix()
        faults = [(f.marker - 1, f.start, f.end, f.kind) for f in self.faults]
        camera = builder.AddNamedSystem("onboard_camera", IdealPointCamera(
            schedule=ZoomSchedule(A, A), X_PC=scene.mount(s.X_EC.transform()),
            parent_body=scene.flange, faults=faults,
            **self._args(scene, self.seed, with_rig=True)))
        builder.Connect(scene.body_poses, camera.GetInputPort("body_poses"))
        return self._ports(camera)

    def add_zooming(self, builder, scene, teacher):
        """The fixed camera's projection through its zoom; it stops once the desired image is
        held."""
        camera = builder.AddNamedSystem("fixed_camera", IdealPointCamera(
            schedule=teacher.schedule(), X_PC=teacher.X_WF.transform(),
            **self._args(scene, self.seed + 1, with_rig=False)))
        builder.Connect(scene.body_poses, camera.GetInputPort("body_poses"))
        return self._ports(camera, recorded=camera.GetInputPort("recorded"))

    def add_at_pose(self, builder, scene, q):
        """The on-board camera's model with the body poses of the arm at ``q`` (the plant's
        positions)."""
        s = scene.scenario
        A = s.A.matrix()
        camera = builder.AddNamedSystem("teach_camera", IdealPointCamera(
            schedule=ZoomSchedule(A, A), X_PC=scene.mount(s.X_EC.transform()),
            parent_body=scene.flange, **self._args(scene, self.seed + 1, with_rig=True)))
        poses = builder.AddNamedSystem("teach_pose", ConstantValueSource(
            AbstractValue.Make(body_poses_at(scene.plant, q))))
        builder.Connect(poses.get_output_port(), camera.GetInputPort("body_poses"))
        return self._ports(camera)

    def pixel_noise_px(self):
        return float(self.noise_px)

    def error_bounds(self):
        return CONVERGED_E_W, CONVERGED_E_V

    def settled_twist(self):
        return max(SETTLED, SETTLED_PER_PX * self.noise_px,
                   SETTLED_QUANTIZED if self.quantize else 0.0)
