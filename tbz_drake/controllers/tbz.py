"""``controller: !Tbz {...}``: the paper's controller (eqs. 42, 60), with the precision stage by
default and the choices of its rotation estimate and depth.

Inside the ``controller`` Diagram: :class:`~tbz_drake.systems.HomographyEstimator` (eqs. 18-28)
-> :class:`~tbz_drake.systems.RotationController` (eq. 42) and
:class:`~tbz_drake.systems.TranslationController` (eq. 60); with ``refine: !ImageRefine`` a
:class:`~tbz_drake.systems.PrecisionStageSystem` after the laws (docs/design.md section 10); with
``depth: !AdaptiveDepth`` a :class:`~tbz_drake.systems.DepthEstimator` (docs/design.md section 12).
"""

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from tbz_drake.config import Pose, check_positive
from tbz_drake.control.depth import DepthParams
from tbz_drake.control.estimator import PlanarRotation, VanishingPointRotation
from tbz_drake.control.fused import OUTPUTS
from tbz_drake.control.measured_jacobian import MeasuredJacobianParams
from tbz_drake.control.refine import RefineParams
from tbz_drake.controllers.base import ControllerConfig
from tbz_drake.controllers.socket import export_socket
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.scene import VP_DIRECTIONS
from tbz_drake.systems import (
    DepthEstimator,
    FusedTbzController,
    HomographyEstimator,
    PrecisionStageSystem,
    RotationController,
    TranslationController,
)
from tbz_drake.vision.markers import plane_layout


@dataclass
class Gains:
    """Control gains in SI units: ``lambda_w`` [1/s] (eq. 42), ``k_n0`` [m^2/s], ``k_n1``,
    ``k_n2`` [1/s] (eqs. 60-61)."""

    lambda_w: float = 1.0
    """The rotation gain of eq. (42) [1/s]."""
    k_n0: float = 1.0
    """The constant part of ``lambda_v`` in eq. (61) [m^2/s]."""
    k_n1: float = 0.5
    """The nonlinear damping gain on ``Z1_hat^2`` in eq. (60) [1/s]."""
    k_n2: float = 0.5
    """The nonlinear damping gain on ``Z1_hat^2 |e_v|^2`` in eq. (60) [1/s]."""

    def as_dict(self):
        """``{name: gain}``."""
        return dataclasses.asdict(self)


@dataclass
class Planar(PlanarRotation):
    """The rotation from the homography of the target's plane (eqs. 24-25), with a held plane
    normal (docs/design.md section 2.4)."""

    #: The vanishing points the controller reads: none.
    num_directions: ClassVar[int] = 0
    label: ClassVar[str] = ""

    def check(self, scenario, name):
        """Raise ``ValueError`` naming the first invalid field."""
        self.normal.check(f"{name}.normal")

    def rig(self):
        """The vanishing-point rig's pose: none."""
        return None


@dataclass
class VanishingPoints(VanishingPointRotation):
    """The rotation from the vanishing points of a rig of bars (the paper's Section 3), valid
    only when the on-board camera took the desired image itself (teach by showing)."""

    X_WV: Pose = field(default_factory=lambda: Pose([0.6, 0.14, 0.0], [0.0, 0.0, 30.0]))
    """The rig's pose in the world (models/vp_rig.sdf)."""

    #: The vanishing points the controller reads: one per direction of the rig.
    num_directions: ClassVar[int] = len(VP_DIRECTIONS)
    label: ClassVar[str] = ", vanishing points"

    def check(self, scenario, name):
        """Raise ``ValueError`` naming the field: the rig's pose, and a teacher whose camera
        is the on-board one."""
        self.X_WV.check(f"{name}.X_WV")
        if not scenario.teacher.onboard_camera_teaches:
            raise ValueError(
                f"{name}: !VanishingPoints is invalid in {scenario.teacher.label}: the desired "
                "image came from another camera, whose vanishing points scale with its focal "
                "length (docs/design.md section 2.4); use !Planar")

    def rig(self):
        """The rig's pose in the world, for the scene."""
        return self.X_WV


@dataclass
class MeasuredJacobian(MeasuredJacobianParams):
    """The image law's Jacobian measured from the flange's motion near the goal, with the
    model's as a weak prior: its fixed point no longer depends on the calibration
    (docs/design.md section 18)."""

    def params(self):
        """The measurement's parameters: these."""
        return self


@dataclass
class ModelJacobian:
    """The image law's Jacobian from the model: ``A_hat``, ``R_EC_hat`` and the layout's
    depths (docs/design.md section 10.3). Its fixed point moves with the calibration error."""

    def check(self, prefix):
        """Nothing to check."""

    def params(self):
        """The measurement's parameters: none (the model's Jacobian)."""
        return None


@dataclass
class ImageRefine(RefineParams):
    """The precision stage (the default): the paper's laws for the large motion, then a
    pixel-space image law on all the features that lands where the image error is least
    (beyond the paper; docs/design.md section 10)."""

    jacobian: MeasuredJacobian | ModelJacobian = field(
        default_factory=MeasuredJacobian)
    """The image law's Jacobian: ``!MeasuredJacobian {...}`` (from the flange's measured
    motion) or ``!ModelJacobian {}`` (from the calibration estimates alone)."""

    label: ClassVar[str] = "TBZ with the precision stage"
    #: Whether the run's verdict reads the paper's error signals (it reads the image here).
    verdict_by_errors: ClassVar[bool] = False
    #: The socket outputs the stage adds.
    outputs: ClassVar[tuple] = ("stage",)

    def check(self, prefix="refinement"):
        super().check(prefix)
        self.jacobian.check(f"{prefix}.jacobian")
        return self

    def params(self):
        """The precision stage's parameters: these."""
        return self

    def measured_jacobian(self):
        """The measured Jacobian's parameters, or None for the model's."""
        return self.jacobian.params()

    def layout(self, markers_T):
        """The features' plane coordinates (N, 2), which the stage's depths come from."""
        return plane_layout(markers_T)


@dataclass
class NoRefine:
    """No precision stage: exactly the paper's controller."""

    label: ClassVar[str] = "TBZ, the paper's laws alone"
    verdict_by_errors: ClassVar[bool] = True
    outputs: ClassVar[tuple] = ()

    def check(self, prefix):
        """Nothing to check."""

    def params(self):
        """The precision stage's parameters: none."""
        return None

    def measured_jacobian(self):
        """No stage, no Jacobian."""
        return None

    def layout(self, markers_T):
        """No stage, no layout."""
        return None


@dataclass
class FixedDepth:
    """The paper's constant guess ``Z1_star_hat`` (eq. 59)."""

    label: ClassVar[str] = ""
    outputs: ClassVar[tuple] = ()

    def check(self, prefix):
        """Nothing to check."""

    def params(self):
        """The adaptive depth's parameters: none."""
        return None


@dataclass
class AdaptiveDepth(DepthParams):
    """An online estimate of ``Z1*`` that each frame's measured motion updates, starting at
    ``Z1_star_hat`` (the paper's Remark 2; docs/design.md section 12)."""

    label: ClassVar[str] = ", adaptive depth"
    outputs: ClassVar[tuple] = ("z1_star_hat", "caution")

    def params(self):
        """The adaptive depth's parameters: these."""
        return self


@dataclass
class Fused:
    """The whole controller as one system, one Python call a frame (the default): the same
    math as ``!Chain``, with fewer crossings between systems (docs/design.md section 17)."""

    def build(self, tbz, calibration):
        """``tbz``'s controller Diagram as one system (:func:`build_fused`)."""
        return build_fused(tbz, calibration)


@dataclass
class Chain:
    """One system per stage, each reading the last one's ports: the homography estimator, the
    adaptive depth, the rotation and translation laws and the precision stage, to study or to
    replace one of them."""

    def build(self, tbz, calibration):
        """``tbz``'s controller Diagram as a system per stage (:func:`build_chain`)."""
        return build_chain(tbz, calibration)


@dataclass
class Tbz(ControllerConfig):
    """The paper's homography-based controller: the rotation law of eq. (42) and the composite
    translation law of eq. (60)."""

    gains: Gains = field(default_factory=Gains)
    """The paper's gains (eqs. 42, 60, 61)."""
    rotation: Planar | VanishingPoints = field(default_factory=Planar)
    """How ``R_hat_d`` is estimated: ``!Planar {}`` or ``!VanishingPoints {}``."""
    refine: ImageRefine | NoRefine = field(default_factory=ImageRefine)
    """``!ImageRefine {...}`` (the precision stage's switch and gains) or ``!NoRefine {}``
    (exactly the paper's controller)."""
    depth: FixedDepth | AdaptiveDepth = field(default_factory=FixedDepth)
    """``!FixedDepth {}`` (the constant ``Z1_star_hat``) or ``!AdaptiveDepth {...}`` (the
    online estimate's band, noise and caution)."""
    structure: Fused | Chain = field(default_factory=Fused)
    """``!Fused {}`` (one system) or ``!Chain {}`` (a system per stage); the same math."""

    order = 0

    @classmethod
    def variants(cls):
        return {"tbz": cls(), "tbz_paper": cls(refine=NoRefine()),
                "tbz_model": cls(refine=ImageRefine(jacobian=ModelJacobian())),
                "tbz_adaptive": cls(depth=AdaptiveDepth()),
                "tbz_paper_adaptive": cls(refine=NoRefine(), depth=AdaptiveDepth())}

    def check(self, scenario, name="controller"):
        for part, value in self.gains.as_dict().items():
            check_positive(value, f"{name}.gains.{part}")
        self.rotation.check(scenario, f"{name}.rotation")
        self.refine.check(f"{name}.refine")
        self.depth.check(f"{name}.depth")

    @property
    def label(self):
        return self.refine.label + self.depth.label + self.rotation.label

    def vanishing_point_rig(self):
        return self.rotation.rig()

    @property
    def verdict_by_errors(self):
        return self.refine.verdict_by_errors

    def build(self, calibration):
        return self.structure.build(self, calibration)


def build_fused(tbz, cal):
    """``tbz`` (a :class:`Tbz`) as one :class:`~tbz_drake.systems.FusedTbzController`, its
    ``tick`` split into the socket's outputs by a Demultiplexer."""
    refine = tbz.refine.params()
    builder = DiagramBuilder()
    tick = builder.AddNamedSystem("tbz_controller", FusedTbzController(
        num_markers=cal.num_markers, A_hat=cal.A_hat, R_EC_hat=cal.R_EC_hat,
        p_EC_hat=cal.p_EC_hat, Z1_star_hat=cal.Z1_star_hat, gains=tbz.gains.as_dict(),
        rotation=tbz.rotation, num_directions=tbz.rotation.num_directions,
        refine=refine, layout=tbz.refine.layout(cal.markers_T),
        depth=tbz.depth.params(), rate_hz=cal.rate_hz,
        jacobian=tbz.refine.measured_jacobian(),
        teach_frames=cal.teach_frames, offset=phase_offset(Phase.ESTIMATE, cal.rate_hz),
        over_link=cal.over_link))
    size = tick.get_output_port().size()
    split = builder.AddNamedSystem("tick_outputs", Demultiplexer(
        FusedTbzController.output_sizes(size)))
    builder.Connect(tick.get_output_port(), split.get_input_port())
    names = [name for name, _ in OUTPUTS]
    wanted = ["w_E", "v_E", "e_w", "e_v", "status", "features_in_use", *tbz.refine.outputs,
              *tbz.depth.outputs]
    inputs = {port: [tick.GetInputPort(port)]
              for port in ("pixels", "valid", "p_star", "recorded")}
    if tbz.rotation.num_directions:
        inputs.update({port: [tick.GetInputPort(port)]
                       for port in ("vanishing_points", "q_star")})
    if tick.tick.needs_pose:
        inputs["X_WE"] = [tick.GetInputPort("X_WE")]
    if cal.over_link:
        inputs["frame_time"] = [tick.GetInputPort("frame_time")]
    outputs = {name: split.get_output_port(names.index(name)) for name in wanted}
    return export_socket(builder, inputs=inputs, outputs=outputs)


def build_chain(tbz, calibration):
    """``tbz`` (a :class:`Tbz`) as a system per stage, each reading the last one's ports."""
    cal = calibration
    rate = cal.rate_hz
    n = cal.num_markers
    A_hat, R_EC_hat, p_EC_hat = cal.A_hat, cal.R_EC_hat, cal.p_EC_hat
    depth_params, refine = tbz.depth.params(), tbz.refine.params()
    adaptive = depth_params is not None
    builder = DiagramBuilder()
    estimator = builder.AddNamedSystem("homography_estimator", HomographyEstimator(
        num_markers=n, A_hat=A_hat, rate_hz=rate, offset=phase_offset(Phase.ESTIMATE, rate),
        rotation=tbz.rotation, num_directions=tbz.rotation.num_directions))
    rotation = builder.AddNamedSystem("rotation_controller", RotationController(
        R_EC_hat=R_EC_hat, lambda_w=tbz.gains.lambda_w, rate_hz=rate,
        offset=phase_offset(Phase.LAW, rate)))
    builder.Connect(estimator.GetOutputPort("R_hat_d"), rotation.GetInputPort("R_hat_d"))
    builder.Connect(estimator.GetOutputPort("status"), rotation.GetInputPort("status"))
    translation = builder.AddNamedSystem("translation_controller", TranslationController(
        R_EC_hat=R_EC_hat, Z1_star_hat=cal.Z1_star_hat, gains=tbz.gains.as_dict(),
        rate_hz=rate, offset=phase_offset(Phase.LAW, rate), depth_input=adaptive))
    for port in ("m1_hat", "m1d_hat", "alpha_1", "status"):
        builder.Connect(estimator.GetOutputPort(port), translation.GetInputPort(port))
    inputs = {port: [estimator.GetInputPort(port)]
              for port in ("pixels", "valid", "p_star", "recorded")}
    if tbz.rotation.num_directions:
        inputs.update({port: [estimator.GetInputPort(port)]
                       for port in ("vanishing_points", "q_star")})
    outputs = {"w_E": rotation.GetOutputPort("w_E"), "v_E": translation.GetOutputPort("v_E"),
               "e_w": rotation.GetOutputPort("e_w"), "e_v": translation.GetOutputPort("e_v"),
               "status": estimator.GetOutputPort("status"),
               "features_in_use": estimator.GetOutputPort("features_in_use")}
    stage = None
    if refine is not None:
        stage = builder.AddNamedSystem("precision_stage", PrecisionStageSystem(
            num_markers=n, A_hat=A_hat, R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat,
            layout=tbz.refine.layout(cal.markers_T), Z1_star_hat=cal.Z1_star_hat,
            params=refine, rate_hz=rate, offset=phase_offset(Phase.REFINE, rate),
            depth_input=adaptive, jacobian=tbz.refine.measured_jacobian(),
            teach_frames=cal.teach_frames))
        if stage.HasInputPort("X_WE"):
            inputs.setdefault("X_WE", []).append(stage.GetInputPort("X_WE"))
        for source, sink in ((outputs["w_E"], "w_tbz"), (outputs["v_E"], "v_tbz"),
                             (estimator.GetOutputPort("alpha_1"), "alpha_1"),
                             (estimator.GetOutputPort("G"), "G"),
                             (outputs["status"], "tbz_status")):
            builder.Connect(source, stage.GetInputPort(sink))
        for port in ("pixels", "valid", "p_star"):
            inputs[port].append(stage.GetInputPort(port))
        outputs.update({port: stage.GetOutputPort(port)
                        for port in ("w_E", "v_E", "status", "stage")})
    if adaptive:
        depth = builder.AddNamedSystem("depth_estimator", DepthEstimator(
            R_EC_hat=R_EC_hat, p_EC_hat=p_EC_hat, Z1_star_hat=cal.Z1_star_hat,
            params=depth_params, rate_hz=rate, offset=phase_offset(Phase.DEPTH, rate)))
        for port in ("m1_hat", "alpha_1", "status"):
            builder.Connect(estimator.GetOutputPort(port), depth.GetInputPort(port))
        inputs.setdefault("X_WE", []).append(depth.GetInputPort("X_WE"))
        z_hat = depth.GetOutputPort("z1_star_hat")
        builder.Connect(z_hat, translation.GetInputPort("z1_star_hat"))
        builder.Connect(depth.GetOutputPort("caution"), translation.GetInputPort("caution"))
        if stage is not None:
            builder.Connect(z_hat, stage.GetInputPort("z1_star_hat"))
        outputs.update({port: depth.GetOutputPort(port)
                        for port in ("z1_star_hat", "caution")})
    return export_socket(builder, inputs=inputs, outputs=outputs)
