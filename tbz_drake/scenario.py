"""The Scenario: everything a run needs, loadable from YAML with ``yaml_load_typed``.

Every quantity has a default, so ``Scenario()`` is the default teach-by-zooming run; a YAML file
overrides any subset of fields. Angles in YAML are degrees; lengths metres; pixels pixels.
"""

import dataclasses
import difflib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw

from tbz_drake.control.depth import DepthParams
from tbz_drake.control.refine import RefineParams
from tbz_drake.vision.camera import intrinsic_matrix

#: Marker centres in the plate frame T (top surface z = 0); must match models/target.sdf.
DEFAULT_MARKERS_T = [[-0.05, -0.05, 0.0], [0.05, -0.05, 0.0], [0.05, 0.05, 0.0],
                     [-0.05, 0.05, 0.0]]


#: Marker centres of models/target_grid.sdf (``target: grid``): a 4x4 grid, 4 cm apart, x fastest.
GRID_MARKERS_T = [[x, y, 0.0] for y in (-0.06, -0.02, 0.02, 0.06) for x in (-0.06, -0.02, 0.02, 0.06)]

#: ``Scenario.target`` -> the model file in models/ and its marker centres.
TARGETS = {"discs": ("target.sdf", DEFAULT_MARKERS_T), "grid": ("target_grid.sdf", GRID_MARKERS_T)}


#: Bar directions of models/vp_rig.sdf in the rig frame: x, y, z and (1, 1, 1)/sqrt(3).
VP_DIRECTIONS = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                 [0.5773502691896258, 0.5773502691896258, 0.5773502691896258]]


@dataclass
class Intrinsics:
    """Parameters of eq. (9): ``l1, l2`` [px], principal point ``u0, v0`` [px], ``phi`` [rad]."""

    l1: float = 868.0
    """Focal length times the horizontal pixel density [px] (eq. 9)."""
    l2: float = 878.0
    """Focal length times the vertical pixel density [px]."""
    u0: float = 345.0
    """Principal point, column [px]."""
    v0: float = 245.0
    """Principal point, row [px]."""
    phi: float = 1.53
    """Angle between the image axes [rad] (pi/2 for no skew)."""

    def matrix(self):
        return intrinsic_matrix(self.l1, self.l2, self.u0, self.v0, self.phi)


@dataclass
class Pose:
    """A pose from a translation [m] and roll-pitch-yaw angles [deg]."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Translation [m]."""
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Roll, pitch and yaw [deg] (Drake's ``RollPitchYaw``: about fixed x, then y, then z)."""

    def transform(self):
        return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), np.asarray(self.xyz))

    def matrix(self):
        return self.transform().GetAsMatrix4()


@dataclass
class Gains:
    """Control gains in SI units: ``lambda_w`` [1/s] (eq. 42), ``k_n0`` [m^2/s], ``k_n1``,
    ``k_n2`` [1/s] (eqs. 60-61)."""

    lambda_w: float = 1.0
    """The rotation gain of eq. (42) [1/s]."""
    k_n0: float = 1.0
    """The constant part of ``lambda_v`` in eq. (61) [m^2/s]."""
    k_n1: float = 0.5
    """The nonlinear damping gain on ``Z1_hat^2`` in eq. (60) [1/s]."""
    k_n2: float = 0.5
    """The nonlinear damping gain on ``Z1_hat^2 |e_v|^2`` in eq. (60) [1/s]."""

    def as_dict(self):
        return dataclasses.asdict(self)


@dataclass
class FeatureFault:
    """A deliberate feature fault of the on-board ideal camera over ``[start, end)`` [s].

    ``kind: hidden`` reports marker ``marker`` (1-based) as not visible (an occlusion, or the
    marker leaving the view); ``kind: collinear`` reports it at the midpoint of the next two
    markers, so three image points are collinear and no homography is defined.
    """

    marker: int = 1
    """The marker (1-based)."""
    start: float = 0.0
    """When the fault begins [s]."""
    end: float = 0.0
    """When it ends [s] (exclusive)."""
    kind: str = "hidden"
    """``hidden`` or ``collinear``."""


@dataclass
class Scenario:
    """A teach-by-zooming (``tbz``) or teach-by-showing (``tbs``) run.

    Cameras default to the paper's Section 6 intrinsics: on-board ``A`` (868/878, centre
    345/245), fixed ``A_f`` (571/571, centre 302/272) zoomed to ``A_star`` (1596/1597), skew
    1.53 rad for both. ``A_hat`` and ``X_EC_hat`` are the controller's best guesses; ``A`` and
    ``X_EC`` are the truth the simulation uses.
    """

    mode: str = "tbz"
    """``tbz`` (teach by zooming: the desired image is the zoomed fixed camera's) or ``tbs``
    (teach by showing: the on-board camera's own, taken at ``q_teach``)."""
    rotation_estimate: str = "planar"
    """``planar`` (the rotation from the homography, eqs. 24-25) or ``vanishing_points``
    (from the vanishing points of a rig of bars; teach by showing only)."""
    camera: str = "ideal"
    """``ideal`` (exact projection of the marker centres, fast) or ``rendered`` (Drake's VTK
    renderer and a feature extractor on the pixels; the target model's 4 markers only)."""
    target: str = "discs"
    """The target plate: ``discs`` (models/target.sdf, 4 coloured discs) or ``grid``
    (models/target_grid.sdf, 16 discs on a 4x4 grid: 4 coloured anchors and 12 magenta discs).
    With ``grid`` and ``markers_T`` left at its default, ``markers_T`` becomes the grid's."""
    features: str = "markers"
    """Rendered cameras only: ``markers`` (colour detection every frame) or ``klt``
    (pyramidal Lucas-Kanade tracking initialised from the detections; needs OpenCV)."""
    render_supersample: int = 1
    """Rendered cameras: render this many times finer and average blocks (anti-aliasing).
    1 is fastest; 2 cuts the centroid noise from ~0.04 to ~0.013 px, and the final pose
    wander about 4x, for 4x the render cost (docs/cameras.md)."""
    render_backend: str = ""
    """``RenderEngineVtkParams.backend``: ``""`` (Drake chooses), ``EGL`` or ``GLX``."""
    A: Intrinsics = field(default_factory=Intrinsics)
    """The on-board camera's true intrinsics (eq. 9)."""
    A_hat: Intrinsics = field(default_factory=lambda: Intrinsics(900.0, 850.0, 335.0, 255.0, 1.55))
    """The controller's estimate of ``A`` (it never sees the truth)."""
    A_f: Intrinsics = field(default_factory=lambda: Intrinsics(571.0, 571.0, 302.0, 272.0, 1.53))
    """The fixed camera's intrinsics before the zoom."""
    A_star: Intrinsics = field(
        default_factory=lambda: Intrinsics(1596.0, 1597.0, 302.0, 272.0, 1.53))
    """The fixed camera's intrinsics after the zoom, when the desired image is recorded."""
    image_width: int = 640
    """Image width of both cameras [px]."""
    image_height: int = 480
    """Image height of both cameras [px]."""
    X_EC: Pose = field(default_factory=lambda: Pose([0.06, 0.0, 0.02], [0.0, 0.0, 0.0]))
    """The on-board camera's true pose in the end-effector frame E."""
    X_EC_hat: Pose = field(default_factory=lambda: Pose([0.06, 0.0, 0.02], [4.15, 0.0, 0.0]))
    """The controller's estimate of ``X_EC`` (its rotation is ``R_EC_hat``, eq. 63)."""
    X_WT: Pose = field(default_factory=lambda: Pose([0.6, 0.0, 0.0], [0.0, 0.0, 0.0]))
    """The target plate's pose in the world W."""
    markers_T: list[list[float]] = field(default_factory=lambda: [list(m) for m in DEFAULT_MARKERS_T])
    """The features' centres in the plate frame T [m]: at least 4 coplanar points, no 3 on a
    line."""
    X_WV: Pose = field(default_factory=lambda: Pose([0.6, 0.14, 0.0], [0.0, 0.0, 30.0]))
    """Pose of the vanishing-point rig, in the scene only with ``rotation_estimate:
    vanishing_points``."""
    occluder: Optional[Pose] = None
    """Where to put an occluder (models/occluder.sdf, a dark 1 cm sphere) in the world, to test
    features hidden behind another object; none by default."""
    X_WF: Pose = field(default_factory=lambda: Pose([0.6, 0.0, 1.2], [180.0, 0.0, 90.0]))
    """The fixed camera's pose in the world."""
    zoom_start: float = 0.0
    """When the fixed camera starts zooming from ``A_f`` towards ``A_star`` [s]."""
    zoom_end: float = 1.0
    """When the zoom ends and the desired image is recorded [s]."""
    # About 10 cm and 12 deg from the pose that best reproduces the default desired image.
    q0: list[float] = field(
        default_factory=lambda: [0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654])
    """The arm's 7 joint angles at the start [rad]."""
    q_teach: list[float] = field(
        default_factory=lambda: [0.135, 0.419, -0.294, -1.157, 0.173, 1.593, 1.347])
    """Teach by showing: the joint angles where the desired image is taken [rad]."""
    gains: Gains = field(default_factory=Gains)
    """The paper's gains (eqs. 42, 60, 61)."""
    controller: str = "tbz"
    """``tbz`` (eqs. 42, 60), or a baseline on the same features and calibration: ``ibvs``
    (``-lambda L^+ e``), ``pbvs`` (pose from the homography) or ``hbvs`` (Benhimane and
    Malis' homography-based 2D servoing, no decomposition); see
    :mod:`tbz_drake.control.baselines`."""
    refine: str = "image"
    """``controller: tbz`` only: ``image`` (the default) adds the precision stage, which keeps
    the paper's laws for the large motion and lands near the goal where the image error over
    all the features is least (beyond the paper; docs/design.md section 10). ``none`` is
    exactly the paper's controller."""
    refinement: RefineParams = field(default_factory=RefineParams)
    """The precision stage's switch and gains (:class:`tbz_drake.control.refine.RefineParams`)."""
    ibvs_interaction: str = "mean"
    """IBVS's interaction matrix: ``current``, ``desired`` or ``mean``."""
    ibvs_depths: str = "homography"
    """IBVS's depths: ``homography`` (the homography's depth ratios with the held prior normal,
    as the TBZ estimate has them) or ``layout`` (from the target layout's homographies, as the
    precision stage has them; docs/design.md section 10.2)."""
    baseline_gain: float = 1.0
    """IBVS's ``lambda``, and PBVS's and HBVS's ``lambda_v`` and ``lambda_w`` [1/s]."""
    Z1_star_hat: float = 0.6
    """The guess of point 1's depth at the desired pose, ``Z1*`` [m] (eq. 59): the constant the
    translation controller and the precision stage use, or with ``depth_estimate: adaptive``
    the initial value of the online estimate."""
    depth_estimate: str = "fixed"
    """``controller: tbz`` only: ``fixed`` (the paper's constant ``Z1_star_hat``) or
    ``adaptive`` (the paper's Remark 2: an estimate that each frame's measured motion updates;
    docs/design.md section 12)."""
    depth_adaptation: DepthParams = field(default_factory=DepthParams)
    """The adaptive estimate's band, noise and caution
    (:class:`tbz_drake.control.depth.DepthParams`)."""
    noise_px: float = 0.0
    """Ideal cameras: the standard deviation of Gaussian noise added to every pixel coordinate
    of both cameras [px]."""
    quantize: bool = False
    """Ideal cameras: round the pixel coordinates to whole pixels."""
    seed: int = 0
    """The seed of the pixel noise."""
    camera_rate_hz: float = 30.0
    """Frame rate of both cameras, and the rate of the estimator and the controllers [Hz]."""
    control_rate_hz: float = 30.0
    """Rate of the joint-velocity integrator that feeds the arm's controller [Hz]."""
    duration: float = 20.0
    """Simulated time [s]."""
    time_step: float = 2e-3
    """The multibody plant's discrete time step [s]."""
    feature_faults: list[FeatureFault] = field(default_factory=list)
    """Faults injected into the on-board ideal camera (tests of lost features and degenerate
    geometry; see :class:`FeatureFault`)."""
    converged_e_w: Optional[float] = None
    """A run has converged when ``|e_w|`` ends below this [rad]; default 1e-4 with ideal
    cameras, 1e-2 with rendered ones (noise-limited; :mod:`tbz_drake.app.run`)."""
    converged_e_v: Optional[float] = None
    """Likewise for ``|e_v|``; default 1e-4 ideal, 2e-3 rendered."""
    converged_twist: Optional[float] = None
    """A twist-settled controller (IBVS, PBVS, TBZ with ``refine: image``) has converged when
    its twist, averaged over the last second, is below this [rad/s and m/s]; default 1e-4 with
    ideal noise-free cameras, 2e-3 with rendered ones, 0.02 per px of ``noise_px``."""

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
                "focal length (docs/design.md section 2.4); use 'planar'")
        if self.controller not in ("tbz", "ibvs", "pbvs", "hbvs"):
            raise ValueError(f"controller: must be 'tbz', 'ibvs', 'pbvs' or 'hbvs', got "
                             f"{self.controller!r}")
        if self.refine not in ("none", "image"):
            raise ValueError(f"refine: must be 'none' or 'image', got {self.refine!r}")
        self.refinement.check("refinement")
        if self.depth_estimate not in ("fixed", "adaptive"):
            raise ValueError(f"depth_estimate: must be 'fixed' or 'adaptive', got "
                             f"{self.depth_estimate!r}")
        if self.depth_estimate == "adaptive" and self.controller != "tbz":
            raise ValueError("depth_estimate: 'adaptive' applies to controller: tbz only")
        self.depth_adaptation.check("depth_adaptation")
        if self.ibvs_interaction not in ("current", "desired", "mean"):
            raise ValueError(f"ibvs_interaction: must be 'current', 'desired' or 'mean', got "
                             f"{self.ibvs_interaction!r}")
        if self.ibvs_depths not in ("homography", "layout"):
            raise ValueError(f"ibvs_depths: must be 'homography' or 'layout', got "
                             f"{self.ibvs_depths!r}")
        if not np.isfinite(self.baseline_gain) or self.baseline_gain <= 0:
            raise ValueError(f"baseline_gain: must be a positive finite number, got "
                             f"{self.baseline_gain}")
        if self.controller != "tbz" and self.rotation_estimate != "planar":
            raise ValueError("rotation_estimate: the baselines use the planar estimate")
        if self.target not in TARGETS:
            raise ValueError(f"target: must be one of {', '.join(TARGETS)}, got {self.target!r}")
        model_markers = TARGETS[self.target][1]
        if self.target != "discs" and [[float(x) for x in m] for m in self.markers_T] == \
                DEFAULT_MARKERS_T:
            self.markers_T = [list(m) for m in model_markers]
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
            if [[float(x) for x in m] for m in self.markers_T] != model_markers:
                raise ValueError(f"markers_T: rendered cameras see models/"
                                 f"{TARGETS[self.target][0]}, whose markers are fixed; leave "
                                 "markers_T at its default")
            if self.target == "grid" and self.features == "klt":
                raise ValueError("features: 'klt' tracks the 4-disc target only; use "
                                 "features: markers with target: grid")
            if self.noise_px or self.quantize:
                raise ValueError("noise_px: pixel noise and quantize apply to ideal cameras "
                                 "only; rendered features carry the renderer's own errors")
        for name in ("image_width", "image_height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 8:
                raise ValueError(f"{name}: must be an integer of at least 8 pixels, got {value!r}")
        for name in ("X_EC", "X_EC_hat", "X_WT", "X_WV", "X_WF", "occluder"):
            pose = getattr(self, name)
            if pose is None:
                continue
            for part in ("xyz", "rpy_deg"):
                values = getattr(pose, part)
                if len(values) != 3 or not np.all(np.isfinite(np.asarray(values, dtype=float))):
                    raise ValueError(f"{name}.{part}: needs 3 finite numbers, got {values}")
        for name in ("zoom_start", "zoom_end", "noise_px"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name}: must be a finite number >= 0, got {value}")
        if self.seed < 0:
            raise ValueError(f"seed: must be >= 0, got {self.seed}")
        for name in ("A", "A_hat", "A_f", "A_star"):
            try:
                getattr(self, name).matrix()
            except ValueError as error:
                raise ValueError(f"{name}: {error}") from None
            for part in ("l1", "l2"):
                value = getattr(getattr(self, name), part)
                if not 1.0 <= value <= 1e6:
                    raise ValueError(f"{name}.{part}: a focal length must be from 1 to 1e6 px, "
                                     f"got {value:g}")
            for part in ("u0", "v0"):
                value = getattr(getattr(self, name), part)
                if not abs(value) <= 1e6:
                    raise ValueError(f"{name}.{part}: must be within 1e6 px of the origin, got "
                                     f"{value:g}")
        for name in ("duration", "time_step", "camera_rate_hz", "control_rate_hz",
                     "Z1_star_hat"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name}: must be a positive finite number, got {value}")
        for name, low, high, unit in (("time_step", 1e-5, 0.01, " s"),
                                      ("camera_rate_hz", 1.0, 1000.0, " Hz"),
                                      ("control_rate_hz", 1.0, 1000.0, " Hz"),
                                      ("duration", 0.0, 3600.0, " s")):
            value = getattr(self, name)
            if not low <= value <= high:
                raise ValueError(f"{name}: must be between {low:g} and {high:g}{unit}, got "
                                 f"{value:g}")
        if self.time_step > 1.0 / self.camera_rate_hz:
            raise ValueError(f"time_step: must not exceed the camera period "
                             f"{1.0 / self.camera_rate_hz:g} s, got {self.time_step:g}")
        for name, value in self.gains.as_dict().items():
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"gains.{name}: must be a positive finite number, got {value}")
        for name in ("converged_e_w", "converged_e_v", "converged_twist"):
            value = getattr(self, name)
            if value is not None and (not np.isfinite(value) or value <= 0):
                raise ValueError(f"{name}: must be a positive finite number, got {value}")
        if len(self.markers_T) < 4 or any(len(m) != 3 for m in self.markers_T):
            raise ValueError("markers_T: needs at least 4 points of 3 coordinates")
        _check_marker_plane(np.asarray(self.markers_T, dtype=float))
        for name in ("q0", "q_teach"):
            values = getattr(self, name)
            if len(values) != 7:
                raise ValueError(f"{name}: needs 7 joint angles")
            if not np.all(np.isfinite(np.asarray(values, dtype=float))):
                raise ValueError(f"{name}: contains a non-finite value")
        for k, fault in enumerate(self.feature_faults):
            where = f"feature_faults[{k}]"
            if fault.kind not in ("hidden", "collinear"):
                raise ValueError(f"{where}.kind: must be 'hidden' or 'collinear', got "
                                 f"{fault.kind!r}")
            if not 1 <= fault.marker <= len(self.markers_T):
                raise ValueError(f"{where}.marker: must be from 1 to {len(self.markers_T)}, "
                                 f"got {fault.marker}")
            if not (np.isfinite(fault.start) and np.isfinite(fault.end)
                    and 0 <= fault.start < fault.end):
                raise ValueError(f"{where}: needs 0 <= start < end, got start {fault.start}, "
                                 f"end {fault.end}")
            if self.camera == "rendered":
                raise ValueError(f"{where}: feature faults apply to ideal cameras only")
        if self.zoom_end < self.zoom_start:
            raise ValueError("zoom_end: must not be before zoom_start")
        return self


def _check_marker_plane(p):
    if not np.all(np.isfinite(p)):
        raise ValueError("markers_T: contains a non-finite value")
    d = p - p.mean(axis=0)
    _, sigma, Vt = np.linalg.svd(d)
    size = max(sigma[0], 1e-12)
    if sigma[0] < 1e-6:
        raise ValueError("markers_T: the markers coincide")
    if sigma[1] < 1e-3 * size:
        raise ValueError("markers_T: the markers are collinear; the homography needs 4 "
                         "points in general position on a plane")
    off = np.abs(d @ Vt[2])
    if off.max() > 1e-6 + 1e-4 * size:
        raise ValueError(f"markers_T: the markers are not coplanar (marker {off.argmax() + 1} "
                         f"is {off.max():.3g} m off their plane); the homography needs a plane")
    for triple in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)):
        if len(p) == 4:
            a, b, c = p[list(triple)]
            area = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
            if area < 1e-3 * size ** 2:
                raise ValueError(f"markers_T: markers {triple[0] + 1}, {triple[1] + 1} and "
                                 f"{triple[2] + 1} are collinear; the homography needs 4 points "
                                 "with no 3 on a line")


def _type_name(value):
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a mapping", type(None): "nothing"}.get(
                type(value), type(value).__name__)


def _check_value(value, annotation, name):
    """Raise ``ValueError`` naming ``name`` unless the YAML ``value`` fits ``annotation``."""
    origin = typing.get_origin(annotation)
    if origin is typing.Union:  # Optional[X]
        if value is None:
            return
        annotation = next(a for a in typing.get_args(annotation) if a is not type(None))
        origin = typing.get_origin(annotation)
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, dict):
            raise ValueError(f"{name}: expected a mapping of fields, got {_type_name(value)} "
                             f"({value!r})")
        _check_fields(value, annotation, f"{name}.")
    elif origin is list:
        if not isinstance(value, list):
            raise ValueError(f"{name}: expected a list, got {_type_name(value)} ({value!r})")
        (item,) = typing.get_args(annotation)
        for k, element in enumerate(value):
            _check_value(element, item, f"{name}[{k}]")
    elif annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name}: expected a number, got {_type_name(value)} ({value!r})")
        if not np.isfinite(value):
            raise ValueError(f"{name}: must be finite, got {value}")
    elif annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name}: expected an integer, got {_type_name(value)} "
                             f"({value!r})")
    elif annotation is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected true or false, got {_type_name(value)} "
                             f"({value!r})")
    elif annotation is str:
        if not isinstance(value, str):
            raise ValueError(f"{name}: expected a string, got {_type_name(value)} ({value!r})")


def _check_fields(data, schema, prefix=""):
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        if not isinstance(key, str) or key not in hints:
            close = difflib.get_close_matches(str(key), list(hints), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            shown = key if isinstance(key, str) and key.isidentifier() else repr(key)
            raise ValueError(f"{prefix}{shown}: unknown field{hint}")
        _check_value(value, hints[key], f"{prefix}{key}")


def _parse(text, source):
    """The YAML mapping in ``text``, checked against the :class:`Scenario` schema."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or " ".join(str(error).split())
        raise ValueError(f"{source}: YAML syntax error{where}: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{source}: the top level must be a mapping of field: value, got "
                         f"{_type_name(data)}")
    _check_fields(data, Scenario)
    return data


def load_scenario(path=None, text=None):
    """A :class:`Scenario` from a YAML file and/or an inline YAML string (the string wins).

    Every problem -- a YAML syntax error, an unknown key, a wrong type, a value out of range --
    raises ``ValueError`` with one line naming the field (``FileNotFoundError`` for a missing
    file).
    """
    scenario = Scenario()
    sources = [] if path is None else [(str(path), Path(path).read_text())]
    if text is not None:
        sources.append(("scenario_text", text))
    for source, content in sources:
        if _parse(content, source):
            try:
                scenario = yaml_load_typed(schema=Scenario, data=content, defaults=scenario)
            except (RuntimeError, ValueError, TypeError, AssertionError) as error:
                raise ValueError(f"{source}: {' '.join(str(error).split())}") from None
    return scenario.check()
