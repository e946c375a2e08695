"""The camera models: ``camera: !Ideal {...}`` or ``!Rendered {...}``.

A camera model is one config type in a module of this package. It checks its own fields and
supplies the three cameras a run can need, each as :class:`CameraPorts`:

* ``add_onboard(builder, scene)``: the camera-in-hand on the arm's flange;
* ``add_zooming(builder, scene, teacher)``: the fixed zooming camera of teach by zooming;
* ``add_at_pose(builder, scene, q)``: the camera-in-hand with the arm held at ``q`` (teach by
  showing).

It also says what a converged run looks like through it (``error_bounds``,
``settled_twist``). The types are found here at import: a new camera model is a new module in
this package (and its system and its test), and :data:`CameraChoice` includes it
(docs/extending.md).
"""

import importlib
import pkgutil
from typing import Union

from tbz_drake.cameras.base import CameraModel, CameraPorts

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

#: The camera model types, the default (:class:`~tbz_drake.cameras.ideal.Ideal`) first.
CAMERA_TYPES = CameraModel.registered()

#: The ``camera`` choice.
CameraChoice = Union[CAMERA_TYPES]  # noqa: UP007 (the registered types, a tuple known at import)

__all__ = ["CAMERA_TYPES", "CameraChoice", "CameraModel", "CameraPorts"]
