"""``recovery``: what the loop does when a feature leaves the image (``!BackOut {...}``, the
default, or ``!Hold {}``), and the system that does it between the controller and the arm
(:class:`~tbz_drake.systems.back_out.BackingOut`, :mod:`tbz_drake.control.back_out`)."""

from dataclasses import dataclass

import numpy as np

from tbz_drake.phases import Phase, phase_offset
from tbz_drake.systems.back_out import BackingOut


@dataclass
class BackOut:
    """When the controller reports ``features_lost`` because a feature left the image (it was
    last seen within ``border_px`` of the edge), lead the flange back through its measured
    poses of the last ``memory_s``, newest first, until every feature is seen again, then go
    on under the controller; the arm's limits hold throughout (the mapper's).
    ``results.json`` and the summary list the stretches (``intervals.backing_out``)."""

    memory_s: float = 2.0
    """[s] how much of the recent motion it can retrace."""
    max_recoveries: int = 3
    """How many times a run may back out; after that a lost feature stops the arm, as with
    ``!Hold``."""
    speed: float = 0.5
    """How fast it retraces the path, as a fraction of the speed it came (a step to full speed
    in the other direction would make the arm overshoot its speed limits)."""
    border_px: float = 30.0
    """[px] a feature whose last seen pixel was this close to the image's edge has left the
    image; one lost further inside is hidden behind something, and the arm waits for it at
    rest, as with ``!Hold``."""

    def check(self, name):
        """Raise ``ValueError`` naming the first invalid field."""
        if not np.isfinite(self.memory_s) or not 0 < self.memory_s <= 60:
            raise ValueError(f"{name}.memory_s: must be above 0 and at most 60 s, got "
                             f"{self.memory_s}")
        if not isinstance(self.max_recoveries, int) or self.max_recoveries < 0:
            raise ValueError(f"{name}.max_recoveries: must be an integer >= 0, got "
                             f"{self.max_recoveries!r}")
        if not np.isfinite(self.speed) or not 0 < self.speed <= 1:
            raise ValueError(f"{name}.speed: must be above 0 and at most 1, got {self.speed}")
        if not np.isfinite(self.border_px) or not 0 <= self.border_px < 200:
            raise ValueError(f"{name}.border_px: must be from 0 to below 200 px, got "
                             f"{self.border_px}")


@dataclass
class Hold:
    """A lost feature stops the arm where it is until the controller sees every feature again
    (the behaviour before ``recovery`` existed)."""

    def check(self, name):
        """Nothing to check."""


#: The ``recovery`` choice of a scenario.
RecoveryChoice = BackOut | Hold


def add_recovery(builder, recovery, w_E, v_E, status, pixels, valid, X_WE, scenario):
    """``(w_E, v_E, backing_out)``: the twist outputs to send to the arm, and the flag to log
    (None with ``!Hold``), for the controller's twist and status outputs and the on-board
    camera's ``pixels`` and ``valid`` and the arm's ``X_WE``."""
    if not isinstance(recovery, BackOut):
        return w_E, v_E, None
    rate_hz = scenario.camera_rate_hz
    system = builder.AddNamedSystem("back_out", BackingOut(
        frames=max(1, round(recovery.memory_s * rate_hz)),
        max_recoveries=recovery.max_recoveries, num_markers=len(scenario.target.markers_T),
        width=scenario.image_width, height=scenario.image_height, border=recovery.border_px,
        speed=recovery.speed, rate_hz=rate_hz, offset=phase_offset(Phase.RECOVER, rate_hz)))
    for name, port in (("w_E", w_E), ("v_E", v_E), ("status", status), ("pixels", pixels),
                       ("valid", valid), ("X_WE", X_WE)):
        builder.Connect(port, system.GetInputPort(name))
    return (system.GetOutputPort("w_E"), system.GetOutputPort("v_E"),
            system.GetOutputPort("backing_out"))
