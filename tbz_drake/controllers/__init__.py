"""The controllers: ``controller: !Tbz {...}`` (the paper's, the default), ``!Ibvs``, ``!Pbvs``
or ``!Hbvs``, each on the same features, desired image and wrong calibration.

A controller is one config type in a module of this package
(:class:`~tbz_drake.controllers.base.ControllerConfig`): it checks its fields, builds one named
Diagram with the socket's ports (:mod:`tbz_drake.controllers.socket`), and names its sweep
variants. The types are found here at import, so a new controller is its law, one module here
and its test (docs/extending.md); :data:`ControllerChoice` and :func:`controller_variants`
include it.
"""

import importlib
import pkgutil
from typing import Union

from tbz_drake.controllers.base import ControllerConfig

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

#: The controller types, the default (:class:`~tbz_drake.controllers.tbz.Tbz`) first.
CONTROLLER_TYPES = ControllerConfig.registered()

#: The ``controller`` choice.
ControllerChoice = Union[CONTROLLER_TYPES]  # noqa: UP007 (the registered types, a tuple known at import)


def controller_variants():
    """``{name: config}`` of every named variant of every controller type, in type order."""
    out = {}
    for cls in CONTROLLER_TYPES:
        for name, config in cls.variants().items():
            if name in out:
                raise ValueError(f"controller variant {name!r} is named twice")
            out[name] = config
    return out
