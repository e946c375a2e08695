"""What every camera model provides (:class:`CameraModel`) and returns (:class:`CameraPorts`)."""

from dataclasses import dataclass
from typing import ClassVar

from tbz_drake.config import Registered


@dataclass
class CameraPorts:
    """The outputs of a camera that the loop reads (output ports of the builder's diagram)."""

    system: object
    """The camera's system (a LeafSystem or a Diagram)."""
    pixels: object
    """``2N`` pixels, row-major ``u, v``."""
    valid: object
    """``N`` yes/no flags (:data:`~tbz_drake.signals.YES` where the feature was found)."""
    vanishing_points: object = None
    """``3M`` vanishing points of the scene's rig, when it has one and the camera sees it."""
    recorded: object = None
    """An input that takes the desired-image recorder's ``recorded``, when the camera can stop
    once the image is held (a rendered fixed camera), else None."""
    frames: object = None
    """``[received, missed, bad]`` frames, for a camera whose images come over a link (LCM),
    else None."""
    frame_time: object = None
    """When the current frame was taken, by the sender's clock [s], for a camera whose images
    come over a link, else None (the frame is the diagram's own, taken now)."""


class CameraModel(Registered):
    """Base of the camera model config types; subclasses register themselves
    (:class:`~tbz_drake.config.Registered`), and ``order`` sorts them in
    :data:`~tbz_drake.cameras.CAMERA_TYPES` (the default first).
    """

    #: Whether the camera renders images (so the run can draw what it saw).
    renders = False
    #: Whether the images come over the arm's link (an arm whose ``behind_link``), not from a
    #: camera placed on the scene's plant.
    over_link = False
    _registry: ClassVar[list] = []

    def check(self, scenario, name="camera"):
        """Raise ``ValueError`` naming the first invalid field (of this type, or of the
        scenario where this camera cannot serve it)."""

    def prepare(self, scene_graph):
        """Get the scene graph ready for this camera (a renderer); nothing by default."""

    def add_onboard(self, builder, scene):
        raise NotImplementedError

    def add_zooming(self, builder, scene, teacher):
        raise NotImplementedError

    def add_at_pose(self, builder, scene, q):
        raise NotImplementedError

    def pixel_noise_px(self):
        """The standard deviation of the pixel noise this camera adds [px], where it is known
        (None where it is not, as for a renderer's pixelisation)."""
        return None

    def stand_in(self):
        """For a camera whose images come over a link: the in-process camera model a station
        renders them with (:mod:`tbz_drake.station`); None otherwise."""
        return None

    def add_station_cameras(self, builder, scene, lcm, drop_fraction=0.0, seed=0):
        """For a camera whose images come over a link: the far end in a station, on the
        stand-in's ``scene`` (images out over ``lcm``); returns ``{name: output port}`` of
        counts to report."""
        raise NotImplementedError(f"!{type(self).__name__} does not send its images over a link")

    def error_bounds(self):
        """``(e_w [rad], e_v)``: below these a run of the paper's laws has converged."""
        raise NotImplementedError

    def settled_twist(self):
        """The twist [rad/s and m/s] below which a twist-settled controller has converged."""
        raise NotImplementedError
