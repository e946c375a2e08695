"""The order of the updates within one camera frame, in one place.

Every periodic system of the loop runs once a frame, at the camera's rate. Drake runs events
that fall at the same time in no promised order, so each system's update is placed a small,
named fraction of the frame after the one it reads: the camera takes the frame, the feature
tracker reads the image, the recorder may hold the frame as the desired image, the estimator
reads both, the adaptive depth reads the estimate, the laws read both, the precision stage
reads the laws' twist, and backing out reads the controller's twist and status. The arm then
holds that twist until the next frame (a kinematic arm,
such as the free-flying camera, moves by it at the end of the frame, just before the next
frame's camera, which sees it where the frame's twist took it).
"""

from enum import Enum

#: The gap between consecutive phases, as a fraction of the frame period.
PHASE_STEP = 1e-3


class Phase(Enum):
    """Where in a frame a system updates, in units of :data:`PHASE_STEP` of the period."""

    CAMERA = 0.0
    """The camera takes the frame (ideal projection or render)."""
    TRACK = 0.5
    """A feature tracker reads the frame's image (KLT)."""
    RECORD = 1.0
    """The desired-image recorder may hold the teacher's frame."""
    ESTIMATE = 2.0
    """The homography estimator, or a baseline's whole law, reads the features."""
    DEPTH = 2.5
    """The adaptive depth estimate reads the estimator's output."""
    LAW = 3.0
    """The rotation and translation laws (eqs. 42, 60) read the estimate."""
    REFINE = 4.0
    """The precision stage reads the laws' twist."""
    RECOVER = 5.0
    """Backing out (``recovery: !BackOut``) reads the controller's twist and status."""
    ARM = 999.0
    """A kinematic arm (``arm: !FreeFlying``) moves by the controller's twist of this frame, at
    the frame's end: one step before the next frame's camera."""


def phase_offset(phase, rate_hz):
    """The offset [s] of ``phase``'s periodic event in a frame of ``rate_hz``."""
    return phase.value * PHASE_STEP / rate_hz
