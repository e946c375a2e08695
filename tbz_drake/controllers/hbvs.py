"""``controller: !Hbvs {...}``: Benhimane and Malis' homography-based 2D visual servoing, with
no decomposition (:class:`~tbz_drake.control.baselines.HbvsLaw`)."""

from dataclasses import dataclass

from tbz_drake.config import check_positive
from tbz_drake.control.baselines import HbvsLaw
from tbz_drake.controllers.base import ControllerConfig
from tbz_drake.controllers.socket import law_socket


@dataclass
class Hbvs(ControllerConfig):
    """HBVS: ``e_v = (H - I) m*_1`` and ``e_w = vex(H - H^T)`` of the det-normalised homography,
    each driven to zero (docs/design.md section 11)."""

    gain: float = 1.0
    """``lambda_v`` and ``lambda_w`` [1/s]."""

    order = 3

    def check(self, scenario, name="controller"):
        check_positive(self.gain, f"{name}.gain")

    def build(self, calibration):
        return law_socket(HbvsLaw(gain=self.gain), calibration)
