"""What every controller config type provides (:class:`ControllerConfig`), and what every
controller knows (:class:`Calibration`)."""

from typing import ClassVar, NamedTuple

import numpy as np

from tbz_drake.config import Registered
from tbz_drake.schema import Tagged, to_data


class Calibration(NamedTuple):
    """What a controller knows: the target's layout and the best guesses, never the truth."""

    markers_T: np.ndarray
    """(N, 3) the features' centres in the target's plane frame [m] (for the layout)."""
    A_hat: np.ndarray
    """(3, 3) the on-board camera's estimated intrinsics (eq. 11)."""
    X_EC_hat: np.ndarray
    """(4, 4) the camera's estimated pose in E (its rotation is ``R_EC_hat``)."""
    Z1_star_hat: float
    """The guess of point 1's depth at the goal [m] (eq. 59)."""
    rate_hz: float
    """The camera's frame rate, the controller's rate [Hz]."""
    teach_frames: int = 1
    """How many frames the desired image averages (the teacher's ``teach_frames``): its
    noise is a frame's over ``sqrt(teach_frames)``."""
    over_link: bool = False
    """Whether the camera's frames come over a link (the camera model's ``over_link``): they
    may come late or not at all, and each carries the time it was taken (the socket's
    ``frame_time``)."""

    @property
    def num_markers(self):
        return len(self.markers_T)

    @property
    def R_EC_hat(self):
        return self.X_EC_hat[:3, :3]

    @property
    def p_EC_hat(self):
        return self.X_EC_hat[:3, 3]

    @classmethod
    def of(cls, scenario):
        """The calibration a scenario gives its controller."""
        s = scenario
        return cls(np.asarray(s.target.markers_T, dtype=float), s.A_hat.matrix(),
                   s.X_EC_hat.matrix(), float(s.Z1_star_hat), float(s.camera_rate_hz),
                   int(s.teacher.teach_frames), bool(s.camera.over_link))


class ControllerConfig(Registered):
    """Base of the controller config types; subclasses register themselves
    (:class:`~tbz_drake.config.Registered`).

    A controller type checks its own fields (:meth:`check`), builds its systems as one
    Diagram with the socket's ports (:meth:`build`), and names its sweep variants
    (:meth:`variants`). ``order`` sorts the types (the default first).
    """

    _registry: ClassVar[list] = []

    @classmethod
    def variants(cls):
        """``{name: config}`` of this type's named variants (the sweep's ``--controllers``);
        by default one, the type's defaults, named after it."""
        return {cls.__name__.lower(): cls()}

    def check(self, scenario, name="controller"):
        """Raise ``ValueError`` naming the first invalid field (of this type, or of the
        scenario where this controller cannot serve it)."""

    def build(self, calibration):
        """The controller's systems, for a :class:`Calibration`, as one Diagram with the
        socket's ports (a :class:`~tbz_drake.controllers.socket.ControllerSocket`)."""
        raise NotImplementedError

    @property
    def label(self):
        """A short name for titles and summaries."""
        return type(self).__name__.upper()

    def vanishing_point_rig(self):
        """Where the scene needs the vanishing-point rig (a ``Pose``), or None."""
        return None

    @property
    def verdict_by_errors(self):
        """Whether a run has converged when the paper's errors ``e_w`` and ``e_v`` vanish
        (the paper's laws alone), rather than when the twist has died out."""
        return False


def variant_override(config):
    """The override data (for :func:`~tbz_drake.schema.merge`) that turns a scenario's
    controller into ``config``: its type's tag and the fields that differ from that type's
    defaults, so the rest of a controller of the same type is kept."""
    return {"controller": Tagged(type(config).__name__, to_data(config, type(config)()))}
