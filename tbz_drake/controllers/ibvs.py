"""``controller: !Ibvs {...}``: image-based visual servoing on the same features, desired image
and calibration (:class:`~tbz_drake.control.baselines.IbvsLaw`)."""

from dataclasses import dataclass, field

from tbz_drake.config import check_positive
from tbz_drake.control.baselines import IbvsLaw
from tbz_drake.control.interaction import AtMean, Interaction
from tbz_drake.controllers.base import ControllerConfig
from tbz_drake.controllers.socket import law_socket
from tbz_drake.vision.markers import plane_layout


@dataclass
class HomographyDepths:
    """The features' depths from the homography's depth ratios with the held prior normal, as
    the TBZ estimate has them (the default)."""

    label = ""

    def layout(self, markers_T):
        """The target layout IBVS takes its depths from: none."""
        return None


@dataclass
class LayoutDepths:
    """The features' depths from the target layout's homographies, as the precision stage has
    them (docs/design.md section 10.2)."""

    label = " with the layout depths"

    def layout(self, markers_T):
        """The target layout (N, 2) in its plane, from the markers ``markers_T`` (N, 3)."""
        return plane_layout(markers_T)


@dataclass
class Ibvs(ControllerConfig):
    """IBVS: the camera twist ``-lambda L^+ (m - m*)`` over all the features (Chaumette and
    Hutchinson 2006)."""

    gain: float = 1.0
    """``lambda`` [1/s]."""
    interaction: Interaction = field(default_factory=AtMean)
    """Where the interaction matrix is evaluated: ``!AtMean {}``, ``!AtCurrent {}`` or
    ``!AtDesired {}``."""
    depths: HomographyDepths | LayoutDepths = field(default_factory=HomographyDepths)
    """The features' depths: ``!HomographyDepths {}`` (the homography's depth ratios with the
    held prior normal, as the TBZ estimate has them) or ``!LayoutDepths {}`` (from the target
    layout's homographies, as the precision stage has them; docs/design.md section 10.2)."""

    order = 1

    @classmethod
    def variants(cls):
        return {"ibvs": cls(), "ibvs_layout": cls(depths=LayoutDepths())}

    @property
    def label(self):
        return "IBVS" + self.depths.label

    def check(self, scenario, name="controller"):
        check_positive(self.gain, f"{name}.gain")

    def build(self, calibration):
        cal = calibration
        return law_socket(IbvsLaw(Z1_star_hat=cal.Z1_star_hat, gain=self.gain,
                                  interaction=self.interaction,
                                  layout=self.depths.layout(cal.markers_T)), cal)
