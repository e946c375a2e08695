"""Feature tracking as the paper did it: pyramidal Lucas-Kanade (KLT), through OpenCV.

Needs ``opencv-python-headless`` (the ``klt`` extra: ``pip install tbz-drake[klt]``).
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from tbz_drake._checks import positive_scalar
from tbz_drake.vision.markers import REASONS, TARGET_COLORS, MarkerDetector


def _cv2():
    try:
        import cv2
    except ImportError:
        raise ImportError("features: klt needs OpenCV; pip install 'tbz-drake[klt]' "
                          "(opencv-python-headless), or use features: markers") from None
    return cv2


class KltFeatureTracker(LeafSystem):
    """Tracks the markers from frame to frame with ``cv2.calcOpticalFlowPyrLK``.

    .. pydrake_system::

        name: KltFeatureTracker
        input_ports:
        - color_image
        output_ports:
        - pixels
        - valid
        - reason

    The same ports as :class:`~tbz_drake.systems.MarkerFeatureExtractor`. Each frame (a
    periodic update at ``rate_hz``, ``offset`` after the camera's frame so the new image is in
    the input) it tracks every marker from the previous frame's grey image into the new one,
    with a window about three marker radii wide and a 3-level pyramid. When any track is lost
    (LK's status flag, or an image residual above ``max_error``), or at the first frame, all
    markers are detected again with :func:`~tbz_drake.vision.markers.extract_markers` and the
    tracks restart from the detections. The tracks, the last grey image and the count of
    detections are this system's abstract state (:meth:`detections`).

    A tracked point follows the image of the patch: it carries no per-frame perspective
    correction, and small drifts accumulate until the next detection.
    """

    def __init__(self, *, colors=TARGET_COLORS, layout=None, rate_hz=30.0, offset=0.0,
                 max_error=12.0, **options):
        super().__init__()
        self._cv2 = _cv2()
        self._detector = MarkerDetector(colors, layout, **options)
        self._max_error = float(max_error)
        n = self._n = len(self._detector)
        self._image = self.DeclareAbstractInputPort("color_image",
                                                    AbstractValue.Make(ImageRgba8U()))
        self._track = self.DeclareAbstractState(AbstractValue.Make({"gray": None, "detections": 0}))
        self._pixels = self.DeclareDiscreteState(2 * n)
        self._valid = self.DeclareDiscreteState(n)
        self._reason = self.DeclareDiscreteState(np.full(n, float(REASONS.index("missing"))))
        self.DeclareStateOutputPort("pixels", self._pixels)
        self.DeclareStateOutputPort("valid", self._valid)
        self.DeclareStateOutputPort("reason", self._reason)
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            1.0 / positive_scalar(rate_hz, "rate_hz"), float(offset), self._update)

    def detections(self, context):
        """How many times this context's frames had the markers detected (rather than
        tracked)."""
        return context.get_abstract_state(int(self._track)).get_value()["detections"]

    def _detect(self, rgba):
        det = self._detector(rgba)
        radius = np.sqrt(np.maximum(det.area, 1.0) / np.pi)
        return det.pixels, det.valid, [REASONS.index(r) for r in det.reason], radius

    def track(self, previous, rgba):
        """``(pixels (N, 2), valid (N,), reason codes, new track state)`` for one frame, from
        the track state of the last frame (``{"gray": None, "detections": 0}`` at first)."""
        cv2 = self._cv2
        gray = cv2.cvtColor(np.ascontiguousarray(rgba), cv2.COLOR_RGBA2GRAY)
        if previous.get("gray") is not None and previous["valid"].all():
            pixels = np.empty((self._n, 2))
            ok = np.ones(self._n, dtype=bool)
            criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.003)
            for k in range(self._n):
                half = int(np.ceil(1.5 * previous["radius"][k]))
                # The pixel convention is pixel centres at +0.5 (vision.skew); OpenCV's are at 0.
                start = (previous["pixels"][k] - 0.5).astype(np.float32).reshape(1, 1, 2)
                end, status, error = cv2.calcOpticalFlowPyrLK(
                    previous["gray"], gray, start, None, winSize=(2 * half + 1, 2 * half + 1),
                    maxLevel=3, criteria=criteria)
                pixels[k] = end.reshape(2) + 0.5
                ok[k] = bool(status[0, 0]) and float(error[0, 0]) <= self._max_error
            height, width = gray.shape
            inside = ((pixels >= 1.0) & (pixels <= [width - 1.0, height - 1.0])).all(axis=1)
            if (ok & inside).all():
                reason = [REASONS.index("ok")] * self._n
                state = dict(previous, gray=gray, pixels=pixels)
                return pixels, ok, reason, state
        pixels, valid, reason, radius = self._detect(rgba)
        state = {"gray": gray, "pixels": pixels, "valid": valid, "radius": radius,
                 "detections": previous.get("detections", 0) + 1}
        return pixels, valid, reason, state

    def _update(self, context, state):
        previous = context.get_abstract_state(int(self._track)).get_value()
        pixels, valid, reason, new = self.track(previous, self._image.Eval(context).data)
        state.get_mutable_abstract_state(int(self._track)).set_value(new)
        state.get_mutable_discrete_state(int(self._pixels)).SetFromVector(
            np.nan_to_num(pixels, nan=0.0).ravel())
        state.get_mutable_discrete_state(int(self._valid)).SetFromVector(
            np.asarray(valid, dtype=float))
        state.get_mutable_discrete_state(int(self._reason)).SetFromVector(
            np.asarray(reason, dtype=float))
