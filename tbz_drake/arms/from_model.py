"""``arm: !FromModel {file: ..., base_frame: ..., flange_frame: ..., q0: [...]}``: any arm from a
URDF or SDFormat file, simulated as ``!Simulated`` is, through the same twist-to-joint chain
(:mod:`tbz_drake.arms.chain`), with its position and velocity limits read from the model."""

from dataclasses import dataclass, field
from pathlib import Path

from tbz_drake.arms.base import ArmConfig
from tbz_drake.arms.chain import Dls, MapperChoice, add_jointed_arm, check_chain_fields
from tbz_drake.kinematics import add_model, from_model


@dataclass
class FromModel(ArmConfig):
    """An arm from its model file: its base welded to the world at the origin, the camera on
    its flange frame, joints driven like ``!Simulated``'s."""

    file: str = ""
    """The model: a URDF or SDFormat file (a path, relative to the working directory) or a
    ``package://tbz_drake_models/...`` URL of the models that ship with tbz_drake."""
    base_frame: str = ""
    """The model's frame welded to the world frame."""
    flange_frame: str = ""
    """The frame the camera is mounted on (E; the scenario's ``X_EC`` is the camera's pose in
    it)."""
    q0: list[float] = field(default_factory=list)
    """The joint angles at the start [rad], one a joint of the model."""
    q_teach: list[float] | None = None
    """Where teach by showing takes its image when the teacher names no ``q_teach`` [rad]."""
    time_step: float = 2e-3
    """The multibody plant's discrete time step [s]."""
    control_rate_hz: float = 30.0
    """Rate of the joint-velocity integrator that feeds the arm's controller [Hz]."""
    mapper: MapperChoice = field(default_factory=Dls)
    """From the twist to joint velocities, as for ``!Simulated``."""

    order = 2

    def check(self, scenario, name="arm"):
        """Raise ``ValueError`` naming the first invalid field."""
        for part in ("file", "base_frame", "flange_frame"):
            value = getattr(self, part)
            if not isinstance(value, str) or not value:
                raise ValueError(f"{name}.{part}: needs a name, got {value!r}")
        if not self.file.startswith("package://") and not Path(self.file).is_file():
            raise ValueError(f"{name}.file: no such file: {self.file}")
        try:
            self.kinematics()
        except ValueError as error:
            raise ValueError(f"{name}: {error}") from None
        check_chain_fields(self, scenario, name)
        if self.q_teach is not None:
            self.positions_of(self.q_teach, f"{name}.q_teach")

    def kinematics(self):
        return from_model(self.file, self.base_frame, self.flange_frame)

    def default_teach(self):
        return None if self.q_teach is None else list(self.q_teach)

    def add_model(self, plant):
        return add_model(plant, self.file, self.base_frame)

    def add_to(self, builder, scene):
        """The twist-to-torque chain on the scene's arm, wired to the plant."""
        return add_jointed_arm(self, builder, scene)
