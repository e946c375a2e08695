"""An ideal point camera: exact projection of known marker points (eqs. 2, 5), plus noise."""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from tbz_drake._checks import positive_scalar
from tbz_drake.signals import is_yes
from tbz_drake.vision.camera import check_intrinsics, pinhole_rows, project_directions
from tbz_drake.vision.faults import check_fault_kind


@dataclass(frozen=True)
class ZoomSchedule:
    """Intrinsics over time: ``A_f`` until ``t_start``, then linear to ``A_star`` at ``t_end``.

    A fixed camera with no zoom is ``ZoomSchedule(A, A)``.
    """

    A_f: np.ndarray
    A_star: np.ndarray
    t_start: float = 0.0
    t_end: float = 0.0

    def __post_init__(self):
        check_intrinsics(self.A_f, "A_f")
        check_intrinsics(self.A_star, "A_star")
        if self.t_end < self.t_start:
            raise ValueError("zoom t_end must not be before t_start")

    def __call__(self, t):
        """The intrinsic matrix at time ``t`` [s]."""
        if t >= self.t_end:
            return np.array(self.A_star, dtype=float)  # (1 - 1) A_f + 1 A_star, exactly
        if self.t_end == self.t_start:
            s = 1.0 if t >= self.t_start else 0.0
        else:
            s = min(1.0, max(0.0, (t - self.t_start) / (self.t_end - self.t_start)))
        return (1.0 - s) * np.asarray(self.A_f) + s * np.asarray(self.A_star)


def pixel_noise(seed, frame, sigma_px, shape):
    """The pixel noise [px] that an ideal camera seeded ``seed`` adds to frame ``frame`` (the
    frame's time over the camera's period): zero-mean Gaussian of ``sigma_px``, from a generator
    seeded by ``(seed, frame)``, of ``shape`` (N, 2). What a run's camera drew can be drawn
    again from these alone."""
    return np.random.default_rng([seed, frame]).normal(scale=sigma_px, size=shape)


class IdealPointCamera(LeafSystem):
    """Projects marker points with the camera's true intrinsics at a frame rate.

    .. pydrake_system::

        name: IdealPointCamera
        input_ports:
        - body_poses
        - recorded (optional)
        output_ports:
        - pixels
        - valid
        - intrinsics
        - vanishing_points (only with directions_B)

    ``body_poses`` is the plant's ``body_poses`` output. Each frame (a periodic discrete update,
    held between frames) the markers ``p_BM`` on body ``marker_body`` are projected through the
    camera at ``X_PC`` on body ``parent_body`` (``None``: the world) with the intrinsics
    ``schedule(t)``. ``pixels`` is ``2N`` (row-major ``u, v``); ``valid`` is ``N`` flags, 0 for
    a marker behind the camera or outside the ``width x height`` image; ``intrinsics`` is the
    9 entries of ``A`` at the last frame.

    Noise is zero-mean Gaussian with ``noise_px`` standard deviation, drawn from a generator
    seeded by ``(seed, frame index)``, so runs repeat exactly. ``quantize`` rounds to the pixel
    grid.

    ``faults`` are injected feature faults, ``(marker index from 0, start, end, kind)`` over
    ``start <= t < end``, ``kind`` one of :data:`~tbz_drake.vision.faults.FaultKind`:
    :class:`~tbz_drake.vision.faults.Hidden` reports the marker invalid (an occlusion, or the
    marker leaving the view); :class:`~tbz_drake.vision.faults.Collinear` reports it at the
    midpoint of the next two markers.

    Once ``recorded`` (the desired-image recorder's, for a teacher's camera) is yes it stops
    and holds its last frame: after the teach step nothing reads it. Left unconnected, it
    never stops.

    With ``directions_B`` (M, 3), the directions of a vanishing-point rig on body ``rig_body``,
    the camera also outputs their vanishing points ``vanishing_points`` (3M: unit homogeneous
    rows, :func:`~tbz_drake.vision.camera.project_directions`), without noise.
    """

    def __init__(self, *, marker_body, p_BM, schedule, X_PC, parent_body=None, width=640,
                 height=480, rate_hz=30.0, noise_px=0.0, quantize=False, seed=0,
                 rig_body=None, directions_B=None, faults=()):
        super().__init__()
        self._faults = [(int(k), float(start), float(end), check_fault_kind(kind, "fault kind"))
                        for k, start, end, kind in faults]
        self._p_BM = np.asarray(p_BM, dtype=float)
        self._n = len(self._p_BM)
        self._p_BM_rows = self._p_BM.tolist()
        self._marker_index = int(marker_body)
        self._parent_index = None if parent_body is None else int(parent_body)
        self._X_PC = X_PC if isinstance(X_PC, RigidTransform) else RigidTransform(np.asarray(X_PC))
        self._schedule = schedule
        # A zoom that does not zoom: its intrinsics, which the state starts with and keeps
        # (never rewritten); None for a schedule that changes them.
        self._A_fixed = (np.asarray(schedule(0.0), dtype=float)
                         if isinstance(schedule, ZoomSchedule)
                         and np.array_equal(schedule.A_f, schedule.A_star) else None)
        self._width, self._height = int(width), int(height)
        self._size = np.array([self._width, self._height], dtype=float)
        self._period = 1.0 / positive_scalar(rate_hz, "rate_hz")
        self._noise = float(noise_px)
        self._quantize = bool(quantize)
        self._seed = int(seed)
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()]))
        self._recorded = self.DeclareVectorInputPort("recorded", 1)
        n = self._n
        self._pixels = self.DeclareDiscreteState(2 * n)
        self._valid = self.DeclareDiscreteState(n)
        self._A = self.DeclareDiscreteState(np.asarray(schedule(0.0)).ravel())
        self.DeclareStateOutputPort("pixels", self._pixels)
        self.DeclareStateOutputPort("valid", self._valid)
        self.DeclareStateOutputPort("intrinsics", self._A)
        self._directions = None
        if directions_B is not None:
            self._directions = np.asarray(directions_B, dtype=float)
            self._rig_index = int(rig_body)
            self._q = self.DeclareDiscreteState(3 * len(self._directions))
            self.DeclareStateOutputPort("vanishing_points", self._q)
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)

    @property
    def period(self):
        """The frame period [s]."""
        return self._period

    @property
    def has_vanishing_points(self):
        """Whether it has the ``vanishing_points`` output (it was given a rig)."""
        return self._directions is not None

    def _X_WC(self, body_poses):
        """The camera's pose ``X_WC`` (a ``RigidTransform``) for the given body poses."""
        if self._parent_index is None:
            return self._X_PC  # the world's identity pose times X_PC
        return body_poses[self._parent_index].multiply(self._X_PC)

    def project(self, body_poses, t):
        """``(pixels (N, 2), valid (N,), A)`` for the given body poses at time ``t``."""
        pixels, valid, A = self._frame(body_poses, t)
        return (np.asarray(pixels, dtype=float).reshape(-1, 2),
                np.asarray(valid, dtype=float), np.array(A))

    def _frame(self, body_poses, t):
        """:meth:`project`'s ``(pixels, valid, A)``, the first two flat (2N, N) and, without
        noise, faults or rounding, as lists: a frame's few markers cost more in numpy's calls
        than in the arithmetic. The marker body's pose in the camera, ``X_CB = X_WC^-1 X_WB``,
        is Drake's composition of the two poses (eq. 2's ``[R | p]``, one C++ call each)."""
        X_CB = self._X_WC(body_poses).InvertAndCompose(
            body_poses[self._marker_index]).GetAsMatrix34()
        A = self._A_fixed if self._A_fixed is not None else np.asarray(self._schedule(t),
                                                                        dtype=float)
        flat, depths = pinhole_rows(A.dot(X_CB).tolist(), self._p_BM_rows)
        if self._noise > 0.0 or self._quantize:
            pixels = np.array(flat).reshape(-1, 2)
            if self._noise > 0.0:
                pixels = pixels + pixel_noise(self._seed, round(t / self._period),
                                              self._noise, pixels.shape)
            if self._quantize:
                pixels = np.round(pixels)
            inside = ((pixels >= 0.0) & (pixels <= self._size)).all(axis=1)
            valid = ((np.array(depths) > 1e-9) & inside).astype(float)
            pixels = pixels.ravel()
        else:  # the same test on the few pixels, in scalar arithmetic
            w, h = self._width, self._height
            pixels = flat
            valid = [float(depth > 1e-9 and 0.0 <= u <= w and 0.0 <= v <= h)
                     for depth, u, v in zip(depths, flat[0::2], flat[1::2], strict=True)]
        if self._faults:
            pixels = np.array(pixels, dtype=float).reshape(-1, 2)
            valid = np.array(valid, dtype=float)
            for k, start, end, kind in self._faults:
                if start <= t < end:
                    kind.apply(pixels, valid, k)
            pixels = pixels.ravel()
        return pixels, valid, A

    def vanishing_points(self, body_poses, t):
        """``(M, 3)`` vanishing points of the rig's directions for the given body poses."""
        d_W = self._directions @ body_poses[self._rig_index].rotation().matrix().T
        return project_directions(d_W, self._X_WC(body_poses).GetAsMatrix4(), self._schedule(t))

    def _update(self, context, discrete_state):
        if self._recorded.HasValue(context) and is_yes(self._recorded.Eval(context)[0]):
            return EventStatus.DidNothing()  # the teacher's image is held: nothing reads on
        poses = self._poses.Eval(context)
        if self._directions is not None:
            q = self.vanishing_points(poses, context.get_time())
            discrete_state.get_mutable_vector(self._q).SetFromVector(q.ravel())
        t = context.get_time()
        pixels, valid, A = self._frame(poses, t)
        discrete_state.get_mutable_value(self._pixels)[:] = pixels
        discrete_state.get_mutable_value(self._valid)[:] = valid
        if self._A_fixed is None:
            discrete_state.get_mutable_value(self._A)[:] = A.ravel()
        return EventStatus.Succeeded()
