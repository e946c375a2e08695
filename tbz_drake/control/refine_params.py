"""The precision stage's parameters (``refine: !ImageRefine {...}``): its switch, its gains and its
handling of the pixels' noise (docs/design.md sections 10, 19)."""

from dataclasses import dataclass, field

import numpy as np

from tbz_drake.control.interaction import AtMean, Interaction, check_interaction


@dataclass
class RefineParams:
    """Switch and gains of the precision stage."""

    switch_px: float = 40.0
    """Enter the image stage when the RMS image error over the features falls below this [px]."""
    release_px: float = 80.0
    """Go back to the paper's laws when it rises above this [px] (hysteresis)."""
    gain: float = 2.0
    """The image law's gain ``lambda`` [1/s] at and above ``near_px``."""
    gain_near: float = 0.5
    """Its gain at zero image error [1/s]: lower near the goal, where the pixel noise is most of
    what the law sees."""
    near_px: float = 2.0
    """Below this RMS error [px] the gain falls linearly from ``gain`` to ``gain_near``."""
    interaction: Interaction = field(default_factory=AtMean)
    """Where the image Jacobian is evaluated: ``!AtCurrent {}`` (the current pixels and depths),
    ``!AtDesired {}`` (the desired image, depths from its own layout homography and
    ``Z1_star_hat``) or ``!AtMean {}`` (the average of the two, the default)."""
    noise_floor_px: float = 0.1
    """The image law acts on a filtered image error (docs/design.md section 10.7): each frame
    predicts the error from the last frame's and the motion it commanded (``J_hat`` times the
    camera twist), then moves the prediction a fraction ``k`` of the way to the measured error.
    The pixel noise ``s`` is estimated from the misses of those predictions, less what the
    motion explains (``model_miss`` of the predicted step); while it is below this [px], ``k``
    is 1 (the measured error alone)."""
    model_error_px: float = 0.1
    """Above the floor, ``k = 1 / (1 + (s^2 - floor^2) / model_error_px^2)``: the expected miss
    of one frame's prediction [px] weighed against the noise. The current image's noise is
    averaged down by about ``sqrt(k / (2 - k))``, at no change of the equilibrium."""
    filter_gain_min: float = 0.05
    """The least ``k``: the filtered error never trails the measured one by more than about
    ``1 / k`` frames, which bounds what a wrong ``J_hat`` can make its predictions drift."""
    noise_window_s: float = 1.0
    """The time constant of the noise estimate [s]."""
    model_miss: float = 0.3
    """The fraction of a frame's predicted change of the image error that the prediction may
    miss with no noise at all (the calibration error and the arm's lag); that much of a miss
    does not count as noise."""
    noise_damping: float = 200.0
    """With a noisy desired image the image law is damped (Levenberg-Marquardt):
    ``J_hat^T J_hat`` gains ``mu^2 I``, ``mu = noise_damping sqrt(s^2 / K - floor^2)`` with
    ``s`` the pixels' white noise [px] (the measured Jacobian's estimate from successive
    second differences, ``JacobianFit.white_noise_var``), ``K`` the frames the desired image
    averages (the teacher's ``teach_frames``; in teach by zooming the fixed camera's noise is
    taken to be the on-board camera's) and ``floor`` the ``noise_floor_px`` below which
    nothing changes (docs/design.md section 19). A direction of
    the Jacobian whose singular value is well under ``mu`` (the tilt of a small target, which
    the image barely shows) then hardly moves, so the desired image's noise cannot lead the
    arm along it into a joint limit, and no direction answers a pixel of noise with more than
    ``gain / (2 noise_damping)`` of twist [rad/s, m/s]. 0 turns it off. It needs the measured
    Jacobian's noise estimate: with ``!ModelJacobian`` the law is undamped, as before."""
    noise_deadband: float = 3.0
    """Along the directions the damping all but stops (singular values under ``mu / 4``), an
    error within this many times the desired image's noise (``sqrt(s^2 / K - floor^2)``
    [px]) asks for no motion at all (soft thresholding). Without it (0) the damped law creeps
    after the desired image's noise along those directions over minutes, into a joint limit in
    some runs; with 3 no five-minute hold at 2 px creeps, at some cost in precision at 0.5 px
    (docs/design.md section 19)."""
    noise_after_s: float = 1.0
    """The noise is estimated only after this long in the image stage [s], once the hand-over's
    transient (the arm still moving as the paper's laws drove it) has passed."""
    current_damping: float = 40.0
    """While the hold averages (``hold_average_s``), the image law is damped by the current
    image's noise too: ``mu = current_damping sqrt(s^2 - floor^2)`` (``s`` and ``floor`` as
    for ``noise_damping``), wherever that is more than ``noise_damping``'s ``mu`` (a desired
    image that averages many frames). It slows the two weak directions (the plate's tilts),
    which a frame's noise turns by about 0.1 rad a pixel, and which a wrong depth guess turns
    into image motion along the strong directions (docs/design.md section 10.7). 0 turns it
    off."""
    hold_average_s: float = 4.0
    """The hold's averaging ``T`` [s]: with pixel noise (the filter's estimate above
    ``noise_floor_px``, and the measured Jacobian's white-noise estimate too where the stage
    measures it: the filter alone reads a joint stop's misses as noise), once the image law
    has held for ``hold_after_s + T``, its gain falls as ``T / (t - hold_after_s)`` (``t`` the
    time held), never below ``hold_gain_min``: the pose then follows a running average of what
    the current image says rather than each frame's noise (docs/design.md section 10.7). 0
    keeps the gain."""
    hold_after_s: float = 2.0
    """When the hold's clock starts counting towards its average [s in the image stage]."""
    hold_gain_min: float = 0.05
    """The least gain of a long hold [1/s]."""
    hold_reset_px: float = 5.0
    """An RMS filtered image error above this [px] (the target or the arm disturbed) starts
    the hold again at the full gain."""
    hold_rise_px: float = 0.5
    """While a noisy hold averages, the image error's mean over the last second moving off its
    mean over the last 10 s by more than this [px] RMS over the features, and by more than the
    noise explains, starts the hold again at the full gain too (``PrecisionStage.rise``): a
    disturbance under ``hold_reset_px`` is taken out in seconds, not at ``hold_gain_min``. 0
    turns it off (docs/design.md section 10.7)."""

    stall_s: float = 1.0
    """Enter the image stage also when the paper's laws have not lowered the RMS image error
    by ``stall_fraction`` of its least value for this long [s]: a loop held by a joint limit,
    whose goal needs the joint past it (docs/design.md sections 10.4 and 15). The image law
    then leads it away; it goes back only above twice the error it stalled at (and
    ``release_px``)."""
    stall_fraction: float = 0.02
    """The least fall of the error, as a fraction of its least value so far, that counts
    as progress for ``stall_s``."""

    def check(self, prefix="refinement"):
        if not np.isfinite(self.stall_s) or self.stall_s <= 0:
            raise ValueError(f"{prefix}.stall_s: must be a positive finite number, got "
                             f"{self.stall_s}")
        if not (np.isfinite(self.stall_fraction) and 0.0 < self.stall_fraction < 1.0):
            raise ValueError(f"{prefix}.stall_fraction: must be in (0, 1), got "
                             f"{self.stall_fraction}")
        for name in ("switch_px", "release_px", "gain", "gain_near", "near_px"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{prefix}.{name}: must be a positive finite number, got "
                                 f"{value}")
        if self.release_px <= self.switch_px:
            raise ValueError(f"{prefix}.release_px: must exceed switch_px ({self.switch_px:g})"
                             f", got {self.release_px:g}")
        check_interaction(self.interaction, f"{prefix}.interaction")
        if self.gain_near > self.gain:
            raise ValueError(f"{prefix}.gain_near: must not exceed gain ({self.gain:g}), got "
                             f"{self.gain_near:g}")
        for name in ("noise_damping", "noise_deadband", "current_damping", "hold_average_s",
                     "hold_after_s", "hold_rise_px"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{prefix}.{name}: must be a finite number >= 0, got {value}")
        for name in ("model_error_px", "noise_window_s", "model_miss", "noise_after_s",
                     "hold_gain_min", "hold_reset_px"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{prefix}.{name}: must be a positive finite number, got "
                                 f"{value}")
        if not (np.isfinite(self.filter_gain_min) and 0.0 < self.filter_gain_min <= 1.0):
            raise ValueError(f"{prefix}.filter_gain_min: must be in (0, 1], got "
                             f"{self.filter_gain_min}")
        if not np.isfinite(self.noise_floor_px) or self.noise_floor_px < 0:
            raise ValueError(f"{prefix}.noise_floor_px: must be a finite number >= 0, got "
                             f"{self.noise_floor_px}")
        return self
