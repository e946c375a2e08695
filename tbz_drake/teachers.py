"""Who takes the desired image: ``teacher: !Zooming {...}`` (teach by zooming, the paper's
fixed camera) or ``!Showing {...}`` (teach by showing, the on-board camera itself).

Each teacher owns its geometry and its ground truth: the camera that takes the desired image and
where it is (:meth:`teach_view`), the noise-free desired pixels, the goal pose and the best
achievable image error (:meth:`ground_truth`), and one factory (:meth:`add_to`) that adds the
teaching camera to a diagram. The camera model (``scenario.camera``) supplies the camera
itself.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from tbz_drake.config import Intrinsics, Pose
from tbz_drake.scene import desired_pixels, marker_positions, onboard_camera_pose
from tbz_drake.systems import ZoomSchedule
from tbz_drake.vision.realizability import best_camera_pose


class TeachView(NamedTuple):
    """The camera that takes the desired image, at the moment it takes it."""

    X_WC: np.ndarray
    """Its pose in the world (4x4)."""
    A: np.ndarray
    """Its intrinsics then (3x3)."""
    name: str
    """The scenario field that places it, for error messages."""
    description: str
    """What it is, in words."""


class TeachTruth(NamedTuple):
    """A run's goal, computed from the ground truth at teach time."""

    desired_pixels: np.ndarray
    """(N, 2) noise-free desired image."""
    X_WC_goal: np.ndarray
    """The on-board camera pose the run should reach: the teach pose, or in teach by zooming
    the pose that best reproduces the desired image (4x4)."""
    X_WC_best: np.ndarray
    """The pose that best reproduces the desired image (least squares over the features)."""
    residual_px: float
    """The RMS image error at ``X_WC_best``: the best any pose can do [px]."""
    X_WC_teach: np.ndarray | None
    """The on-board camera's pose when it took the image (teach by showing), else None."""


@dataclass
class TeacherPorts:
    """What a teacher's factory added: the outputs the desired-image recorder reads."""

    pixels: object
    valid: object
    record_time: float
    """When the recorder may first hold the image [s]."""
    frames: int = 1
    """How many frames the desired image averages."""
    vanishing_points: object = None
    """The rig's vanishing points, when the scene has the rig."""
    recorded: object = None
    """An input that takes the recorder's ``recorded`` (a camera that stops once it is), or
    None."""
    frame_time: object = None
    """When the teaching camera's frame was taken, where its images come over a link (the
    recorder then counts ``record_time`` by it), else None."""
    camera: object = None
    """The teaching camera's :class:`~tbz_drake.cameras.base.CameraPorts`."""


@dataclass
class Zooming:
    """Teach by zooming: a fixed camera at ``X_WF`` zooms from ``A_f`` to ``A_star`` between
    ``zoom_start`` and ``zoom_end`` and records the desired image."""

    A_f: Intrinsics = field(default_factory=lambda: Intrinsics(571.0, 571.0, 302.0, 272.0, 1.53))
    """The fixed camera's intrinsics before the zoom."""
    A_star: Intrinsics = field(
        default_factory=lambda: Intrinsics(1596.0, 1597.0, 302.0, 272.0, 1.53))
    """The fixed camera's intrinsics after the zoom, when the desired image is recorded."""
    X_WF: Pose = field(default_factory=lambda: Pose([0.6, 0.0, 1.2], [180.0, 0.0, 90.0]))
    """The fixed camera's pose in the world."""
    zoom_start: float = 0.0
    """When the fixed camera starts zooming from ``A_f`` towards ``A_star`` [s]."""
    zoom_end: float = 1.0
    """When the zoom ends and the desired image is recorded [s]."""
    teach_frames: int = 1
    """How many frames of the still, zoomed camera the desired image averages (from
    ``zoom_end`` on): ``K`` frames divide its pixel noise by about ``sqrt(K)``."""

    label = "teach by zooming"
    diagram_name = "teach_by_zooming"
    onboard_camera_teaches = False
    goal_label = "pose that best reproduces p* (least squares)"

    def check(self, scenario, name="teacher"):
        """Raise ``ValueError`` naming the first invalid field."""
        for part in ("A_f", "A_star"):
            getattr(self, part).check(f"{name}.{part}")
        self.X_WF.check(f"{name}.X_WF")
        for part in ("zoom_start", "zoom_end"):
            value = getattr(self, part)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name}.{part}: must be a finite number >= 0, got {value}")
        if self.zoom_end < self.zoom_start:
            raise ValueError(f"{name}.zoom_end: must not be before zoom_start")
        check_teach_frames(self.teach_frames, f"{name}.teach_frames")

    def schedule(self):
        """The fixed camera's intrinsics over time."""
        return ZoomSchedule(self.A_f.matrix(), self.A_star.matrix(), self.zoom_start,
                            self.zoom_end)

    def arm_poses(self, scenario):
        """The arm poses this teacher uses, by field (none)."""
        return {}

    def teach_view(self, scenario):
        """The fixed camera after its zoom (:class:`TeachView`)."""
        return TeachView(self.X_WF.matrix(), self.A_star.matrix(), "teacher.X_WF",
                         "the fixed camera after its zoom")

    def ground_truth(self, scenario):
        """The goal is the on-board pose that best reproduces the zoomed image (least squares
        from the start pose; :class:`TeachTruth`)."""
        desired = desired_pixels(scenario)
        X_best, residual = best_camera_pose(marker_positions(scenario), scenario.A.matrix(),
                                            desired,
                                            onboard_camera_pose(scenario,
                                                                scenario.arm.start_positions()))
        return TeachTruth(desired, X_best, X_best, residual, None)

    def add_to(self, builder, scene):
        """The zooming fixed camera of ``scene.scenario.camera``'s model (:class:`TeacherPorts`)."""
        ports = scene.scenario.camera.add_zooming(builder, scene, self)
        return TeacherPorts(ports.pixels, ports.valid, self.zoom_end, self.teach_frames,
                            recorded=ports.recorded, frame_time=ports.frame_time, camera=ports)

    def still_after(self):
        """When the teaching camera's image stops changing [s]: :data:`HOLD_AFTER_ZOOM` after
        the zoom ends (a station's fixed camera renders until then, and holds its image)."""
        return self.zoom_end + HOLD_AFTER_ZOOM

    def overlay_camera(self):
        """``(schedule, X_WF)`` of the fixed camera to draw in Meshcat."""
        return self.schedule(), self.X_WF.transform()


@dataclass
class Showing:
    """Teach by showing: the on-board camera takes the desired image itself, with the arm at
    ``q_teach``."""

    q_teach: list[float] | None = None
    """Where the arm is when the desired image is taken, in the arm's own terms (its joint
    angles [rad]; for ``arm: !FreeFlying`` the flange's ``[x, y, z]`` [m] and roll, pitch, yaw
    [deg]). By default the arm's own teach pose (for ``!Simulated``: ``[0.135, 0.419, -0.294,
    -1.157, 0.173, 1.593, 1.347]``); an arm without one needs it given."""
    teach_frames: int = 1
    """How many frames of the camera at the teach pose the desired image averages: ``K``
    frames divide its pixel noise by about ``sqrt(K)``."""

    label = "teach by showing"
    diagram_name = "teach_by_showing"
    onboard_camera_teaches = True
    goal_label = "teach pose"

    def check(self, scenario, name="teacher"):
        """Raise ``ValueError`` naming the first invalid field."""
        self.teach_positions(scenario, name)
        check_teach_frames(self.teach_frames, f"{name}.teach_frames")

    def teach_positions(self, scenario, name="teacher"):
        """The arm's positions (the plant's) at the teach pose: ``q_teach``, or the arm's
        default teach pose."""
        values = self.q_teach if self.q_teach is not None else scenario.arm.default_teach()
        if values is None:
            raise ValueError(f"{name}.q_teach: !{scenario.arm.label} has no default teach "
                             "pose; give one")
        return scenario.arm.positions_of(values, f"{name}.q_teach")

    def arm_poses(self, scenario):
        """The arm poses this teacher uses, by field: the teach pose (the plant's
        positions)."""
        return {"teacher.q_teach": self.teach_positions(scenario)}

    def teach_view(self, scenario):
        """The on-board camera at the teach pose (:class:`TeachView`)."""
        return TeachView(onboard_camera_pose(scenario, self.teach_positions(scenario)),
                         scenario.A.matrix(), "teacher.q_teach",
                         "the on-board camera at the teach pose")

    def ground_truth(self, scenario):
        """The goal is the teach pose (:class:`TeachTruth`)."""
        desired = desired_pixels(scenario)
        X_teach = onboard_camera_pose(scenario, self.teach_positions(scenario))
        X_best, residual = best_camera_pose(marker_positions(scenario), scenario.A.matrix(),
                                            desired, X_teach)
        return TeachTruth(desired, X_teach, X_best, residual, X_teach)

    def add_to(self, builder, scene):
        """The on-board camera's model at the teach pose (:class:`TeacherPorts`)."""
        ports = scene.scenario.camera.add_at_pose(builder, scene,
                                                  self.teach_positions(scene.scenario))
        return TeacherPorts(ports.pixels, ports.valid, 0.0, self.teach_frames,
                            vanishing_points=ports.vanishing_points,
                            frame_time=ports.frame_time, camera=ports)

    def still_after(self):
        """When the teaching camera's image stops changing [s]: never changes (one still
        image at the teach pose)."""
        return 0.0

    def overlay_camera(self):
        """``(None, None)``: no fixed camera to draw."""
        return None, None


#: The ``teacher`` choice.
TeacherChoice = Zooming | Showing

#: [s] a station's fixed camera renders this long after its zoom ends, then holds its image.
HOLD_AFTER_ZOOM = 1.0

#: The most frames a desired image may average.
MAX_TEACH_FRAMES = 1000


def check_teach_frames(value, name):
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a count of frames to average."""
    if not isinstance(value, int) or not 1 <= value <= MAX_TEACH_FRAMES:
        raise ValueError(f"{name}: must be an integer from 1 to {MAX_TEACH_FRAMES}, got "
                         f"{value!r}")

