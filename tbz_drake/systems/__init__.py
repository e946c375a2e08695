"""Drake LeafSystems of the teach-by-zooming loop: thin wrappers over the numpy math core.

Vector ports carry pixels flattened row-major, ``[u1, v1, u2, v2, ...]``, and 3x3 matrices
flattened row-major.
"""

from tbz_drake.systems.baseline_controller import BaselineServoController
from tbz_drake.systems.depth_estimator import DepthEstimator
from tbz_drake.systems.desired_image import DesiredImageRecorder
from tbz_drake.systems.free_flying_body import FreeFlyingBody
from tbz_drake.systems.homography_estimator import HomographyEstimator
from tbz_drake.systems.ideal_camera import IdealPointCamera, ZoomSchedule
from tbz_drake.systems.joint_velocity_integrator import JointVelocityIntegrator
from tbz_drake.systems.klt_tracker import KltFeatureTracker
from tbz_drake.systems.lcm_link import (
    IiwaCommandWriter,
    IiwaStatusReader,
    LcmImageReader,
    add_command_writer,
)
from tbz_drake.systems.lcm_station import (
    CameraTrigger,
    IiwaCommandReader,
    add_status_publisher,
)
from tbz_drake.systems.marker_extractor import MarkerFeatureExtractor
from tbz_drake.systems.meshcat_overlay import MeshcatOverlay
from tbz_drake.systems.precision_stage import PrecisionStageSystem
from tbz_drake.systems.render_process import ProcessRenderedCamera
from tbz_drake.systems.rendered_camera import (
    OnboardRenderedCamera,
    RendererUnavailable,
    ZoomingRenderedCamera,
    add_renderer,
    make_fixed_camera,
    make_onboard_camera,
)
from tbz_drake.systems.rotation_controller import RotationController
from tbz_drake.systems.tbz_tick import FusedTbzController
from tbz_drake.systems.translation_controller import TranslationController
from tbz_drake.systems.twist_to_joint_velocity import EndEffectorTwistToJointVelocity

__all__ = [
    "BaselineServoController",
    "CameraTrigger",
    "DepthEstimator",
    "DesiredImageRecorder",
    "EndEffectorTwistToJointVelocity",
    "FreeFlyingBody",
    "FusedTbzController",
    "HomographyEstimator",
    "IdealPointCamera",
    "IiwaCommandReader",
    "IiwaCommandWriter",
    "IiwaStatusReader",
    "JointVelocityIntegrator",
    "KltFeatureTracker",
    "LcmImageReader",
    "MarkerFeatureExtractor",
    "MeshcatOverlay",
    "OnboardRenderedCamera",
    "PrecisionStageSystem",
    "ProcessRenderedCamera",
    "RendererUnavailable",
    "RotationController",
    "TranslationController",
    "ZoomSchedule",
    "ZoomingRenderedCamera",
    "add_command_writer",
    "add_renderer",
    "add_status_publisher",
    "make_fixed_camera",
    "make_onboard_camera",
]
