"""``controller: !Pbvs {...}``: position-based visual servoing from the same homography
decomposition (:class:`~tbz_drake.control.baselines.PbvsLaw`)."""

from dataclasses import dataclass

from tbz_drake.config import check_positive
from tbz_drake.control.baselines import PbvsLaw
from tbz_drake.controllers.base import ControllerConfig
from tbz_drake.controllers.socket import law_socket


@dataclass
class Pbvs(ControllerConfig):
    """PBVS: the rotation and translation of the decomposed homography, each driven to zero."""

    gain: float = 1.0
    """``lambda_v`` and ``lambda_w`` [1/s]."""

    order = 2

    def check(self, scenario, name="controller"):
        check_positive(self.gain, f"{name}.gain")

    def build(self, calibration):
        return law_socket(PbvsLaw(Z1_star_hat=calibration.Z1_star_hat, gain=self.gain),
                          calibration)
