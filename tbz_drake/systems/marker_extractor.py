"""Feature extraction from a colour image: coloured disc markers to pixels."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import positive_scalar
from tbz_drake.vision.markers import REASONS, TARGET_COLORS, MarkerDetector


class MarkerFeatureExtractor(LeafSystem):
    """Marker centres from a colour image (:func:`~tbz_drake.vision.markers.extract_markers`).

    .. pydrake_system::

        name: MarkerFeatureExtractor
        input_ports:
        - color_image
        output_ports:
        - pixels
        - valid
        - reason

    ``pixels`` (2N, row-major ``u, v``) are in the same convention as
    :class:`~tbz_drake.systems.IdealPointCamera` (eq. 5, renderer's half-pixel offset removed);
    an invalid marker's entries are 0 and its ``valid`` flag 0. ``reason`` is N codes, indices
    into :data:`~tbz_drake.vision.markers.REASONS` (0 ok, 1 missing, 2 at the border, 3 not an
    ellipse: part-occluded or split). With ``layout`` (the markers' 2-D coordinates in their
    plane) the centres are corrected for perspective.

    ``detector``, any callable from an image's pixels to
    :class:`~tbz_drake.vision.markers.MarkerDetections` with a ``len``, replaces the colour
    detector. A detector that needs no memory of earlier frames (``remembers`` false, as the
    colour detector) runs when the outputs are asked for, once per new image (a cache entry),
    so the upstream camera's sample-and-hold sets the rate. One that ``remembers`` (the
    :class:`~tbz_drake.vision.grid.GridMarkerDetector` of the 16-disc target, through its
    ``detect(image, memory)``) runs once a frame, at ``rate_hz`` and ``offset``, and keeps its
    memory and its detections in this system's abstract state.
    """

    def __init__(self, *, colors=TARGET_COLORS, layout=None, detector=None, rate_hz=30.0,
                 offset=0.0, **options):
        super().__init__()
        self._detector = detector if detector is not None else MarkerDetector(colors, layout,
                                                                              **options)
        n = len(self._detector)
        self._image = self.DeclareAbstractInputPort("color_image",
                                                    AbstractValue.Make(ImageRgba8U()))
        if getattr(self._detector, "remembers", False):
            blank = self._detector(np.zeros((4, 4, 4), np.uint8))
            self._state = self.DeclareAbstractState(
                AbstractValue.Make({"detections": blank, "memory": None}))
            self.DeclarePeriodicUnrestrictedUpdateEvent(
                1.0 / positive_scalar(rate_hz, "rate_hz"), float(offset), self._update)
            ticket = self.abstract_state_ticket(self._state)
            self._detections = self._held
        else:
            self._cache = self.DeclareCacheEntry(
                "marker detections",
                ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=self._detect),
                {self._image.ticket()})
            ticket = self._cache.ticket()
            self._detections = self._cache.Eval
        self.DeclareVectorOutputPort("pixels", 2 * n, self._pixels, {ticket})
        self.DeclareVectorOutputPort("valid", n, self._valid, {ticket})
        self.DeclareVectorOutputPort("reason", n, self._reason, {ticket})

    def detect(self, image):
        """The :class:`~tbz_drake.vision.markers.MarkerDetections` of one ``ImageRgba8U``, with no
        memory of earlier frames."""
        return self._detector(image.data)

    def _detect(self, context, value):
        value.set_value(self.detect(self._image.Eval(context)))

    def _update(self, context, state):
        held = context.get_abstract_state(int(self._state)).get_value()
        detections, memory = self._detector.detect(self._image.Eval(context).data,
                                                   held["memory"])
        state.get_mutable_abstract_state(int(self._state)).set_value(
            {"detections": detections, "memory": memory})

    def _held(self, context):
        return context.get_abstract_state(int(self._state)).get_value()["detections"]

    def _pixels(self, context, output):
        pixels = self._detections(context).pixels
        output.SetFromVector(np.nan_to_num(pixels, nan=0.0).ravel())

    def _valid(self, context, output):
        output.SetFromVector(self._detections(context).valid.astype(float))

    def _reason(self, context, output):
        output.SetFromVector([REASONS.index(r) for r in self._detections(context).reason])
