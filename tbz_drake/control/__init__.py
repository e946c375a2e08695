"""Teach-by-zooming error signals and control laws, pure numpy."""

from tbz_drake.control.controller import DEFAULT_GAINS, TbzController, TickDiagnostics
from tbz_drake.control.estimator import (
    Estimate,
    FirstNormal,
    PlanarRotation,
    PriorNormal,
    ReestimatedNormal,
    TbzEstimator,
    VanishingPointRotation,
)
from tbz_drake.control.rotation import (
    L_w,
    angle_axis,
    beta0,
    predicted_rotation_rate,
    rotation_error,
    rotation_law,
)
from tbz_drake.control.translation import (
    L_v,
    L_vw,
    camera_twist_from_end_effector_twist,
    translation_error,
    translation_law,
)

__all__ = [
    "DEFAULT_GAINS", "Estimate", "FirstNormal", "L_v", "L_vw", "L_w", "PlanarRotation",
    "PriorNormal", "ReestimatedNormal", "TbzController", "TbzEstimator", "TickDiagnostics",
    "VanishingPointRotation", "angle_axis",
    "beta0", "camera_twist_from_end_effector_twist", "predicted_rotation_rate",
    "rotation_error", "rotation_law", "translation_error", "translation_law",
]
