"""``camera: !Rendered {...}``: Drake's VTK renderer draws both cameras' images (skew applied as
a pixel map), and the features are extracted from the pixels (docs/cameras.md)."""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from tbz_drake.cameras.base import CameraModel, CameraPorts
from tbz_drake.cameras.render_worker import RenderWorker
from tbz_drake.phases import Phase, phase_offset
from tbz_drake.systems import (
    KltFeatureTracker,
    MarkerFeatureExtractor,
    add_renderer,
    make_fixed_camera,
    make_onboard_camera,
)
from tbz_drake.systems.rendered_camera import check_latency
from tbz_drake.targets import Discs
from tbz_drake.vision.markers import plane_layout

#: With rendered cameras the estimated errors are noise-limited (pixelisation, ~0.04 px): they
#: settle at 1e-3 - 5e-3 rad and ~5e-4 while the pose stays within about a millimetre.
CONVERGED_E_W = 1e-2
CONVERGED_E_V = 2e-3
#: A twist-settled controller's bound with rendered features [rad/s and m/s].
SETTLED = 2e-3

BACKENDS = ("", "EGL", "GLX")


@dataclass
class Detection:
    """Detect the target's discs in every frame (colour coverage, perspective-corrected
    centres; :class:`~tbz_drake.systems.MarkerFeatureExtractor`)."""

    def check(self, scenario, name):
        """Any target with a model will do."""

    def make(self, scenario):
        """The extractor system of one camera."""
        rate = scenario.camera_rate_hz
        return MarkerFeatureExtractor(detector=scenario.target.detector(), rate_hz=rate,
                                      offset=phase_offset(Phase.TRACK, rate))


@dataclass
class Klt:
    """Track the discs from frame to frame with pyramidal Lucas-Kanade, as the paper did,
    detecting them again when a track is lost (:class:`~tbz_drake.systems.KltFeatureTracker`;
    needs OpenCV)."""

    max_error: float = 12.0
    """A track whose image residual exceeds this is lost, and every disc is detected again."""

    def check(self, scenario, name):
        """Raise ``ValueError`` naming the field: KLT tracks the 4-disc target only."""
        if not isinstance(scenario.target, Discs):
            raise ValueError(f"{name}: !Klt tracks the 4-disc target only; use "
                             "extractor: !Detection {} with this target")
        if not np.isfinite(self.max_error) or self.max_error <= 0:
            raise ValueError(f"{name}.max_error: must be a positive finite number, got "
                             f"{self.max_error}")

    def make(self, scenario):
        """The tracker system of one camera."""
        return KltFeatureTracker(layout=plane_layout(scenario.target.markers_T),
                                 rate_hz=scenario.camera_rate_hz, max_error=self.max_error,
                                 offset=phase_offset(Phase.TRACK, scenario.camera_rate_hz))


@dataclass
class RenderProcess:
    """Render the camera-in-hand in a process of its own, one frame behind the loop, so that
    the render overlaps the rest of the frame (the default; docs/cameras.md)."""


@dataclass
class InLoop:
    """Render the camera-in-hand in the loop's own process, at its frame."""


@dataclass
class Rendered(CameraModel):
    """Rendered images of the scene and a feature extractor on their pixels; the same outputs
    as the ideal camera, so everything downstream is unchanged."""

    extractor: Detection | Klt = field(default_factory=Detection)
    """How the features are found in the images: ``!Detection {}`` (every frame) or
    ``!Klt {}`` (tracking)."""
    supersample: int = 1
    """Render this many times finer and average blocks (anti-aliasing). 1 is fastest; 2 cuts
    the centroid noise from ~0.04 to ~0.013 px, and the final pose wander about 4x, for 4x the
    render cost (docs/cameras.md)."""
    backend: str = ""
    """``RenderEngineVtkParams.backend``: ``""`` (Drake chooses), ``EGL`` or ``GLX``."""
    latency_frames: int = 1
    """The camera-in-hand's latency in frames: with 1 (the default), the image of a frame shows
    the scene a frame before, as a real camera's readout does; 0 shows it at its own frame
    (only with ``render: !InLoop {}``)."""
    render: RenderProcess | InLoop = field(default_factory=RenderProcess)
    """Where the camera-in-hand renders: ``!RenderProcess {}`` (the default: a process of its
    own, pipelined one frame behind) or ``!InLoop {}`` (the loop's own process)."""

    order = 1
    renders = True

    def check(self, scenario, name="camera"):
        if self.backend not in BACKENDS:
            raise ValueError(f"{name}.backend: must be '', 'EGL' or 'GLX', got "
                             f"{self.backend!r}")
        if not (isinstance(self.supersample, int) and 1 <= self.supersample <= 4):
            raise ValueError(f"{name}.supersample: must be an integer from 1 to 4, got "
                             f"{self.supersample!r}")
        if scenario.target.detector() is None:
            raise ValueError(f"target: a rendered camera sees the model's discs, and "
                             f"!{type(scenario.target).__name__} has none of its own; use "
                             "!Discs or !Grid (or camera: !Ideal)")
        if scenario.controller.vanishing_point_rig() is not None:
            raise ValueError("controller.rotation: rendered cameras detect the target's "
                             "markers only; use !Planar (or camera: !Ideal)")
        self.extractor.check(scenario, f"{name}.extractor")
        check_latency(self.latency_frames, f"{name}.latency_frames")
        if self.latency_frames == 0 and isinstance(self.render, RenderProcess):
            raise ValueError(f"{name}.latency_frames: 0 needs render: !InLoop {{}}; the render "
                             "process is one frame behind the loop")

    def prepare(self, scene_graph):
        """Add the VTK renderer (raises ``RendererUnavailable`` where it cannot start)."""
        add_renderer(scene_graph, self.backend)

    def _onboard(self, builder, scene, name, extractor, live=True):
        """The camera-in-hand; ``live`` for the loop's (its latency and render choice), else
        one still image rendered in this process at its own frame."""
        s = scene.scenario
        process = None
        if live and isinstance(self.render, RenderProcess):
            process = RenderWorker(s, supersample=self.supersample, backend=self.backend)
        camera = builder.AddNamedSystem(name, make_onboard_camera(
            parent_frame_id=scene.plant.GetBodyFrameIdOrThrow(scene.flange),
            X_PC=scene.mount(s.X_EC.transform()), A=s.A.matrix(), width=s.image_width,
            height=s.image_height, rate_hz=s.camera_rate_hz, supersample=self.supersample,
            extractor=extractor, latency_frames=self.latency_frames if live else 0,
            process=process, num_positions=s.arm.kinematics().num_positions,
            num_velocities=s.arm.kinematics().num_velocities))
        if process is None:
            builder.Connect(scene.scene_graph.get_query_output_port(),
                            camera.GetInputPort("query_object"))
        else:
            builder.Connect(scene.state, camera.GetInputPort("arm_state"))
        return camera

    def add_onboard(self, builder, scene):
        """The rendered camera-in-hand at the true ``X_EC``, with the extractor."""
        camera = self._onboard(builder, scene, "onboard_camera",
                               self.extractor.make(scene.scenario))
        return CameraPorts(camera, camera.GetOutputPort("pixels"), camera.GetOutputPort("valid"))

    def add_zooming(self, builder, scene, teacher):
        """The zooming camera; it renders until the desired image is recorded."""
        s = scene.scenario
        camera = builder.AddNamedSystem("fixed_camera", make_fixed_camera(
            schedule=teacher.schedule(), X_PC=teacher.X_WF.transform(), width=s.image_width,
            height=s.image_height, rate_hz=s.camera_rate_hz, supersample=self.supersample,
            extractor=self.extractor.make(s)))
        builder.Connect(scene.scene_graph.get_query_output_port(),
                        camera.GetInputPort("query_object"))
        return CameraPorts(camera, camera.GetOutputPort("pixels"), camera.GetOutputPort("valid"),
                           recorded=camera.GetInputPort("recorded"))

    def add_at_pose(self, builder, scene, q):
        """One image rendered with the arm at ``q``, its discs detected (a single still image
        has nothing to track), held as constant pixels."""
        pixels, valid, _ = self.render_at_pose(scene.scenario, q)
        teach = DiagramBuilder()
        for port_name, value in (("pixels", pixels), ("valid", valid)):
            source = teach.AddNamedSystem(port_name, ConstantVectorSource(value))
            teach.ExportOutput(source.get_output_port(), port_name)
        camera = builder.AddNamedSystem("teach_camera", teach.Build())
        return CameraPorts(camera, camera.GetOutputPort("pixels"), camera.GetOutputPort("valid"))

    def render_at_pose(self, scenario, q):
        """``(pixels (2N,), valid (N,), image)`` of the on-board camera with the arm at ``q``
        (the plant's positions),
        rendered in a copy of the scene, with the discs detected in every frame."""
        builder = DiagramBuilder()
        scene = scenario.arm.make_scene(builder, scenario)
        self.prepare(scene.scene_graph)
        camera = self._onboard(builder, scene, "camera", Detection().make(scenario), live=False)
        diagram = builder.Build()
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        scene.set_positions(context, q)
        # The camera's frame at t = 0, and its extraction.
        simulator.AdvanceTo(phase_offset(Phase.RECORD, scenario.camera_rate_hz))
        camera_context = camera.GetMyContextFromRoot(context)
        return (camera.GetOutputPort("pixels").Eval(camera_context).copy(),
                camera.GetOutputPort("valid").Eval(camera_context).copy(),
                np.array(camera.GetOutputPort("color_image").Eval(camera_context).data))

    def error_bounds(self):
        return CONVERGED_E_W, CONVERGED_E_V

    def settled_twist(self):
        return SETTLED
