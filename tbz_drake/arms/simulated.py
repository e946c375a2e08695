"""``arm: !Simulated {...}``: the iiwa-like arm (models/iiwa_like.urdf) simulated as a discrete
multibody plant, driven by the controller's flange twist through the mapper chain
(:mod:`tbz_drake.arms.chain`)."""

from dataclasses import dataclass, field

from tbz_drake.arms.base import ArmConfig
from tbz_drake.arms.chain import Dls, MapperChoice, add_jointed_arm, check_chain_fields
from tbz_drake.kinematics import IIWA_BASE, IIWA_URL, add_model, iiwa_like

#: Where the iiwa-like arm starts by default [rad]: about 10 cm and 12 deg from the pose that
#: best reproduces the default desired image.
IIWA_Q0 = (0.223, 0.323, -0.351, -0.949, 0.071, 1.926, 1.654)
#: Where teach by showing takes its image by default [rad].
IIWA_Q_TEACH = (0.135, 0.419, -0.294, -1.157, 0.173, 1.593, 1.347)


@dataclass
class Simulated(ArmConfig):
    """The iiwa-like arm (models/iiwa_like.urdf) simulated as a discrete multibody plant, its
    joints driven by integrating the mapped twist under inverse-dynamics control."""

    q0: list[float] = field(default_factory=lambda: list(IIWA_Q0))
    """The arm's 7 joint angles at the start [rad] (the default is about 10 cm and 12 deg from
    the pose that best reproduces the default desired image)."""
    time_step: float = 2e-3
    """The multibody plant's discrete time step [s]."""
    control_rate_hz: float = 30.0
    """Rate of the joint-velocity integrator that feeds the arm's controller [Hz]."""
    mapper: MapperChoice = field(default_factory=Dls)
    """From the twist to joint velocities: ``!Dls {}`` (damped least squares; a joint at its
    limit is taken out and the others give the twist; the default) or ``!Qp {...}`` (one QP per
    tick with the limits as bounds)."""

    order = 0

    def check(self, scenario, name="arm"):
        """Raise ``ValueError`` naming the first invalid field."""
        check_chain_fields(self, scenario, name)

    def kinematics(self):
        return iiwa_like()

    def default_teach(self):
        return list(IIWA_Q_TEACH)

    def add_model(self, plant):
        return add_model(plant, IIWA_URL, IIWA_BASE)

    def add_to(self, builder, scene):
        """The twist-to-torque chain on the scene's arm, wired to the plant."""
        return add_jointed_arm(self, builder, scene)
