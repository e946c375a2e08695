"""The arms: ``arm: !Simulated {...}`` (the iiwa-like arm, the default), ``!FreeFlying {...}``
(the camera alone, moved by the commanded twist), ``!FromModel {...}`` (any arm from a model
file) or ``!LcmIiwa {...}`` (an iiwa behind LCM).

An arm is one config type in a module of this package (:class:`~tbz_drake.arms.base.ArmConfig`):
it checks its fields, says what it is (its kinematics), builds the scene it lives in and adds
its systems, returning the socket (:class:`~tbz_drake.arms.base.ArmSocket`): the commanded
flange twist in; the measured flange pose, the measured state, the limits that held it and,
behind a link, the link's health out. The types are found here at import, so a new arm is one
module here, its systems and its test (docs/extending.md); :data:`ArmChoice` includes it.
"""

import importlib
import pkgutil
from typing import Union

from tbz_drake.arms.base import ArmConfig, ArmSocket

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

#: The arm types, the default (:class:`~tbz_drake.arms.simulated.Simulated`) first.
ARM_TYPES = ArmConfig.registered()

#: The ``arm`` choice.
ArmChoice = Union[ARM_TYPES]  # noqa: UP007 (the registered types, a tuple known at import)

__all__ = ["ARM_TYPES", "ArmChoice", "ArmConfig", "ArmSocket"]
