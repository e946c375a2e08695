"""``controller: !Ibvs {...}``: image-based visual servoing on the same features, desired image
and calibration (:class:`~tbz_drake.control.baselines.IbvsLaw`)."""

from dataclasses import dataclass

from tbz_drake.config import check_positive
from tbz_drake.control.baselines import IBVS_DEPTHS, INTERACTIONS, IbvsLaw
from tbz_drake.controllers.base import ControllerConfig
from tbz_drake.controllers.socket import law_socket
from tbz_drake.vision.markers import plane_layout


@dataclass
class Ibvs(ControllerConfig):
    """IBVS: the camera twist ``-lambda L^+ (m - m*)`` over all the features (Chaumette and
    Hutchinson 2006)."""

    gain: float = 1.0
    """``lambda`` [1/s]."""
    interaction: str = "mean"
    """Where the interaction matrix is evaluated: ``current``, ``desired`` or ``mean``."""
    depths: str = "homography"
    """The features' depths: ``homography`` (the homography's depth ratios with the held prior
    normal, as the TBZ estimate has them) or ``layout`` (from the target layout's
    homographies, as the precision stage has them; docs/design.md section 10.2)."""

    order = 1

    @classmethod
    def variants(cls):
        return {"ibvs": cls(), "ibvs_layout": cls(depths="layout")}

    @property
    def label(self):
        return "IBVS" + (" with the layout depths" if self.depths == "layout" else "")

    def check(self, scenario, name="controller"):
        check_positive(self.gain, f"{name}.gain")
        if self.interaction not in INTERACTIONS:
            raise ValueError(f"{name}.interaction: must be 'current', 'desired' or 'mean', got "
                             f"{self.interaction!r}")
        if self.depths not in IBVS_DEPTHS:
            raise ValueError(f"{name}.depths: must be 'homography' or 'layout', got "
                             f"{self.depths!r}")

    def build(self, calibration):
        cal = calibration
        layout = plane_layout(cal.markers_T) if self.depths == "layout" else None
        return law_socket(IbvsLaw(Z1_star_hat=cal.Z1_star_hat, gain=self.gain,
                                  interaction=self.interaction, layout=layout), cal)
