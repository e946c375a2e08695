"""The Scenario: everything a run needs, loadable from YAML with ``yaml_load_typed``.

Every quantity has a default, so ``Scenario()`` is the default teach-by-zooming run; a YAML file
overrides any subset of fields. Angles in YAML are degrees; lengths metres; pixels pixels.
"""

import dataclasses
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw

from tbz_drake.vision.camera import intrinsic_matrix

#: Marker centres in the plate frame T (top surface z = 0); must match models/target.sdf.
DEFAULT_MARKERS_T = [[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0],
                     [-0.05, 0.05, 0.0]]


#: Bar directions of models/vp_rig.sdf in the rig frame: x, y, z and (1, 1, 1)/sqrt(3).
VP_DIRECTIONS = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                 [0.5773502691896258, 0.5773502691896258, 0.5773502691896258]]


@dataclass
class Intrinsics:
    """Parameters of eq. (9): ``l1, l2`` [px], principal point ``u0, v0`` [px], ``phi`` [rad]."""

    l1: float = 868.0
    l2: float = 878.0
    u0: float = 345.0
    v0: float = 245.0
    phi: float = 1.53

    def matrix(self):
        return intrinsic_matrix(self.l1, self.l2, self.u0, self.v0, self.phi)


@dataclass
class Pose:
    """A pose from a translation [m] and roll-pitch-yaw angles [deg]."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def transform(self):
        return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), np.asarray(self.xyz))

    def matrix(self):
        return self.transform().GetAsMatrix4()


@dataclass
class Gains:
    """Control gains in SI units: ``lambda_w`` [1/s] (eq. 42), ``k_n0`` [m^2/s], ``k_n1``,
    ``k_n2`` [1/s] (eqs. 60-61)."""

    lambda_w: float = 1.0
    k_n0: float = 1.0
    k_n1: float = 0.5
    k_n2: float = 0.5

    def as_dict(self):
        return dataclasses.asdict(self)


@dataclass
class Scenario:
    """A teach-by-zooming (``tbz``) or teach-by-showing (``tbs``) run.

    Cameras default to the paper's Section 6 intrinsics: on-board ``A`` (868/878, centre
    345/245), fixed ``A_f`` (571/571, centre 302/272) zoomed to ``A_star`` (1596/1597), skew
    1.53 rad for both. ``A_hat`` and ``X_EC_hat`` are the controller's best guesses; ``A`` and
    ``X_EC`` are the truth the simulation uses.
    """

    mode: str = "tbz"
    rotation_estimate: str = "planar"
    camera: str = "ideal"
    """``ideal`` (exact projection of the marker centres, fast) or ``rendered`` (Drake's VTK
    renderer and a feature extractor on the pixels; the target model's 4 markers only)."""
    features: str = "markers"
    """Rendered cameras only: ``markers`` (colour detection every frame) or ``klt``
    (pyramidal Lucas-Kanade tracking initialised from the detections; needs OpenCV)."""
    render_supersample: int = 1
    """Rendered cameras: render this many times finer and average blocks (anti-aliasing).
    1 is fastest; 2 cuts the centroid noise from ~0.04 to ~0.013 px, and the final pose
    wander about 4x, for 4x the render cost (README, "Rendered cameras")."""
    render_backend: str = ""
    """``RenderEngineVtkParams.backend``: ``""`` (Drake chooses), ``EGL`` or ``GLX``."""
    A: Intrinsics = field(default_factory=Intrinsics)
    A_hat: Intrinsics = field(default_factory=lambda: Intrinsics(900.0, 850.0, 335.0, 255.0, 1.55))
    A_f: Intrinsics = field(default_factory=lambda: Intrinsics(571.0, 571.0, 302.0, 272.0, 1.53))
    A_star: Intrinsics = field(
        default_factory=lambda: Intrinsics(1596.0, 1597.0, 302.0, 272.0, 1.53))
    image_width: int = 640
    image_height: int = 480
    X_EC: Pose = field(default_factory=lambda: Pose([0.06, 0.0, 0.02], [0.0, 0.0, 0.0]))
    X_EC_hat: Pose = field(default_factory=lambda: Pose([0.06, 0.0, 0.02], [4.15, 0.0, 0.0]))
    X_WT: Pose = field(default_factory=lambda: Pose([0.6, 0.0, 0.0], [0.0, 0.0, 0.0]))
    markers_T: list[list[float]] = field(default_factory=lambda: [list(m) for m in DEFAULT_MARKERS_T])
    X_WV: Pose = field(default_factory=lambda: Pose([0.6, 0.14, 0.0], [0.0, 0.0, 30.0]))
    """Pose of the vanishing-point rig, in the scene only with ``rotation_estimate:
    vanishing_points``."""
    X_WF: Pose = field(default_factory=lambda: Pose([0.6, 0.0, 1.2], [180.0, 0.0, 90.0]))
    zoom_start: float = 0.0
    zoom_end: float = 1.0
    # About 10 cm and 12 deg from the pose that best reproduces the default desired image.
    q0: list[float] = field(
        default_factory=lambda: [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654])
    q_teach: list[float] = field(
        default_factory=lambda: [0.135, 0.419, -0.294, -1.157, 0.173, 1.593, 1.347])
    gains: Gains = field(default_factory=Gains)
    Z1_star_hat: float = 0.6
    noise_px: float = 0.0
    quantize: bool = False
    seed: int = 0
    camera_rate_hz: float = 30.0
    control_rate_hz: float = 30.0
    duration: float = 20.0
    time_step: float = 2e-3
    converged_e_w: Optional[float] = None
    """A run has converged when ``|e_w|`` ends below this [rad]; default 1e-4 with ideal
    cameras, 1e-2 with rendered ones (noise-limited; :mod:`tbz_drake.run`)."""
    converged_e_v: Optional[float] = None
    """Likewise for ``|e_v|``; default 1e-4 ideal, 2e-3 rendered."""

    def check(self):
        """Raise ``ValueError`` naming the first invalid field."""
        if self.mode not in ("tbz", "tbs"):
            raise ValueError(f"mode: must be 'tbz' or 'tbs', got {self.mode!r}")
        if self.rotation_estimate not in ("planar", "vanishing_points"):
            raise ValueError(f"rotation_estimate: must be 'planar' or 'vanishing_points', "
                             f"got {self.rotation_estimate!r}")
        if self.rotation_estimate == "vanishing_points" and self.mode == "tbz":
            raise ValueError(
                "rotation_estimate: 'vanishing_points' is invalid in teach by zooming: the "
                "desired image came from another camera, whose vanishing points scale with its "
                "focal length (DESIGN.md 2.4); use 'planar'")
        if self.camera not in ("ideal", "rendered"):
            raise ValueError(f"camera: must be 'ideal' or 'rendered', got {self.camera!r}")
        if self.features not in ("markers", "klt"):
            raise ValueError(f"features: must be 'markers' or 'klt', got {self.features!r}")
        if self.render_backend not in ("", "EGL", "GLX"):
            raise ValueError(f"render_backend: must be '', 'EGL' or 'GLX', got "
                             f"{self.render_backend!r}")
        if not (isinstance(self.render_supersample, int) and 1 <= self.render_supersample <= 4):
            raise ValueError(f"render_supersample: must be an integer from 1 to 4, got "
                             f"{self.render_supersample!r}")
        if self.camera == "rendered":
            if self.rotation_estimate != "planar":
                raise ValueError("rotation_estimate: rendered cameras detect the target's "
                                 "markers only; use 'planar' (or camera: ideal)")
            if [[float(x) for x in m] for m in self.markers_T] != DEFAULT_MARKERS_T:
                raise ValueError("markers_T: rendered cameras see models/target.sdf, whose "
                                 "markers are fixed; leave markers_T at its default")
            if self.noise_px or self.quantize:
                raise ValueError("noise_px: pixel noise and quantize apply to ideal cameras "
                                 "only; rendered features carry the renderer's own errors")
        for name in ("A", "A_hat", "A_f", "A_star"):
            try:
                getattr(self, name).matrix()
            except ValueError as error:
                raise ValueError(f"{name}: {error}") from None
        for name in ("duration", "time_step", "camera_rate_hz", "control_rate_hz",
                     "Z1_star_hat"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name}: must be a positive finite number, got {value}")
        for name, value in self.gains.as_dict().items():
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"gains.{name}: must be a positive finite number, got {value}")
        for name in ("converged_e_w", "converged_e_v"):
            value = getattr(self, name)
            if value is not None and (not np.isfinite(value) or value <= 0):
                raise ValueError(f"{name}: must be a positive finite number, got {value}")
        if len(self.markers_T) < 4 or any(len(m) != 3 for m in self.markers_T):
            raise ValueError("markers_T: needs at least 4 points of 3 coordinates")
        for name in ("q0", "q_teach"):
            if len(getattr(self, name)) != 7:
                raise ValueError(f"{name}: needs 7 joint angles")
        if self.zoom_end < self.zoom_start:
            raise ValueError("zoom_end: must not be before zoom_start")
        return self


def load_scenario(path=None, text=None):
    """A :class:`Scenario` from a YAML file and/or an inline YAML string (the string wins)."""
    scenario = Scenario()
    if path is not None:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path), defaults=scenario)
    if text is not None:
        scenario = yaml_load_typed(schema=Scenario, data=text, defaults=scenario)
    return scenario.check()
