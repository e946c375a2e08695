"""Small config value types shared by the scenario's choices: intrinsics and poses.

Angles in YAML are degrees; lengths metres; pixels pixels.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from tbz_drake.vision.camera import intrinsic_matrix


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
        """The 3x3 intrinsic matrix of eq. (9)."""
        return intrinsic_matrix(self.l1, self.l2, self.u0, self.v0, self.phi)

    def check(self, name):
        """Raise ``ValueError`` naming ``name.<field>`` for an invalid value."""
        try:
            self.matrix()
        except ValueError as error:
            raise ValueError(f"{name}: {error}") from None
        for part in ("l1", "l2"):
            value = getattr(self, part)
            if not 1.0 <= value <= 1e6:
                raise ValueError(f"{name}.{part}: a focal length must be from 1 to 1e6 px, "
                                 f"got {value:g}")
        for part in ("u0", "v0"):
            value = getattr(self, part)
            if not abs(value) <= 1e6:
                raise ValueError(f"{name}.{part}: must be within 1e6 px of the origin, got "
                                 f"{value:g}")


@dataclass
class Pose:
    """A pose from a translation [m] and roll-pitch-yaw angles [deg]."""

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Translation [m]."""
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    """Roll, pitch and yaw [deg] (Drake's ``RollPitchYaw``: about fixed x, then y, then z)."""

    def transform(self):
        """The pose as a ``RigidTransform``."""
        return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), np.asarray(self.xyz))

    def matrix(self):
        """The pose as a 4x4 homogeneous matrix."""
        return self.transform().GetAsMatrix4()

    def check(self, name):
        """Raise ``ValueError`` naming ``name.<field>`` unless both parts are 3 finite numbers."""
        for part in ("xyz", "rpy_deg"):
            values = getattr(self, part)
            if len(values) != 3 or not np.all(np.isfinite(np.asarray(values, dtype=float))):
                raise ValueError(f"{name}.{part}: needs 3 finite numbers, got {values}")


def check_positive(value, name):
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a positive finite number."""
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name}: must be a positive finite number, got {value}")


def check_joints(values, name, count=7):
    """Raise ``ValueError`` naming ``name`` unless ``values`` are ``count`` finite angles."""
    if len(values) != count:
        raise ValueError(f"{name}: needs {count} joint angles")
    if not np.all(np.isfinite(np.asarray(values, dtype=float))):
        raise ValueError(f"{name}: contains a non-finite value")


def check_channels(config, first, second, name):
    """Raise ``ValueError`` naming the field unless ``config``'s fields ``first`` and
    ``second`` are two different channel names (non-empty strings)."""
    for part in (first, second):
        value = getattr(config, part)
        if not isinstance(value, str) or not value:
            raise ValueError(f"{name}.{part}: must be a channel name, got {value!r}")
    if getattr(config, first) == getattr(config, second):
        raise ValueError(f"{name}.{second}: must differ from {first}")


class Registered:
    """A base whose subclasses register themselves with the nearest base that declares its own
    ``_registry`` list: the config types of one choice (controllers, camera models).

    ``order`` sorts them (the default first), then their names.
    """

    order = 100

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for base in cls.__mro__[1:]:
            if "_registry" in vars(base):
                base._registry.append(cls)
                break

    @classmethod
    def registered(cls):
        """The registered subclasses of ``cls``'s registry, by ``order`` then name."""
        return tuple(sorted(cls._registry, key=lambda t: (t.order, t.__name__)))
