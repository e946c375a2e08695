"""Rendered cameras: Drake's VTK renderer, skew applied as a pixel map (docs/design.md section 9.3).

* :func:`make_onboard_camera` -- the camera-in-hand: an :class:`OnboardRenderedCamera` on the
  arm's flange at the true extrinsics (one render a frame, finished with the skew warp in the
  same update) and a :class:`~tbz_drake.systems.MarkerFeatureExtractor`.
* :func:`make_fixed_camera` -- the fixed zooming camera: a :class:`ZoomingRenderedCamera`
  (intrinsics that follow a :class:`~tbz_drake.systems.ZoomSchedule`) and an extractor.

Both are Diagrams whose ``pixels``, ``valid`` and ``intrinsics`` outputs match
:class:`~tbz_drake.systems.IdealPointCamera`'s, so everything downstream is unchanged. Their
input is SceneGraph's ``query_object`` instead of the plant's ``body_poses``.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    MakeRenderEngineVtk,
    QueryObject,
    RenderCameraCore,
    RenderEngineVtkParams,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.systems.sensors import CameraInfo, ImageRgba8U

from tbz_drake._checks import positive_scalar
from tbz_drake.signals import is_yes
from tbz_drake.systems.marker_extractor import MarkerFeatureExtractor
from tbz_drake.systems.render_process import ProcessRenderedCamera
from tbz_drake.vision.camera import check_intrinsics
from tbz_drake.vision.skew import apply_skew, box_downsample, render_geometry, supersampled

#: Name of the renderer the cameras use (added to SceneGraph by :func:`add_renderer`).
RENDERER = "tbz_vtk"
#: Near and far clipping distances [m].
CLIPPING = (0.01, 10.0)


class RendererUnavailable(RuntimeError):
    """Drake's VTK renderer could not start on this machine."""


def _first_line(error):
    return " ".join(str(error).split())


def add_renderer(scene_graph, backend=""):
    """Add a VTK render engine named :data:`RENDERER` to ``scene_graph``, checking it works.

    ``backend`` is ``RenderEngineVtkParams.backend`` (``""`` chooses, ``"EGL"`` is headless,
    ``"GLX"`` needs an X display). A tiny probe render runs first, so a machine without a
    working OpenGL stack fails here with :class:`RendererUnavailable`, before any simulation.
    """
    try:
        probe_engine = MakeRenderEngineVtk(RenderEngineVtkParams(backend=backend))
        probe = SceneGraph()
        probe.AddRenderer(RENDERER, probe_engine)
        query = probe.get_query_output_port().Eval(probe.CreateDefaultContext())
        camera = color_camera(CameraInfo(4, 4, 4.0, 4.0, 2.0, 2.0))
        query.RenderColorImage(camera, probe.world_frame_id(), RigidTransform())
        engine = MakeRenderEngineVtk(RenderEngineVtkParams(backend=backend))
    except RuntimeError as error:
        raise RendererUnavailable(
            f"camera: !Rendered: Drake's VTK renderer could not start ({_first_line(error)}); "
            "use camera: !Ideal {}") from None
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, engine)


def color_camera(info):
    core = RenderCameraCore(RENDERER, info, ClippingRange(*CLIPPING), RigidTransform())
    return ColorRenderCamera(core, False)


def camera_info(A, width, height, supersample):
    """The ``CameraInfo`` to render for a skewed ``A`` (see :mod:`tbz_drake.vision.skew`)."""
    g = render_geometry(A, width, height)
    return g, CameraInfo(*supersampled(g, supersample))


def finish_image(image_u, A, width, geometry, supersample):
    """The camera's image from its raw render: box-filter the supersampling, apply the skew."""
    return apply_skew(box_downsample(image_u, supersample), A, width, geometry.pad)


def render_image(query, A, X_PC, width, height, supersample=1, parent_frame_id=None):
    """The ``(height, width, 4)`` uint8 image of the skewed camera ``A`` at ``X_PC`` on the
    geometry frame ``parent_frame_id`` (``None``: the world), rendered through ``query`` and
    finished by :func:`finish_image`."""
    A = check_intrinsics(A, "A")
    g, info = camera_info(A, width, height, supersample)
    parent = parent_frame_id if parent_frame_id is not None else query.inspector().world_frame_id()
    X_PC = X_PC if isinstance(X_PC, RigidTransform) else RigidTransform(np.asarray(X_PC))
    image_u = query.RenderColorImage(color_camera(info), parent, X_PC).data
    return finish_image(image_u, A, width, g, supersample)


class ZoomingRenderedCamera(LeafSystem):
    """A fixed camera with a zoom lens, rendered through ``QueryObject.RenderColorImage``.

    .. pydrake_system::

        name: ZoomingRenderedCamera
        input_ports:
        - query_object
        - recorded
        output_ports:
        - color_image
        - intrinsics
        - frames_rendered

    Each frame (a periodic update at ``rate_hz``, held between frames) it renders the scene
    with the intrinsics ``schedule(t)`` -- a new ``CameraInfo`` every frame, ``supersample``
    times finer, finished by :func:`finish_image` -- from ``X_PC`` on the geometry frame
    ``parent_frame_id``
    (``None``: the world). ``intrinsics`` is the 9 entries of ``A`` at the last frame.

    Once ``recorded`` (from the desired-image recorder) is yes it stops rendering and holds its
    last image: after the teach step nothing reads it. Leave ``recorded`` unconnected to render
    throughout. ``frames_rendered`` counts the frames it rendered (for tests and benchmarks).
    """

    def __init__(self, *, schedule, X_PC, parent_frame_id=None, width=640, height=480,
                 rate_hz=30.0, supersample=1):
        super().__init__()
        self._schedule = schedule
        self._supersample = int(supersample)
        self._X_PC = X_PC if isinstance(X_PC, RigidTransform) else RigidTransform(np.asarray(X_PC))
        self._parent = parent_frame_id
        self._width, self._height = int(width), int(height)
        period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._query = self.DeclareAbstractInputPort("query_object",
                                                    AbstractValue.Make(QueryObject()))
        self._recorded = self.DeclareVectorInputPort("recorded", 1)
        self._image = self.DeclareAbstractState(
            AbstractValue.Make(ImageRgba8U(self._width, self._height)))
        self._A = self.DeclareDiscreteState(np.asarray(schedule(0.0)).ravel())
        self._count = self.DeclareDiscreteState([0.0])
        self.DeclareStateOutputPort("color_image", self._image)
        self.DeclareStateOutputPort("intrinsics", self._A)
        self.DeclareStateOutputPort("frames_rendered", self._count)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def render(self, query, t):
        """``(image (H, W, 4) uint8, A)``: the skewed camera's image at time ``t``."""
        A = np.asarray(self._schedule(t))
        return render_image(query, A, self._X_PC, self._width, self._height, self._supersample,
                            self._parent), A

    def _update(self, context, state):
        if self._recorded.HasValue(context) and is_yes(self._recorded.Eval(context)[0]):
            return
        image, A = self.render(self._query.Eval(context), context.get_time())
        held = state.get_mutable_abstract_state(int(self._image)).get_mutable_value()
        held.mutable_data[:] = image
        state.get_mutable_discrete_state(int(self._A)).SetFromVector(A.ravel())
        count = state.get_mutable_discrete_state(int(self._count))
        count.SetFromVector(count.get_value() + 1.0)


class OnboardView:
    """How the camera-in-hand renders: the skew-free ``CameraInfo`` of
    :func:`~tbz_drake.vision.skew.render_geometry` for ``A``, ``supersample`` times finer, at
    ``X_PC`` on the geometry frame ``parent_frame_id`` (the flange), and the skew warp after.
    One instance serves the in-loop camera and the render process alike."""

    def __init__(self, *, parent_frame_id, X_PC, A, width=640, height=480, supersample=1):
        self.A = check_intrinsics(A, "A")
        self.width, self.height = int(width), int(height)
        self.supersample = int(supersample)
        self.geometry, info = camera_info(self.A, self.width, self.height, supersample)
        self.camera = color_camera(info)
        self.parent = parent_frame_id
        self.X_PC = X_PC if isinstance(X_PC, RigidTransform) else RigidTransform(np.asarray(X_PC))

    def render(self, query):
        """The raw ``(H', W', 4)`` uint8 render through ``query``, before :meth:`finish`."""
        return query.RenderColorImage(self.camera, self.parent, self.X_PC).data

    def finish(self, raw):
        """The camera's ``(height, width, 4)`` image from a raw render (:func:`finish_image`)."""
        return finish_image(raw, self.A, self.width, self.geometry, self.supersample)


class OnboardRenderedCamera(LeafSystem):
    """The camera-in-hand's image: one render a frame through
    ``QueryObject.RenderColorImage``, finished by :func:`finish_image` in the same update.

    .. pydrake_system::

        name: OnboardRenderedCamera
        input_ports:
        - query_object
        output_ports:
        - color_image
        - frames_rendered

    Each frame (a periodic update at ``rate_hz``, held between frames) it renders the scene from
    ``X_PC`` on the geometry frame ``parent_frame_id`` (the flange) with the skew-free
    intrinsics of :func:`~tbz_drake.vision.skew.render_geometry` for ``A``, ``supersample``
    times finer, and stores the skewed ``width x height`` image (:class:`OnboardView`). It does
    what an ``RgbdSensor``, a ``ZeroOrderHold`` of its image and a skew warp would do, with one
    image copy a frame in place of three and two fewer systems (docs/benchmarks.md, the
    rendered budget). With ``latency_frames=1`` the image of a frame is the scene as it was a
    frame before (at the first frame, as it is): a real camera's readout delay
    (docs/cameras.md). ``frames_rendered`` counts the frames it rendered (for tests and
    benchmarks).
    """

    def __init__(self, *, parent_frame_id, X_PC, A, width=640, height=480, rate_hz=30.0,
                 supersample=1, latency_frames=0):
        super().__init__()
        self._view = OnboardView(parent_frame_id=parent_frame_id, X_PC=X_PC, A=A, width=width,
                                 height=height, supersample=supersample)
        self._latency = check_latency(latency_frames)
        period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._query = self.DeclareAbstractInputPort("query_object",
                                                    AbstractValue.Make(QueryObject()))
        blank = AbstractValue.Make(ImageRgba8U(self._view.width, self._view.height))
        self._image = self.DeclareAbstractState(blank)
        # The frame rendered but not shown yet (latency 1); it holds one once a frame was
        # rendered.
        self._next = self.DeclareAbstractState(blank) if self._latency else None
        self._count = self.DeclareDiscreteState([0.0])
        self.DeclareStateOutputPort("color_image", self._image)
        self.DeclareStateOutputPort("frames_rendered", self._count)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)

    def render(self, query):
        """The raw ``(H', W', 4)`` uint8 render of this frame, before :meth:`finish`."""
        return self._view.render(query)

    def finish(self, raw):
        """The camera's image from a raw render (:func:`finish_image`)."""
        return self._view.finish(raw)

    def _update(self, context, state):
        image = self.finish(self.render(self._query.Eval(context)))
        held = state.get_mutable_abstract_state(int(self._image)).get_mutable_value()
        count = state.get_mutable_discrete_state(int(self._count))
        rendered = count.get_value()[0]
        if self._latency:
            pending = state.get_mutable_abstract_state(int(self._next)).get_mutable_value()
            held.mutable_data[:] = pending.data if rendered > 0 else image
            pending.mutable_data[:] = image
        else:
            held.mutable_data[:] = image
        count.SetFromVector([rendered + 1.0])


def check_latency(latency_frames, name="latency_frames"):
    """``latency_frames`` as an int, 0 or 1; raises ``ValueError`` naming it otherwise."""
    if latency_frames not in (0, 1) or isinstance(latency_frames, bool):
        raise ValueError(f"{name}: must be 0 or 1 (frames), got {latency_frames!r}")
    return int(latency_frames)


def _extractor(builder, extractor, features_from):
    features = builder.AddNamedSystem("features", extractor)
    builder.Connect(features_from, features.get_input_port())
    for name in ("pixels", "valid", "reason"):
        builder.ExportOutput(features.GetOutputPort(name), name)
    return features


def make_onboard_camera(*, parent_frame_id, X_PC, A, width=640, height=480, rate_hz=30.0,
                        supersample=1, extractor=None, latency_frames=0, process=None,
                        num_positions=None, num_velocities=None):
    """The rendered camera-in-hand, as a Diagram: an :class:`OnboardRenderedCamera` at ``X_PC``
    on the geometry frame ``parent_frame_id`` (the flange), rendering once a frame at
    ``rate_hz`` with ``latency_frames`` (0 or 1), and ``extractor`` (default: a
    :class:`~tbz_drake.systems.MarkerFeatureExtractor` for the target's colours). With
    ``process`` (a :class:`~tbz_drake.cameras.render_worker.RenderWorker`), a
    :class:`~tbz_drake.systems.render_process.ProcessRenderedCamera` renders in that process
    instead, one frame behind, from the arm's ``num_positions`` positions (of its
    ``[q, v]``, ``num_velocities`` velocities; by default as many).

    Input ``query_object`` (in the loop) or ``arm_state`` (the arm's ``[q, v]``, with a
    process); outputs ``pixels``, ``valid``, ``reason``, ``intrinsics`` (``A``) and
    ``color_image``. The scene graph needs :func:`add_renderer` first.
    """
    A = check_intrinsics(A, "A")
    builder = DiagramBuilder()
    if process is None:
        camera = builder.AddNamedSystem("camera", OnboardRenderedCamera(
            parent_frame_id=parent_frame_id, X_PC=X_PC, A=A, width=width, height=height,
            rate_hz=rate_hz, supersample=supersample, latency_frames=latency_frames))
        builder.ExportInput(camera.get_input_port(), "query_object")
    else:
        camera = builder.AddNamedSystem("camera", ProcessRenderedCamera(
            process=process, num_positions=num_positions, num_velocities=num_velocities,
            width=width, height=height, rate_hz=rate_hz))
        builder.ExportInput(camera.get_input_port(), "arm_state")
    image = camera.GetOutputPort("color_image")
    _extractor(builder, extractor or MarkerFeatureExtractor(), image)
    intrinsics = builder.AddNamedSystem("intrinsics", ConstantVectorSource(A.ravel()))
    builder.ExportOutput(intrinsics.get_output_port(), "intrinsics")
    builder.ExportOutput(image, "color_image")
    return builder.Build()


def make_fixed_camera(*, schedule, X_PC, parent_frame_id=None, width=640, height=480,
                      rate_hz=30.0, supersample=1, extractor=None):
    """The rendered fixed zooming camera, as a Diagram: a :class:`ZoomingRenderedCamera` and
    ``extractor`` (default: a :class:`~tbz_drake.systems.MarkerFeatureExtractor`).

    Inputs ``query_object`` and ``recorded`` (connect the desired-image recorder's, so the
    camera stops rendering after the teach step); outputs ``pixels``, ``valid``, ``reason``,
    ``intrinsics`` and ``color_image``.
    """
    builder = DiagramBuilder()
    camera = builder.AddNamedSystem("camera", ZoomingRenderedCamera(
        schedule=schedule, X_PC=X_PC, parent_frame_id=parent_frame_id, width=width,
        height=height, rate_hz=rate_hz, supersample=supersample))
    builder.ExportInput(camera.GetInputPort("query_object"), "query_object")
    builder.ExportInput(camera.GetInputPort("recorded"), "recorded")
    _extractor(builder, extractor or MarkerFeatureExtractor(), camera.GetOutputPort("color_image"))
    builder.ExportOutput(camera.GetOutputPort("intrinsics"), "intrinsics")
    builder.ExportOutput(camera.GetOutputPort("color_image"), "color_image")
    return builder.Build()
